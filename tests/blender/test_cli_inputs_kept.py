"""No output may replace the command's own input (a sweep found each of these wrote over it, exit 0).

``bake IN.blend --report IN.blend`` turned the user's .blend into JSON; ``--json X.exr`` of
``project-env --hdri X.exr`` replaced the image; ``trace JOB --out JOB`` the job with a part;
``apply-job ... --report JOB.npz`` the job. Each is refused before any work, in one line naming
the flag and the file, exit 2, and the input is left byte for byte; the same file under another
spelling (``..``, a symlink, a hard link) is caught too. Saving the input .blend in place with
``--save`` (bake, apply-job) is still allowed.
"""

import hashlib
import os

import bpy
import numpy as np
import pytest

from bake_scenes import assert_one_error_line, cube, grid, reset_blender, run_cli, save_blend
from world_scenes import constant_world, environment_world

pytestmark = pytest.mark.blender

RAYS = 4


def digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def assert_refused_keeping(result, path, before, *names):
    """Exit 2, one 'shprt: error:' line naming ``names``, before any stage began; ``path`` unchanged."""
    assert_one_error_line(result, *names, before_work=True)
    assert digest(path) == before, f"{path} was changed"


@pytest.fixture(scope="module")
def files(addon, tmp_path_factory):
    """(folder, a small .blend, an equirect .exr, a job file and its one part)."""
    folder = tmp_path_factory.mktemp("inputs")
    scene = reset_blender()
    grid(scene, "ground", segments=2)
    cube(scene, "box", size=0.5, location=(0, 0, 0.6))
    constant_world(scene, (0.5, 0.5, 0.5))
    blend = save_blend(folder / "in.blend")
    image = bpy.data.images.new("probe", 16, 8, float_buffer=True)
    image.pixels.foreach_set(np.full(16 * 8 * 4, 0.5, dtype=np.float32))
    image.filepath_raw, image.file_format = str(folder / "probe.exr"), 'OPEN_EXR'
    image.save()
    job, part = folder / "job.npz", folder / "part.npz"
    assert run_cli("bake", blend, "--rays", RAYS, "--export-job", job).returncode == 0
    assert run_cli("trace", job, "--chunk", "1/1", "--out", part).returncode == 0
    return folder, blend, str(folder / "probe.exr"), str(job), str(part)


@pytest.mark.parametrize("flag, spelling", [("--report", "as given"), ("--report", "through '..'"),
                                            ("--export-job", "as given")])
def test_bake_refuses_an_output_onto_its_blend(files, flag, spelling):
    folder, blend, _, _, _ = files
    before = digest(blend)
    target = blend
    if spelling != "as given":
        os.makedirs(os.path.join(folder, "sub"), exist_ok=True)
        target = os.path.join(folder, "sub", "..", "in.blend")
    result = run_cli("bake", blend, "--rays", RAYS, flag, target)
    assert_refused_keeping(result, blend, before, flag, target, "FILE.blend")


def test_bake_refuses_the_hdri_as_its_report_even_through_a_symlink(files):
    folder, blend, probe, _, _ = files
    link = os.path.join(folder, "link.exr")
    if not os.path.lexists(link):
        os.symlink(probe, link)
    before = digest(probe)
    result = run_cli("bake", blend, "--rays", RAYS, "--hdri", probe, "--report", link)
    assert_refused_keeping(result, probe, before, "--report", link, "--hdri")


@pytest.mark.parametrize("which", ["blend", "hdri"])
def test_bake_refuses_an_input_as_its_image_folder(files, which):
    """--save-images names a folder: an input file there is refused (it is a file), before any work."""
    _, blend, probe, _, _ = files
    target = blend if which == "blend" else probe
    before = digest(target)
    result = run_cli("bake", blend, "--rays", RAYS, "--hdri", probe, "--target", "texels", "--resolution", 4,
                     "--save-images", target)
    assert_refused_keeping(result, target, before, "--save-images", target, "not a folder")


def test_bake_refuses_a_hard_link_of_its_blend_as_the_gltf(files):
    folder, blend, _, _, _ = files
    twin = os.path.join(folder, "twin.gltf")
    if not os.path.exists(twin):
        os.link(blend, twin)
    before = digest(blend)
    result = run_cli("bake", blend, "--rays", RAYS, "--gltf", twin)
    assert_refused_keeping(result, blend, before, "--gltf", twin)


