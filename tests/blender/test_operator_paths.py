"""The panel's operators on inputs a user produces that the other tests do not: each failure is one
line naming the object, file or setting, and leaves the previous bake as it was (bpy.ops in background
mode; the modal path's ending through the operator's own _end, since a background Blender has no window
to run a modal operator in)."""

import bpy
import numpy as np
import pytest

from bake_scenes import cube, grid, snapshot
from texel_scenes import uv_grid

from shprt_addon.blender.bake.bake_job import BakeJob
from shprt_addon.blender.bake.texel_bake import TexelBakeJob
from shprt_addon.blender.scene.light_store import store_light
from shprt_addon.blender.ui.operators import SHPRT_OT_bake

pytestmark = pytest.mark.blender

#: What numpy says when a texel map of the settings' largest size cannot be allocated.
NUMPY_OUT_OF_MEMORY = ("Unable to allocate 64.0 GiB for an array with shape (4294836225, 4) and data type "
                       "float32")


def _select(*objects):
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]


def _out_of_memory(*args, **kwargs):
    raise MemoryError(NUMPY_OUT_OF_MEMORY)


@pytest.mark.parametrize("target", ['VERTICES', 'TEXELS'])
def test_a_bake_out_of_memory_is_one_line_naming_the_sizes_and_keeps_the_previous_bake(scene, monkeypatch,
                                                                                       target):
    """A bake whose arrays do not fit (a 65535 x 65535 texel map asks numpy for 64 GiB) is an error line
    naming the settings that size it, not a traceback; the mesh keeps its earlier vertex bake."""
    ground = uv_grid(scene, "ground", segments=4)
    _select(ground)
    scene.shprt.rays = 8
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    before = snapshot(ground.data)
    scene.shprt.bake_target = target
    scene.shprt.texel_width = scene.shprt.texel_height = 65535
    monkeypatch.setattr(TexelBakeJob if target == 'TEXELS' else BakeJob, "run", _out_of_memory)
    # A machine of 1 TiB, so that the check before the bake (core/texels/texel_memory.py: 192 GiB of float
    # maps at this size) lets it start, and the memory runs out during it.
    from shprt_addon.core.texels import texel_memory
    monkeypatch.setattr(texel_memory, "physical_memory_bytes", lambda: 2 ** 40)
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.bake()
    message = str(raised.value).strip()
    assert "Traceback" not in message and len(message.splitlines()) == 1, message
    assert "not enough memory for the bake (Unable to allocate 64.0 GiB" in message
    assert ("65535 x 65535 texels: lower Width and Height" if target == 'TEXELS' else "lower Rays (8)") in message
    assert snapshot(ground.data) == before


def test_the_modal_bake_ending_out_of_memory_reports_one_line(scene):
    """The worker thread's MemoryError, handed to the modal operator's ending, is reported as the
    synchronous bake reports it (not an empty line: str(MemoryError()) is '')."""
    scene.shprt.bake_target = 'TEXELS'

    class Ending:
        error = MemoryError()
        discarded = False

        def __init__(self):
            self.reports = []

        def report(self, kind, text):
            self.reports.append((kind, text))

        _say = SHPRT_OT_bake._say

    class Job:
        def discard(self):
            Ending.discarded = True

    ending = Ending()
    assert SHPRT_OT_bake._end(ending, Job()) == {'CANCELLED'}
    assert Ending.discarded
    assert ending.reports == [({'ERROR'}, "not enough memory for the bake (out of memory); Bake Into Texels at "
                                          "1024 x 1024 texels: lower Width and Height; nothing was changed")]


def _refusal(**settings):
    """Bake Selected's error line with these scene.shprt settings (the bake must be refused)."""
    for name, value in settings.items():
        setattr(bpy.context.scene.shprt, name, value)
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.bake()
    message = str(raised.value).strip()
    assert "Traceback" not in message and len(message.splitlines()) == 1, message
    assert "--" not in message, f"a panel error names a command-line flag: {message}"
    return message


def test_a_modifier_stack_is_refused_naming_the_panels_apply_modifiers_which_then_bakes(scene):
    """A Subdivision modifier changes the topology: the refusal points to the Bake box's Apply Modifiers (it
    said '--apply-modifiers', which a panel user cannot give); turned on, Bake Selected applies and bakes."""
    ground = grid(scene, "ground", segments=2)
    ground.modifiers.new("Subdivision", 'SUBSURF').levels = 1
    _select(ground)
    scene.shprt.rays = 8
    assert "(or turn on Apply Modifiers in the Bake box)" in _refusal()
    assert not any(a.name.startswith("SHPRT_") for a in ground.data.attributes)
    scene.shprt.apply_modifiers = True
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert not ground.modifiers and len(ground.data.vertices) == 25 and "SHPRT_T0" in ground.data.attributes


