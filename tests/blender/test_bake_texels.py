"""Texel bakes (blender/bake/texel_bake.py): known answers on open and shadowed planes, images and margins,
determinism, and bad input through the command line."""

import os

import bpy
import numpy as np
import pytest

from shprt_addon.core.bake.transfer import AO_NORMALISER
from bake_scenes import run_cli, save_blend, read_json
from texel_scenes import smart_unwrap, image_rgba, texel_bake, texel_transfer, uv_grid, uv_sphere

pytestmark = pytest.mark.blender

#: An open plane's transfer is exact whatever the ray count (the unoccluded-exact estimator),
#: up to float32 storage in the image.
OPEN_TOLERANCE = 1e-6


def test_open_plane_texels_hold_the_exact_open_transfer(scene):
    plane = uv_grid(scene, segments=4)
    result = texel_bake([plane], width=16, dilate=0)
    t, filled = texel_transfer("grid")
    assert filled.all()                               # the grid's UVs cover the whole square
    ao = t[..., 0] / AO_NORMALISER
    np.testing.assert_allclose(ao, 1.0, atol=OPEN_TOLERANCE)
    report = result.objects[0].as_report()
    assert report["covered_texels"] == 256 and report["target"] == "texels"
    assert plane.data["shprt_texels"]["maps"] == ["grid_SHPRT_T0", "grid_SHPRT_T1", "grid_SHPRT_T2"]
    assert "SHPRT_T0" not in plane.data.attributes    # a texel bake writes images, not attributes


def test_tiles_and_threads_change_no_bit(scene, monkeypatch):
    sphere = uv_sphere(scene, segments=12, rings=6)
    uv_grid(scene, "floor", segments=2, size=3, location=(0, 0, -0.5))
    texel_bake([sphere], width=24, rays=32, workers=1)
    first, _ = texel_transfer("sphere")
    import shprt_addon.blender.bake.texel_bake as texel_bake_module
    monkeypatch.setattr(texel_bake_module, "default_tile_rows", lambda width, samples: 3)
    texel_bake([sphere], width=24, rays=32, workers=2)
    second, _ = texel_transfer("sphere")
    assert np.array_equal(first, second)


def test_sphere_islands_have_no_empty_texel_within_the_margin(scene):
    sphere = smart_unwrap(uv_sphere(scene))
    result = texel_bake([sphere], width=64, rays=16, dilate=2, occluder_scope="group")
    _, filled = texel_transfer("sphere")
    report = result.objects[0].as_report()
    assert report["filled_texels"] == int(filled.sum()) > report["covered_texels"]
    # Every texel within 2 of a covered texel is filled: rebuild coverage from the report's map.
    from shprt_addon.core.texels.coverage import covered_mask, rasterise_tiles
    from texel_scenes import uv_triangles_of
    covered = covered_mask(rasterise_tiles(uv_triangles_of(sphere), 64, 64), 64, 64)
    ring = covered.copy()
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            shifted = np.zeros_like(covered)
            shifted[max(0, dy):64 + min(0, dy), max(0, dx):64 + min(0, dx)] = \
                covered[max(0, -dy):64 + min(0, -dy), max(0, -dx):64 + min(0, -dx)]
            ring |= shifted
    assert np.array_equal(filled, ring)
    t, _ = texel_transfer("sphere")
    # An isolated sphere sees its whole upper hemisphere from everywhere: AO exactly 1 where filled.
    np.testing.assert_allclose(t[filled][:, 0] / AO_NORMALISER, 1.0, atol=OPEN_TOLERANCE)


def test_save_images_writes_float_exr_that_reads_back_exactly(scene, tmp_path):
    plane = uv_grid(scene, segments=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.5, 0.5, 0.3))
    texel_bake([plane], width=16, rays=32, folder=str(tmp_path))
    t, _ = texel_transfer("grid")
    names = sorted(os.listdir(tmp_path))
    assert names == ["grid_SHPRT_T0.exr", "grid_SHPRT_T1.exr", "grid_SHPRT_T2.exr"]
    loaded = bpy.data.images.load(str(tmp_path / "grid_SHPRT_T0.exr"))
    pixels = np.empty(16 * 16 * 4, dtype=np.float32)
    loaded.pixels.foreach_get(pixels)
    assert np.array_equal(pixels.reshape(16, 16, 4)[..., :3], t[..., :3].astype(np.float32))
    assert t[..., 0].min() < 0.9 * t[..., 0].max()           # the roof shadows part of the plane


