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
    """List of dicts for the extras (empty when the scene stores no sources)."""
    out = []
    for source in stored_light_sources(scene) if hasattr(scene, "shprt") else []:
        c = source["coefficients"]
        turned = sh_rotation_matrix(blender_to_gltf, bands_from_n_coeffs(c.shape[0])) @ c
        out.append({"name": source["name"], "type": source["type"], "enabled": source["enabled"],
                    "factor": source["factor"], "coefficients": turned.tolist()})
    return out
