"""The user interface: settings, operators, the sidebar panel and registration. The top of the import order."""