def test_quantized_maps_hold_the_codes_bytes(scene, tmp_path):
    from shprt_addon.core.texels.maps import codes_from_packed_maps
    plane = uv_grid(scene, segments=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.5, 0.5, 0.3))
    from shprt_addon.core.codec.compression import CompressionSettings, codec_from_metadata
    texel_bake([plane], width=16, rays=32, dilate=0, compression=CompressionSettings("M2"))
    codec = codec_from_metadata(plane.data["shprt_texels"]["codec"].to_dict())
    t, filled = texel_transfer("grid")
    maps = [np.round(image_rgba(f"grid_SHPRT_Q{j}") * 255).astype(np.uint8).reshape(-1, 4)
            for j in range(-(-codec.bytes_per_vertex // 4))]
    codes = codes_from_packed_maps(maps, codec.bytes_per_vertex)
    expected = codec.encode(t.reshape(-1, 9)[filled.ravel()])
    assert np.array_equal(codes[filled.ravel()], expected)
    assert bpy.data.images["grid_SHPRT_Q0"].packed_file is not None


# --------------------------------------------------------------------------- bad input through the CLI

@pytest.fixture(scope="module")
def texel_blend(addon, tmp_path_factory):
    """A .blend with a good UV grid, a grid without UVs, one with UVs in UDIM tile 1002, one folded onto itself."""
    from bake_scenes import reset_blender
    scene = reset_blender()
    uv_grid(scene, "good", segments=2)
    bare = uv_grid(scene, "bare", segments=2, location=(3, 0, 0))
    bare.data.uv_layers.remove(bare.data.uv_layers[0])
    tiled = uv_grid(scene, "tiled", segments=2, location=(6, 0, 0))
    for loop_uv in tiled.data.uv_layers[0].uv:
        loop_uv.vector = (loop_uv.vector[0] + 1.0, loop_uv.vector[1])
    folded = uv_grid(scene, "folded", segments=2, location=(9, 0, 0))
    for loop_uv in folded.data.uv_layers[0].uv:          # the right half mirrored onto the left
        loop_uv.vector = (0.5 - abs(loop_uv.vector[0] - 0.5), loop_uv.vector[1])
    return save_blend(tmp_path_factory.mktemp("texels") / "texels.blend")


def one_error(result, *words):
    assert result.returncode == 2, result
    assert len(result.errors) == 1 and "Traceback" not in result.stderr, result
    for word in words:
        assert word in result.errors[0], result.errors[0]


@pytest.mark.parametrize("resolution", ["0", "65536", "64x0", "abc"])
def test_bad_resolution_is_one_error_line(texel_blend, tmp_path, resolution):
    result = run_cli("bake", texel_blend, "--objects", "good", "--target", "texels", "--resolution", resolution,
                     "--report", tmp_path / "r.json")
    one_error(result, "--resolution")
    assert not (tmp_path / "r.json").exists()


def test_no_uv_map_is_one_error_line(texel_blend, tmp_path):
    result = run_cli("bake", texel_blend, "--objects", "bare", "--target", "texels", "--resolution", "8",
                     "--report", tmp_path / "r.json")
    one_error(result, "'bare'", "no UV map")
    result = run_cli("bake", texel_blend, "--objects", "good", "--target", "texels", "--uv", "Other",
                     "--resolution", "8", "--report", tmp_path / "r.json")
    one_error(result, "'good'", "'Other'", "--uv")
    assert not (tmp_path / "r.json").exists()


def test_uvs_outside_the_unit_square_are_refused_as_udim_tiles(texel_blend, tmp_path):
    result = run_cli("bake", texel_blend, "--objects", "tiled", "--target", "texels", "--resolution", "8",
                     "--report", tmp_path / "r.json")
    one_error(result, "'tiled'", "outside [0, 1]", "UDIM")


def test_texel_flags_need_the_texel_target(texel_blend, tmp_path):
    result = run_cli("bake", texel_blend, "--objects", "good", "--save-images", tmp_path, "--report",
                     tmp_path / "r.json")
    one_error(result, "--save-images", "--target texels")


def test_overlapping_uvs_warn_and_name_the_faces(texel_blend, tmp_path):
    result = run_cli("bake", texel_blend, "--objects", "folded", "--target", "texels", "--resolution", "16",
                     "--rays", "8", "--report", tmp_path / "r.json", "--save-images", tmp_path / "maps")
    assert result.returncode == 0, result
    notes = [line for line in result.shprt_lines if "overlaps itself" in line]
    assert len(notes) == 1 and "'folded'" in notes[0] and "faces 0, 1, 2, 3 " in notes[0], result.shprt_lines
    report = read_json(tmp_path / "r.json")
    assert report["target"] == "texels" and report["objects"][0]["overlapping_faces"] == [0, 1, 2, 3]
    assert sorted(os.listdir(tmp_path / "maps")) == [f"folded_SHPRT_T{i}.exr" for i in range(3)]


def test_a_map_too_large_for_memory_is_refused_before_tracing(texel_blend, tmp_path):
    """65535 x 65535 texels need 192 GiB for their float maps alone: one line naming the size, before any
    tracing, no report (it was a numpy MemoryError traceback)."""
    result = run_cli("bake", texel_blend, "--objects", "good", "--target", "texels", "--resolution", "65535",
                     "--rays", "4", "--report", tmp_path / "r.json")
    one_error(result, "65535 x 65535", "GiB")
    assert not any("tracing" in line for line in result.progress)
    assert not (tmp_path / "r.json").exists()


def test_a_bake_that_runs_out_of_memory_is_one_line_and_writes_nothing(texel_blend, tmp_path):
    """Memory that runs out during the bake (here a 3 GiB address-space limit, under the machine's memory,
    for 3.8 GiB of maps): one error line naming numpy's request and the setting to lower, no traceback."""
    import resource
    import subprocess
    import sys

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 * 2 ** 30, 3 * 2 ** 30))
    from bake_scenes import REPO, CliResult
    completed = subprocess.run([sys.executable, "-m", "shprt_addon", "bake", str(texel_blend), "--objects", "good",
                                "--target", "texels", "--resolution", "16000", "--rays", "4",
                                "--report", str(tmp_path / "r.json")],
                               cwd=REPO, capture_output=True, text=True, timeout=120, preexec_fn=limit)
    result = CliResult(completed)
    one_error(result, "memory", "resolution")     # (on a machine of under 4 GiB, the refusal before the bake)
    assert not (tmp_path / "r.json").exists()


def test_target_error_that_chooses_more_bands_checks_the_maps_memory_at_those(scene, monkeypatch):
    """The memory check ran at the bands given (3) before the pilot chose more (here 5: 9 float maps instead
    of 3): a map that fits at 3 bands but not at 5 was traced at 5 all the same (at a real size, a numpy
    MemoryError or the swap an hour later). Now the choice is checked before the trace: one line naming the
    bands chosen and the size, and the mesh keeps no bake. 'The machine's memory' is set between the two."""
    from shprt_addon.blender.scene.light_store import store_light
    from shprt_addon.core.texels import texel_memory
    from shprt_addon.core.texels.texel_memory import float_map_bytes
    side = 16
    between = (float_map_bytes(side, side, 3) + float_map_bytes(side, side, 5)) // 2
    monkeypatch.setattr(texel_memory, "physical_memory_bytes", lambda: between)
    # The panel keeps texels to glTF's 3 bands; the command line without --gltf may choose 5, as here.
    from shprt_addon.blender.export import gltf_texel_maps
    monkeypatch.setattr(gltf_texel_maps, "GLTF_MAX_TEXEL_BANDS", 5)
    plate = uv_grid(scene, "plate", segments=4)
    uv_grid(scene, "roof", segments=1, size=1.2, location=(0, 0, 0.3))
    light = np.full((25, 3), 0.5)
    light[0] = 2.0                      # every band lit: the shadow's higher bands shade, 5 bands are needed
    store_light(scene, light, "test")
    for obj in scene.objects:
        obj.select_set(obj is plate)
    bpy.context.view_layer.objects.active = plate
    settings = scene.shprt
    settings.bake_target, settings.bands, settings.rays, settings.assign_preview = 'TEXELS', 3, 8, False
    settings.texel_width = settings.texel_height = side
    settings.target_error = 0.01
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.bake()
    text = str(raised.value).strip()
    assert len(text.splitlines()) == 1, text
    assert "needs 5 bands" in text and f"texel maps of {side} x {side} need" in text, text
    assert "shprt_texels" not in plate.data
    settings.target_error = 0.0        # at the bands given the same map fits, and bakes
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert plate.data["shprt_texels"]["bands"] == 3


def test_saved_maps_stay_in_the_folder_whatever_the_objects_are_called(scene, tmp_path):
    """Objects named '../escape' and 'a/b' (Blender allows both): their maps were written outside the
    folder and into a subfolder. Every file is now directly in the folder, one per map, and each image
    reads its own file back (the images keep the maps' names)."""
    for number, name in enumerate(("../escape", "a/b", "a_b")):
        uv_grid(scene, name, segments=2, location=(3 * number, 0, 0))
    blend = save_blend(tmp_path / "names.blend")
    folder, saved = tmp_path / "maps", tmp_path / "baked.blend"
    result = run_cli("bake", blend, "--target", "texels", "--resolution", "8", "--rays", "4",
                     "--save-images", folder, "--save", saved)
    assert result.returncode == 0, result
    assert sorted(os.listdir(tmp_path)) == ["baked.blend", "maps", "names.blend"]
    files = sorted(os.listdir(folder))
    assert len(files) == 9 and all(os.path.isfile(folder / f) for f in files), files
    bpy.ops.wm.open_mainfile(filepath=str(saved))
    paths = set()
    for name in ("../escape", "a/b", "a_b"):
        for i in range(3):
            image = bpy.data.images[f"{name}_SHPRT_T{i}"]
            path = os.path.realpath(bpy.path.abspath(image.filepath))
            assert os.path.dirname(path) == os.path.realpath(folder), path
            assert tuple(image.size) == (8, 8) and image.has_data is not False
            paths.add(path)
    assert len(paths) == 9                       # 'a/b' and 'a_b' did not share a file
    # A later bake of 'a_b' alone into the same folder writes its own files again, not 'a/b''s.
    before = {f: (folder / f).read_bytes() for f in files}
    again = run_cli("bake", saved, "--objects", "a_b", "--target", "texels", "--resolution", "8", "--rays", "8",
                    "--save-images", folder, "--save", saved)
    assert again.returncode == 0, again
    bpy.ops.wm.open_mainfile(filepath=str(saved))
    mine = {os.path.basename(bpy.path.abspath(bpy.data.images[f"a_b_SHPRT_T{i}"].filepath)) for i in range(3)}
    theirs = {os.path.basename(bpy.path.abspath(bpy.data.images[f"a/b_SHPRT_T{i}"].filepath)) for i in range(3)}
    assert not mine & theirs
    assert all((folder / f).read_bytes() == before[f] for f in theirs)


def test_the_bake_operator_bakes_texels_when_the_panel_says_texels(scene):
    plane = uv_grid(scene, segments=2)
    plane.select_set(True)
    bpy.context.view_layer.objects.active = plane
    settings = scene.shprt
    settings.bake_target = 'TEXELS'
    settings.texel_width, settings.texel_height, settings.rays = 16, 8, 16
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert bpy.data.images["grid_SHPRT_T0"].size[:] == (16, 8)
    assert "SHPRT_T0" not in plane.data.attributes
    settings.texel_uv = "Missing"
    with pytest.raises(RuntimeError, match="no UV map 'Missing'"):
        bpy.ops.shprt.bake()


def test_a_failed_write_leaves_the_previous_maps(scene, monkeypatch):
    plane = uv_grid(scene, segments=2)
    texel_bake([plane], width=8, rays=16)
    before = image_rgba("grid_SHPRT_T0").copy()
    uv_grid(scene, "roof", segments=1, size=1, location=(0.5, 0.5, 0.3))      # the next bake differs
    import shprt_addon.blender.scene.texel_images as texel_images
    real, calls = texel_images._store, []

    def failing_store(image, texel_map, *where):          # (the folder and the file name)
        calls.append(texel_map.name)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(image, texel_map, *where)
    monkeypatch.setattr(texel_images, "_store", failing_store)
    with pytest.raises(OSError, match="disk full"):
        texel_bake([plane], width=8, rays=16)
    assert np.array_equal(image_rgba("grid_SHPRT_T0"), before)
    assert sorted(i.name for i in bpy.data.images) == ["grid_SHPRT_T0", "grid_SHPRT_T1", "grid_SHPRT_T2"]


def test_save_images_into_a_file_is_one_error_line(texel_blend, tmp_path):
    blocker = tmp_path / "maps"
    blocker.write_text("not a folder")
    result = run_cli("bake", texel_blend, "--objects", "good", "--target", "texels", "--resolution", "8",
                     "--save-images", blocker, "--report", tmp_path / "r.json")
    one_error(result, "--save-images", "is a file")
    assert not (tmp_path / "r.json").exists()


def test_packed_maps_survive_saving_and_reopening(scene, tmp_path):
    plane = uv_grid(scene, segments=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.5, 0.5, 0.3))
    texel_bake([plane], width=8, rays=16)
    before = image_rgba("grid_SHPRT_T1").copy()
    path = save_blend(tmp_path / "baked.blend")
    bpy.ops.wm.open_mainfile(filepath=path)
    assert bpy.data.images["grid_SHPRT_T1"].packed_file is not None
    assert np.array_equal(image_rgba("grid_SHPRT_T1"), before)


