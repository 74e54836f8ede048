"""The viewport preview: the "SHPRT Preview" node group and the live light that keeps it current."""
