"""``scenes[0].extras.shprt_light_sources``: each stored scene light source in glTF's frame.

``shprt_light`` stays the total (world + enabled sources x factor, as stored); this list lets
a consumer add, subtract and turn the parts itself: one ``{name, type, enabled, factor,
coefficients}`` per source, ``coefficients`` (bands**2 rows of RGB) turned into glTF's frame
by the same SH rotation as ``shprt_light`` (docs/INTERFACE.md).
"""

from ...core.bands import bands_from_n_coeffs
from ...core.sh.rotation import sh_rotation_matrix
from ..scene.light_store import stored_light_sources


def gltf_light_sources(scene, blender_to_gltf):
    """List of dicts for the extras (empty when the scene stores no sources). Sources imported from a
    shprt file and not changed since are written as the file had them (gltf_import.py)."""
    from .gltf_import import recorded_light_sources
    recorded = recorded_light_sources(scene) if hasattr(scene, "shprt") else None
    if recorded is not None:
        return recorded
    out = []
    for source in stored_light_sources(scene) if hasattr(scene, "shprt") else []:
        c = source["coefficients"]
        turned = sh_rotation_matrix(blender_to_gltf, bands_from_n_coeffs(c.shape[0])) @ c
        out.append({"name": source["name"], "type": source["type"], "enabled": source["enabled"],
                    "factor": source["factor"], "coefficients": turned.tolist()})
    return out


def gltf_mesh_light(scene, mesh, blender_to_gltf):
    """``meshes[i].extras`` of a mesh with its own light (``--light-centre object``), glTF's frame:
    {"shprt_light": its total (the scene's with its own projections), "shprt_light_sources": its
    sources as in the scene's list}; None when the mesh has no light of its own."""
    from ..scene.object_lights import has_object_light, object_light, object_light_sources
    if not hasattr(scene, "shprt") or not has_object_light(mesh):
        return None
    total = object_light(scene, mesh)
    if total is None:
        return None
    stored = {s["name"]: s for s in stored_light_sources(scene)}
    sources = []
    for own in object_light_sources(mesh):
        group = stored.get(own["name"])
        if group is None:
            continue                      # a light the scene no longer has: not part of the total
        c = own["coefficients"]
        sources.append({"name": own["name"], "type": own["type"], "enabled": group["enabled"],
                        "factor": group["factor"], "angle_from_distant": own["angle_from_distant"],
                        "coefficients": (sh_rotation_matrix(blender_to_gltf, bands_from_n_coeffs(c.shape[0]))
                                         @ c).tolist()})
    turned = sh_rotation_matrix(blender_to_gltf, bands_from_n_coeffs(total.shape[0])) @ total
    return {"shprt_light": turned.tolist(), "shprt_light_sources": sources}