def test_fit_least_squares_is_refused_for_texels(texel_blend, tmp_path):
    result = run_cli("bake", texel_blend, "--objects", "good", "--target", "texels", "--resolution", "8",
                     "--fit", "least-squares", "--report", tmp_path / "r.json")
    one_error(result, "--target vertices only")
    assert not (tmp_path / "r.json").exists()


def test_target_error_chooses_each_objects_rays_for_texels(scene, tmp_path):
    """--target-error with texels, as with vertices: an open plane far from everything (its transfer is
    exact whatever the rays) gets the fewest rays, a plane under a roof more; each map's metadata holds its
    own rays and the report's rays are each object's samples times its own rays. With --gltf the pilot
    keeps to the bands texel maps carry in glTF."""
    from shprt_addon.blender.export.gltf_texel_maps import GLTF_MAX_TEXEL_BANDS
    from shprt_addon.core.bake.auto_preset import RAY_LADDER
    uv_grid(scene, "open", segments=2, location=(50, 0, 0))
    uv_grid(scene, "shaded", segments=4)
    uv_grid(scene, "roof", segments=1, size=1.2, location=(0, 0, 0.3))
    from world_scenes import environment_world, equirect_cap, float_image
    pixels = equirect_cap(64, 32, (0.6, 0.2, 0.77), 4.0, 20.0) + 0.05       # a small bright cap, a dim sky
    environment_world(scene, float_image("sky", np.dstack([pixels, np.ones(pixels.shape[:2])]).astype(np.float32)))
    blend = save_blend(tmp_path / "two.blend")
    report_path, out = tmp_path / "r.json", tmp_path / "out.blend"
    result = run_cli("bake", blend, "--objects", "open,shaded", "--target", "texels", "--resolution", "16",
                     "--target-error", "1", "--report", report_path, "--save", out)
    assert result.returncode == 0, result
    report = read_json(report_path)
    by_name = {o["name"]: o for o in report["objects"]}
    assert by_name["open"]["preset"]["rays"] == RAY_LADDER[0] < by_name["shaded"]["preset"]["rays"]
    assert report["rays"] == sum(o["sample_points"] * o["preset"]["rays"] for o in report["objects"])
    bpy.ops.wm.open_mainfile(filepath=str(out))
    for name in ("open", "shaded"):
        metadata = bpy.data.objects[name].data["shprt_texels"]
        assert metadata["rays"] == by_name[name]["preset"]["rays"]
        assert metadata["bands"] == report["bands"]
    # A target only more bands meet: with --gltf the choice stays at the bands glTF texel maps carry.
    bands = {}
    for flags in ([], ["--gltf", tmp_path / "out.glb"]):
        run = run_cli("bake", blend, "--objects", "shaded", "--target", "texels", "--resolution", "8",
                      "--target-error", "0.01", "--report", report_path, *flags)
        assert run.returncode == 0, run
        bands[bool(flags)] = read_json(report_path)["bands"]
    assert bands == {False: 5, True: GLTF_MAX_TEXEL_BANDS}