def test_a_linked_duplicate_is_refused_naming_the_panels_make_single_user_which_then_bakes(scene):
    """Two objects of one mesh, moved apart: the refusal points to the Bake box's Make Single User; turned
    on, each gets its own mesh and transfer. The operator's own option, given by a script, still wins."""
    first = grid(scene, "first", segments=2)
    second = bpy.data.objects.new("second", first.data)
    scene.collection.objects.link(second)
    second.location = (0, 0, 2)
    _select(first, second)
    scene.shprt.rays = 8
    assert "or turn on Make Single User in the Bake box)" in _refusal()
    scene.shprt.make_single_user = True
    with pytest.raises(RuntimeError, match="shares mesh"):
        bpy.ops.shprt.bake(make_single_user=False)
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert first.data is not second.data and all("SHPRT_T0" in o.data.attributes for o in (first, second))


def test_texel_refusals_name_the_panels_settings(scene, tmp_path):
    """Bake Into Texels: no UV map, a UV Map setting the mesh lacks, an Image Folder that is a file, and 5
    bands with a packed method are each one line naming the panel's setting, not a flag."""
    ground = grid(scene, "ground", segments=2)
    _select(ground)
    scene.shprt.rays, scene.shprt.texel_width, scene.shprt.texel_height = 8, 4, 4
    assert "set Bake Into to Vertices" in _refusal(bake_target='TEXELS')
    ground.data.uv_layers.new(name="UVMap")
    assert "no UV map 'Lightmap' (the UV Map setting); it has 'UVMap'" in _refusal(texel_uv="Lightmap")
    a_file = tmp_path / "maps"
    a_file.write_text("")
    assert f"Image Folder '{a_file}' is a file" in _refusal(texel_uv="", texel_folder=str(a_file))
    assert "5 bands need Method Float" in _refusal(texel_folder="", bands=5, method='M2')


def test_the_export_refusal_of_a_4_band_texel_bake_names_the_panels_settings(scene, gltf_hooks, tmp_path):
    ground = uv_grid(scene, "ground", segments=2)
    _select(ground)
    settings = scene.shprt
    settings.rays, settings.bands, settings.bake_target, settings.texel_width, settings.texel_height = \
        8, 4, 'TEXELS', 4, 4
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "out.glb"))
    message = str(raised.value).strip()
    assert "bake texels with Bands 3 or fewer, or Bake Into Vertices" in message and "--" not in message, message
    assert not (tmp_path / "out.glb").exists()


def test_a_texel_bake_that_covers_no_texel_says_so_naming_the_object_and_uv_map(scene, capfd):
    """Every UV corner at one point (an unwrap gone wrong): the texel bake finishes, but says that its maps
    hold nothing (it said only 'baked 1 object(s): 0 rays')."""
    ground = uv_grid(scene, "ground", segments=2)
    for corner in ground.data.uv_layers["UVMap"].data:
        corner.uv = (0.5, 0.5)
    _select(ground)
    settings = scene.shprt
    settings.rays, settings.bake_target, settings.texel_width, settings.texel_height = 8, 'TEXELS', 8, 8
    capfd.readouterr()
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert ("object 'ground': no texel of UV map 'UVMap' is covered at 8 x 8 (its UV faces have no area there)"
            in capfd.readouterr().out)