@pytest.mark.parametrize("flag", ["--json", "--preview"])
def test_project_env_refuses_its_hdri_as_an_output(files, flag):
    _, _, probe, _, _ = files
    before = digest(probe)
    result = run_cli("project-env", "--hdri", probe, flag, probe)
    assert_refused_keeping(result, probe, before, flag, probe, "--hdri")


def test_project_env_refuses_its_scene_file_as_the_json(files):
    _, blend, _, _, _ = files
    before = digest(blend)
    result = run_cli("project-env", "--scene", blend, "--json", blend)
    assert_refused_keeping(result, blend, before, "--json", blend, "--scene")


def test_trace_refuses_its_job_as_the_part(files):
    _, _, _, job, _ = files
    before = digest(job)
    result = run_cli("trace", job, "--chunk", "1/1", "--out", job)
    assert_refused_keeping(result, job, before, "--out", job, "JOB.npz")


@pytest.mark.parametrize("flag, which", [("--report", "job"), ("--report", "part"), ("--save", "job"),
                                         ("--save", "part"), ("--report", "blend")])
def test_apply_job_refuses_an_output_onto_an_input(files, flag, which):
    _, blend, _, job, part = files
    target = {"job": job, "part": part, "blend": blend}[which]
    before = digest(target)
    result = run_cli("apply-job", blend, job, part, flag, target)
    assert_refused_keeping(result, target, before, flag, target,
                           {"job": "JOB.npz", "part": "PART.npz", "blend": "FILE.blend"}[which])


def test_save_in_place_is_still_allowed(files, tmp_path):
    """--save naming the input .blend saves it in place, for bake and for apply-job."""
    _, blend, _, job, part = files
    own = tmp_path / "own.blend"
    own.write_bytes(open(blend, "rb").read())
    result = run_cli("bake", own, "--rays", RAYS, "--save", own)
    assert result.returncode == 0, result
    bpy.ops.wm.open_mainfile(filepath=str(own), load_ui=False)
    assert "SHPRT_T0" in bpy.data.objects["box"].data.attributes
    fresh = tmp_path / "fresh.blend"
    fresh.write_bytes(open(blend, "rb").read())
    result = run_cli("apply-job", fresh, job, part, "--save", fresh)
    assert result.returncode == 0, result
    bpy.ops.wm.open_mainfile(filepath=str(fresh), load_ui=False)
    assert "SHPRT_T0" in bpy.data.objects["box"].data.attributes


@pytest.fixture
def reading_blend(scene, tmp_path):
    """A .blend whose world reads an image file from disk (not packed) and which links a library:
    (the .blend, the image file, the library file)."""
    image = bpy.data.images.new("sky", 16, 8, float_buffer=True)
    image.pixels.foreach_set(np.full(16 * 8 * 4, 0.5, dtype=np.float32))
    image.filepath_raw, image.file_format = str(tmp_path / "sky.exr"), 'OPEN_EXR'
    image.save()
    environment_world(scene, bpy.data.images.load(str(tmp_path / "sky.exr")))
    grid(scene, "ground", segments=2)
    shelf = cube(None, "shelf", size=0.5, location=(0, 0, 0.6))
    library = str(tmp_path / "props.blend")
    bpy.data.libraries.write(library, {shelf, shelf.data})
    bpy.data.objects.remove(shelf)
    with bpy.data.libraries.load(library, link=True) as (_, target):
        target.objects = ["shelf"]
    scene.collection.objects.link(target.objects[0])
    return save_blend(tmp_path / "reads.blend"), str(tmp_path / "sky.exr"), library


@pytest.mark.parametrize("which", ["image", "library"])
def test_an_output_onto_a_file_the_scene_reads_is_refused_and_nothing_written(reading_blend, tmp_path, which):
    """Files the .blend reads are known only once it is open: the commit checks them before it renames
    anything, so the image or library is left as it was and no other output is written either."""
    blend, image, library = reading_blend
    target, flag = (image, "--report") if which == "image" else (library, "--save")
    before = digest(target)
    other = tmp_path / "other.json" if flag == "--save" else tmp_path / "other.blend"
    result = run_cli("bake", blend, "--objects", "ground", "--rays", RAYS, flag, target,
                     "--report" if flag == "--save" else "--save", other)
    assert result.returncode == 2, result
    assert len(result.errors) == 1 and "Traceback" not in result.stderr, result
    assert flag in result.errors[0] and target in result.errors[0] and which in result.errors[0], result.errors
    assert digest(target) == before and not other.exists()
    assert sorted(n for n in os.listdir(tmp_path) if n.startswith(".")) == []
