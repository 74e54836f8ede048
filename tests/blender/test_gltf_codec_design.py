"""The glTF export designs its frame's codec the way the bake designed the mesh's, and says what it wrote.

The codes in the file are encoded again in glTF's frame (the Y-up SH rotation mixes band-2
coefficients). That design must follow the bake's own settings (method, quantizer, the
automatic budget and objective, and for the 'shading' objective the light), and the error
figures in extras.shprt.errors must be those of the codes in the file.
"""

import os

import numpy as np
import pytest

from gltf_files import HDRI, RAYS, SCENE_OBJECTS, Glb, codec_from_extras, glb_mesh_data, run_python
from shprt_addon.blender.export.gltf_export import gltf_frame_light, gltf_frame_transfer
from shprt_addon.core.codec.compression import CompressionSettings
from shprt_addon.core.codec.metrics import coefficient_errors, shaded_errors

pytestmark = pytest.mark.blender

#: The same figures from the same float64 numbers, summed in another order at most.
PSNR_DB_TOLERANCE = 1e-9
SHADED_PERCENT_TOLERANCE = 1e-9


@pytest.fixture
def shading_export(tmp_path, cli):
    folder = tmp_path
    scene = str(folder / "scene.blend")
    run_python([os.path.join(os.path.dirname(os.path.abspath(__file__)), "gltf_files.py"), "make-scene", scene])
    out = {kind: str(folder / f"auto.{kind}") for kind in ("blend", "glb", "json")}
    done = cli("bake", scene, "--method", "auto", "--budget", "32", "--objective", "shading", "--rays", RAYS,
               "--hdri", HDRI, "--save", out["blend"], "--gltf", out["glb"], "--report", out["json"])
    assert done.returncode == 0, done.stderr[-3000:]
    out["stdout"] = done.stdout
    return out


def test_export_designs_with_the_bakes_objective_and_reports_the_written_error(scene, shading_export):
    """--method auto --budget 32 --objective shading: each mesh's extras say auto32 and 'shading', and its bits
    are the shading design of the glTF-frame transfer under the glTF-frame light (not the coefficients design,
    where the two differ); extras.shprt.errors equal the figures of the file's codes decoded by its levels."""
    import bpy
    from shprt_addon.blender.scene.attributes import read_transfer
    from shprt_addon.blender.scene.light_store import stored_light
    bpy.ops.wm.open_mainfile(filepath=shading_export["blend"], load_ui=False)
    light = stored_light(bpy.context.scene)
    glb = Glb(shading_export["glb"])
    differs = 0
    for name in SCENE_OBJECTS:
        transfer = gltf_frame_transfer(read_transfer(bpy.data.objects[name].data, 3))
        frame_light = gltf_frame_light(light)
        shading = CompressionSettings("auto", budget=32, objective="shading").design(transfer, frame_light)
        plain = CompressionSettings("auto", budget=32).design(transfer, frame_light)
        data = glb_mesh_data(glb, name)
        extras = data["extras"]
        assert (extras["method"], extras["objective"]) == ("auto32", "shading")
        assert extras["bits"] == shading.bits, (name, extras["bits"], shading.bits, plain.bits)
        differs += shading.bits != plain.bits
        # The file holds these codes at every glb vertex (test_gltf_decode checks it); the glb repeats split
        # vertices, so the figures are over the mesh's elements, as the bake's are.
        codec = codec_from_extras(extras)
        decoded = codec.decode(codec.encode(transfer))
        assert np.array_equal(np.unique(codec.encode(transfer), axis=0),
                              np.unique(data["code_bytes"][:, :extras["bytes_per_vertex"]], axis=0))
        expected = coefficient_errors(transfer, decoded)
        expected.update(shaded_errors(transfer, decoded, glb.scene_light()))
        errors = extras["errors"]
        assert errors["coefficient_psnr"] == pytest.approx(expected["coefficient_psnr"], abs=PSNR_DB_TOLERANCE)
        assert errors["shaded_rms_percent"] == pytest.approx(expected["shaded_rms_percent"],
                                                             abs=SHADED_PERCENT_TOLERANCE)
        # The command line says it too, one line per mesh.
        assert (f"shprt: mesh '{name}': 3 bands, auto32, coefficient PSNR {errors['coefficient_psnr']:.1f} dB "
                f"as written, shaded RMS {errors['shaded_rms_percent']:.2f}%") in shading_export["stdout"]
    bpy.ops.wm.read_homefile(use_empty=True)
    assert differs, "the two objectives design alike on every mesh here: the test would not see the old export"