# Blender 5.0 warns that these path properties do not support the '//' prefix (it is what this test gives).
@pytest.mark.filterwarnings("ignore:.*does not support blend relative:RuntimeWarning")
def test_paths_relative_to_an_unsaved_blend_are_refused_naming_the_setting(scene, tmp_path, monkeypatch):
    """'//' means beside the .blend; before the first save Blender resolves it against its process's working
    folder (wherever Blender was started), where Bake Selected wrote the maps and Export glTF the file.
    Each of Image Folder, the export's path and HDRI is refused by name instead, and nothing is written."""
    monkeypatch.chdir(tmp_path)
    assert not bpy.data.filepath
    ground = uv_grid(scene, "ground", segments=2)
    _select(ground)
    settings = scene.shprt
    settings.rays, settings.bake_target, settings.texel_width, settings.texel_height = 8, 'TEXELS', 4, 4
    settings.texel_folder = "//maps/"
    with pytest.raises(RuntimeError, match=r"Image Folder '//maps/' is relative to the \.blend file, which is "
                                           r"not saved yet"):
        bpy.ops.shprt.bake()
    with pytest.raises(RuntimeError, match=r"glTF export to '//scene.glb' is relative to the \.blend file"):
        bpy.ops.shprt.export_gltf(filepath="//scene.glb")
    settings.light_source, settings.hdri_path = 'HDRI', "//sky.hdr"
    with pytest.raises(RuntimeError, match=r"HDRI '//sky.hdr' is relative to the \.blend file"):
        bpy.ops.shprt.project_world()
    assert list(tmp_path.iterdir()) == [] and "shprt_texels" not in ground.data


def test_export_of_selected_only_with_nothing_selected_says_the_file_is_empty(scene, gltf_hooks, tmp_path, capfd):
    """Selected Only with an empty selection: Blender's exporter writes a file with no object; the operator says
    so (it said only 'exported ...')."""
    grid(scene, "ground", segments=2)
    capfd.readouterr()
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "out.glb"), use_selection=True) == {'FINISHED'}
    assert "Selected Only is on and nothing is selected, so the file holds no object" in capfd.readouterr().out


def test_assign_preview_material_shows_a_texel_bake(scene):
    """A texel bake made with Preview After Bake off: Assign Preview Material gives the object its texel
    preview (the button was greyed out: it looked for a vertex bake only)."""
    ground = uv_grid(scene, "ground", segments=2)
    _select(ground)
    settings = scene.shprt
    settings.rays, settings.bake_target, settings.texel_width, settings.texel_height = 8, 'TEXELS', 4, 4
    settings.assign_preview = False
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert not ground.material_slots
    assert bpy.ops.shprt.assign_preview() == {'FINISHED'}
    assert [slot.material.name for slot in ground.material_slots] == ["SHPRT Texel Preview (ground)"]


def test_the_bake_line_says_exact_codes_where_the_psnr_is_infinite(scene, capfd):
    """A 1-band M1 bake of an open plane is exact: the report line says so, as the panel does (it said
    'coefficient PSNR >= inf dB')."""
    ground = grid(scene, "ground", segments=2)
    _select(ground)
    scene.shprt.rays, scene.shprt.bands, scene.shprt.method = 8, 1, 'M1'
    capfd.readouterr()
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    line = next(text for text in capfd.readouterr().out.splitlines() if "baked 1 object(s)" in text)
    assert line.endswith("; codes exact") and "inf" not in line, line


@pytest.mark.parametrize("target", ['VERTICES', 'TEXELS'])
def test_a_bake_that_shows_its_preview_without_a_stored_light_says_it_is_black(scene, capfd, target):
    """Preview After Bake on, nothing projected yet: the viewport shows the preview material black; Bake
    Selected says why, as Assign Preview Material does (it said nothing). With a light stored it does not."""
    ground = uv_grid(scene, "ground", segments=2)
    _select(ground)
    settings = scene.shprt
    settings.rays, settings.bake_target, settings.texel_width, settings.texel_height = 8, target, 4, 4
    capfd.readouterr()
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert "no light is stored yet: the preview is black until Project World" in capfd.readouterr().out
    store_light(scene, np.eye(9, 3), "a light")
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert "no light is stored yet" not in capfd.readouterr().out


@pytest.mark.parametrize("target", ['VERTICES', 'TEXELS'])
def test_clear_leaves_a_mesh_that_had_no_material_with_none(scene, target):
    """Bake (Preview After Bake) a plane with no material, Clear: it has no material again (the preview it
    was given stayed in its slot and shaded black, or pink with its texel maps gone)."""
    ground = uv_grid(scene, "ground", segments=2)
    _select(ground)
    settings = scene.shprt
    settings.rays, settings.bake_target, settings.texel_width, settings.texel_height = 8, target, 4, 4
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert ground.data.materials[0].name.startswith("SHPRT ")
    assert bpy.ops.shprt.clear() == {'FINISHED'}
    assert len(ground.data.materials) == 0 and not ground.material_slots