# --------------------------------------------------------------------------- surface error of texel maps

def test_surface_error_of_an_open_plane_is_zero(scene):
    """Open plane: the maps and the reference are both the exact open transfer (the unoccluded-exact
    estimator), so the filtered maps miss it nowhere."""
    from shprt_addon.core.bake.surface_error import SurfaceErrorSettings
    plane = uv_grid(scene, segments=2)
    result = texel_bake([plane], width=8, rays=16, occluder_scope="group", surface_error=SurfaceErrorSettings(200, 64))
    figures = result.objects[0].as_report()["surface_error"]
    assert figures["points"] == 200 and figures["reference_rays"] == 64
    assert figures["ao_rms"] < OPEN_TOLERANCE
    assert dict(plane.data["shprt_texels"]["surface_error"])["points"] == 200


#: The surface error of the roof's shadow on the plate, at 4^2 texels (each texel's transfer spread over
#: an eighth of the plate), is at least this many times the error at 64^2 (measured 7.2x, float and M2).
COARSE_MAP_FACTOR = 2.0


@pytest.mark.parametrize("method", ["float", "M2"])
def test_surface_error_falls_as_the_map_resolves_a_shadow(scene, method):
    """A plate under a small roof: the shadow's edge needs texels; 4^2 misses it, 64^2 follows it. The packed
    maps are read at the nearest texel's decoded code."""
    from shprt_addon.core.bake.surface_error import SurfaceErrorSettings
    from shprt_addon.core.codec.compression import CompressionSettings
    plane = uv_grid(scene, segments=2)
    uv_grid(scene, "roof", segments=1, size=0.8, location=(0.2, 0.1, 0.25))
    errors = {}
    for width in (4, 64):
        result = texel_bake([plane], width=width, rays=64, compression=CompressionSettings(method),
                            surface_error=SurfaceErrorSettings(400, 256))
        errors[width] = result.objects[0].as_report()["surface_error"]["ao_rms"]
    print(f"{method}: surface AO RMS {errors[4]:.4f} at 4^2, {errors[64]:.4f} at 64^2")
    assert errors[4] > COARSE_MAP_FACTOR * errors[64] > 0


