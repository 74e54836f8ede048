"""Whether a baked object still matches what its bake saw."""

from ...core.bake.staleness import geometry_hash
from .bake_inputs import gather_targets


def stale_reason(obj, metadata, depsgraph):
    """Why the object's bake no longer matches it, or '' when it is up to date."""
    try:
        target = gather_targets([obj], depsgraph)[0]
    except ValueError as error:
        return str(error)
    if geometry_hash(target.samples.positions, target.samples.normals) != metadata.get("geometry_hash"):
        return f"it was edited or moved after the bake of {metadata.get('baked_at', '?')}"
    return ""