def test_target_error_under_a_light_projected_at_3_bands_chooses_up_to_3(scene):
    """Project World at the default 3 bands, then Target Error: the pilot chooses up to the stored light's
    bands, as the setting says (it raised KeyError: 5 from the pilot, which compared all 5 bands)."""
    from world_scenes import constant_world
    ground = grid(scene, "ground", segments=8, size=2.0)
    grid(scene, "roof", segments=1, size=1.2, location=(0, 0, 0.3))
    constant_world(scene, (1.0, 1.0, 1.0))
    assert scene.shprt.bands == 3 and bpy.ops.shprt.project_world() == {'FINISHED'}
    _select(ground)
    scene.shprt.target_error = 2.0
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert 1 <= ground.data["shprt"]["bands"] <= 3


def test_a_target_error_out_of_reach_is_named_as_typed(scene, capfd):
    """Target Error 0.001% (out of reach): the note gives the target as the panel shows it, not the float32's
    0.0010000000474974513."""
    from world_scenes import constant_world
    ground = grid(scene, "ground", segments=2)
    grid(scene, "roof", segments=1, size=1.2, location=(0, 0, 0.3))
    constant_world(scene, (1.0, 1.0, 1.0))
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    _select(ground)
    scene.shprt.target_error = 0.001
    capfd.readouterr()
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    out = capfd.readouterr().out
    assert "Target Error 0.001%: object 'ground' is out of reach" in out and "0.00100000" not in out, out


def test_the_path_settings_take_blend_relative_paths_without_a_warning(scene):
    """HDRI and Image Folder take '//' (the bake and Project World resolve it against the .blend): Blender 5.0
    warned 'does not support blend relative "//" prefix' on each such value, unless they say they do."""
    import warnings
    if "is_path_supports_blend_relative" not in bpy.types.Property.bl_rna.properties:
        pytest.skip("this Blender has no blend-relative mark for path properties (older than 4.5)")
    properties = type(scene.shprt).bl_rna.properties
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in ("hdri_path", "texel_folder"):
            assert properties[name].is_path_supports_blend_relative, name
            setattr(scene.shprt, name, "//beside_the_blend")


def test_the_panel_names_a_stored_light_whose_object_was_deleted(scene):
    """Project Lights, then delete the lamp: it stays in the stored light (nothing re-projects a deleted
    light), and the panel now says so by name instead of listing it as if it were there."""
    from light_scenes import add_light
    from test_panel_draw import draw
    ground = grid(scene, "ground", segments=2)
    lamp = add_light(scene, 'SUN', "Sun", energy=2.0)
    add_light(scene, 'SUN', "Kept", energy=1.0)
    _select(ground)
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    assert not any("Not in the scene any more" in text for text in draw(bpy.context).labels)
    bpy.data.objects.remove(lamp)
    labels = draw(bpy.context).labels
    assert any(text.startswith("Not in the scene any more, still in the stored light: Sun (") for text in labels), labels


def test_a_gltf_whose_bin_would_land_on_a_folder_is_one_line_and_writes_nothing(scene, gltf_hooks, tmp_path):
    """Export glTF, glTF Separate, to out.gltf beside a folder named out.bin: one line naming the buffer (it was
    a traceback from moving the staged files into place), no file written."""
    ground = grid(scene, "ground", segments=2)
    _select(ground)
    scene.shprt.rays = 8
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    (tmp_path / "out.bin").mkdir()
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "out.gltf"), export_format='GLTF_SEPARATE')
    message = str(raised.value).strip()
    assert "Traceback" not in message and len(message.splitlines()) == 1, message
    assert f"its buffer '{tmp_path / 'out.bin'}', written beside it, is a folder" in message, message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"] and not any((tmp_path / "out.bin").iterdir())


def test_a_preview_that_fails_after_the_bake_is_written_keeps_the_bake_and_says_so(scene, capfd, monkeypatch):
    """Showing the preview runs after the bake is written. A failure there (here made to happen) said
    only the error, cancelled the operator (so its undo step was lost) and, for memory, 'nothing was
    changed'; now the bake stays, the operator finishes, and the warning says the bake was written."""
    from shprt_addon.blender.preview import material
    from shprt_addon.blender.scene.attributes import METADATA_KEY
    box = cube(scene, "box")
    box.select_set(True)
    bpy.context.view_layer.objects.active = box
    scene.shprt.rays = 8

    def broken(obj):
        raise ValueError("made to fail")
    monkeypatch.setattr(material, "assign_preview", broken)
    capfd.readouterr()
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert METADATA_KEY in box.data and "SHPRT_T0" in box.data.attributes
    assert "the bake was written, but showing its preview failed: made to fail" in capfd.readouterr().out
