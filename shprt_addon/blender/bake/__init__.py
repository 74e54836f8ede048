"""The bake job: scene arrays in, the core's transfer out, attributes written once (all or none)."""
