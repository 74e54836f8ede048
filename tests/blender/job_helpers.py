"""The sample scene at a low ray count and its baked attributes: shared by the job and cluster tests."""

import bpy

from bake_scenes import REPO, snapshot

SAMPLE = f"{REPO}/sample_scenes/shprt_sample.blend"
#: Few rays: the identity does not depend on the count, and the sample scene has ~7,300 points.
RAYS = 16


def baked_attributes(path):
    """{object name: {attribute name: bytes}} of every SHPRT_ attribute in a saved .blend."""
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    out = {}
    for obj in bpy.context.scene.objects:
        if obj.type == 'MESH':
            attributes = snapshot(obj.data)["attributes"]
            out[obj.name] = {k: v for k, v in attributes.items() if k.startswith("SHPRT_")}
    assert out and all(out.values()), "every mesh of the sample scene is baked"
    return out