def test_surface_error_through_the_command_line(texel_blend, tmp_path):
    result = run_cli("bake", texel_blend, "--objects", "good", "--target", "texels", "--resolution", "8",
                     "--rays", "8", "--surface-error", "50", "--surface-error-rays", "32", "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    figures = read_json(tmp_path / "r.json")["objects"][0]["surface_error"]
    assert figures["points"] == 50 and figures["reference_rays"] == 32 and figures["ao_rms"] >= 0


# --------------------------------------------------------------------------- --denoise on texel maps

#: The denoised 16-ray maps must miss the 1024-ray reference by at most this share of the plain
#: 16-ray maps' miss (AO RMS over the covered texels). Measured 0.82 on this scene (a plane under a
#: roof, 48 x 48 texels: plain 0.0390, denoised 0.0321), as the vertex filter's 0.80 at 32 rays on
#: Suzanne (docs/NOTES-bake.md); a filter that did nothing would give 1.
DENOISED_SHARE = 0.9


def test_denoise_brings_texel_maps_nearer_the_converged_ones(scene):
    """A plane under a square roof, 16 rays per sample, with and without --denoise, against 1024 rays."""
    plane = uv_grid(scene, segments=4, size=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.3, 0.2, 0.4))
    maps = {}
    for name, rays, denoise in (("reference", 1024, False), ("plain", 16, False), ("denoised", 16, True)):
        result = texel_bake([plane], width=48, rays=rays, dilate=0, denoise=denoise)
        maps[name], covered = texel_transfer("grid")
        assert plane.data["shprt_texels"]["denoise"] is denoise
        assert result.objects[0].as_report()["covered_texels"] == int(covered.sum()) == 48 * 48
    ao = {name: t[covered][:, 0] / AO_NORMALISER for name, t in maps.items()}
    plain = np.sqrt(np.mean((ao["plain"] - ao["reference"]) ** 2))
    denoised = np.sqrt(np.mean((ao["denoised"] - ao["reference"]) ** 2))
    print(f"texel AO RMS against 1024 rays: plain {plain:.4f}, denoised {denoised:.4f} ({denoised / plain:.2f})")
    assert denoised < DENOISED_SHARE * plain


def test_denoise_through_the_command_line_for_texels(scene, tmp_path):
    """The maps are filtered (their metadata says so, and they differ from the plain bake's), not only
    the report's flag: the command line once passed --denoise to the report but not to the texel bake.
    A plane under a roof (an open plane's transfer is exact, which no filter changes)."""
    uv_grid(scene, segments=4, size=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.3, 0.2, 0.4))
    blend = save_blend(tmp_path / "roofed.blend")
    maps = {}
    for denoise in (False, True):
        saved = tmp_path / f"denoise_{denoise}.blend"
        result = run_cli("bake", blend, "--objects", "grid", "--target", "texels", "--resolution", "16",
                         "--rays", "8", *(["--denoise"] if denoise else []), "--report", tmp_path / "r.json",
                         "--save", saved)
        assert result.returncode == 0, result
        assert read_json(tmp_path / "r.json")["denoise"] is denoise
        bpy.ops.wm.open_mainfile(filepath=str(saved))
        assert bpy.data.objects["grid"].data["shprt_texels"]["denoise"] is denoise
        maps[denoise], covered = texel_transfer("grid")
    assert not np.array_equal(maps[True][covered], maps[False][covered])
