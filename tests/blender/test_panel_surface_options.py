"""The panel's Fit and Denoise (scene.shprt.fit, .denoise): offered, used by the bake operator for
vertices and texels, refused in one line where the command line refuses them, and set by the presets."""

import bpy
import numpy as np
import pytest

from bake_scenes import cube, grid, snapshot
from texel_scenes import texel_transfer, uv_grid

from shprt_addon.blender.scene.attributes import METADATA_KEY, read_transfer
from shprt_addon.core.bake.fit_bake import FITS

pytestmark = pytest.mark.blender

RAYS = 16


def _selected(objects):
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]
    return objects


def _ground_under_box(scene):
    """A ground grid half under a box: a contact shadow the filter and the fit both act on."""
    return _selected([grid(scene, "ground", segments=8, size=2.0), cube(scene, "box", size=0.5, location=(0, 0, 0.3))])


def test_the_panel_offers_fit_and_denoise_from_the_core_vocabulary(scene):
    from test_panel_draw import draw
    assert [i.identifier for i in scene.shprt.bl_rna.properties["fit"].enum_items] == [f.upper() for f in FITS]
    assert (scene.shprt.fit, scene.shprt.denoise) == ('POINT', False)
    _ground_under_box(scene)
    props = draw(bpy.context).props
    assert "fit" in props and "denoise" in props
    scene.shprt.bake_target = 'TEXELS'
    props = draw(bpy.context).props
    assert "fit" not in props and "denoise" in props        # texels are traced where they are
    # ... but a Fit left at Least Squares (set for vertices, then Bake Into: Texels), which a texel bake
    # refuses by name, stays on view so that it can be set back (it was hidden: the refusal named a setting
    # the panel did not show).
    scene.shprt.fit = 'LEAST-SQUARES'
    assert "fit" in draw(bpy.context).props


def test_the_bake_operator_denoises_and_fits_as_set(scene):
    """Denoise on filters the vertex transfer (the metadata says so and the values move); Fit Least
    Squares is recorded and traces its samples on top of the point bake."""
    ground, box = _ground_under_box(scene)
    scene.shprt.rays = RAYS
    values = {}
    for fit, denoise in (('POINT', False), ('POINT', True), ('LEAST-SQUARES', False)):
        scene.shprt.fit, scene.shprt.denoise = fit, denoise
        assert bpy.ops.shprt.bake() == {'FINISHED'}
        metadata = ground.data[METADATA_KEY]
        assert metadata["fit"] == fit.lower() and bool(metadata["denoise"]) is denoise
        values[fit, denoise] = read_transfer(ground.data, 3)
        assert np.all(np.isfinite(values[fit, denoise]))
    assert not np.array_equal(values['POINT', True], values['POINT', False])


def test_the_bake_operator_denoises_texel_maps(scene):
    plane = _selected([uv_grid(scene, segments=4, size=2), uv_grid(scene, "roof", segments=1, size=1,
                                                                      location=(0.3, 0.2, 0.4))])[0]
    s = scene.shprt
    s.rays, s.bake_target, s.texel_width, s.texel_height, s.assign_preview = 8, 'TEXELS', 16, 16, False
    maps = {}
    for denoise in (False, True):
        s.denoise = denoise
        assert bpy.ops.shprt.bake() == {'FINISHED'}
        assert plane.data["shprt_texels"]["denoise"] is denoise
        maps[denoise], covered = texel_transfer(plane.name)
    assert not np.array_equal(maps[True][covered], maps[False][covered])


@pytest.mark.parametrize("settings, message", [
    ({"fit": 'LEAST-SQUARES', "denoise": True}, "Denoise filters the point fit; Fit Least Squares"),
    ({"fit": 'LEAST-SQUARES', "bake_target": 'TEXELS'}, "Fit Least Squares works with Bake Into: Vertices only"),
    ({"fit": 'LEAST-SQUARES', "cluster": "local:1"}, "Cluster traces the point fit only"),
])
def test_a_combination_the_bake_refuses_is_one_line_and_keeps_the_previous_bake(scene, settings, message):
    objects = _ground_under_box(scene)
    scene.shprt.rays = RAYS
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    before = [snapshot(o.data) for o in objects]
    for name, value in settings.items():
        setattr(scene.shprt, name, value)
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.bake()
    text = str(raised.value).strip()
    assert len(text.splitlines()) == 1 and message in text, text
    assert [snapshot(o.data) for o in objects] == before


def test_presets_set_fit_and_only_preview_denoises(scene):
    s = scene.shprt
    s.fit, s.denoise = 'LEAST-SQUARES', False
    bpy.ops.shprt.apply_preset(preset='PREVIEW')
    assert (s.rays, s.fit, s.denoise) == (32, 'POINT', True)
    for preset in ('DRAFT', 'PRODUCTION', 'FINAL', 'MOBILE'):
        s.denoise = True
        bpy.ops.shprt.apply_preset(preset=preset)
        assert (s.fit, s.denoise) == ('POINT', False), preset


# --------------------------------------------------------------------------- Target Error

def _project_a_light(scene):
    """A constant world projected to 5 bands (the pilot may choose any band count up to the stored light's)."""
    from world_scenes import constant_world
    constant_world(scene, (1.0, 1.0, 1.0))
    scene.shprt.bands = 5
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    scene.shprt.bands = 3


def test_target_error_lets_the_pilot_choose_each_objects_rays(scene):
    """As bake --target-error: an open plane far from everything (exact at any rays) gets the fewest rays,
    a plane under a roof more, and each mesh's metadata holds its own rays."""
    from shprt_addon.core.bake.auto_preset import RAY_LADDER
    open_plane = grid(scene, "open", segments=4, size=2.0, location=(50, 0, 0))
    shaded = grid(scene, "shaded", segments=8, size=2.0)
    grid(scene, "roof", segments=1, size=1.2, location=(0, 0, 0.3))
    _project_a_light(scene)
    _selected([open_plane, shaded])
    scene.shprt.target_error, scene.shprt.rays = 1.0, 7
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert open_plane.data[METADATA_KEY]["rays"] == RAY_LADDER[0] < shaded.data[METADATA_KEY]["rays"]
    assert scene.shprt.rays == 7                      # the panel's own setting is left as it was


def test_target_error_without_a_light_or_with_a_cluster_is_one_line_and_changes_nothing(scene):
    objects = _ground_under_box(scene)
    scene.shprt.rays, scene.shprt.target_error = RAYS, 2.0
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.bake()
    text = str(raised.value).strip()
    assert len(text.splitlines()) == 1 and "Target Error needs a stored light" in text, text
    assert all(METADATA_KEY not in o.data for o in objects)
    _project_a_light(scene)
    scene.shprt.cluster = "local:1"
    with pytest.raises(RuntimeError, match="Cluster traces the settings as they are; set Target Error to 0"):
        bpy.ops.shprt.bake()
    assert all(METADATA_KEY not in o.data for o in objects)


def test_the_panel_says_the_target_error_chooses_the_bands_for_the_group(scene):
    """Under Target Error the panel said 'Bands, rays and method: chosen per object', but one band count is
    chosen for all the objects baked together (one light lights them all); only rays and method are each
    object's."""
    from test_panel_draw import draw
    _ground_under_box(scene)
    assert not any("Chosen" in text for text in draw(bpy.context).labels)
    scene.shprt.target_error = 1.0
    labels = draw(bpy.context).labels
    assert "Chosen: the bands for all, rays and method per object" in labels, labels


def test_esc_during_the_target_error_pilot_cancels_it(scene):
    """The panel's worker thread ran the pilot (3000 points x 64 rays, twice, per object) without looking at
    Esc, then the bake looked: a large selection waited for every object's pilot. Now the pilot's own
    traces stop at the next block once Esc is pressed: cancelled before the pilot has chosen, the mesh as it was."""
    from shprt_addon.blender.ui.operators import panel_bake_job
    from shprt_addon.core.bake.transfer import BakeCancelled
    ground, box = _ground_under_box(scene)
    _project_a_light(scene)
    scene.shprt.target_error, scene.shprt.rays = 1.0, RAYS
    job = panel_bake_job(bpy.context)
    asked = []

    def esc_once_the_pilot_traces():              # the modal operator's cancel_requested, after the first look
        asked.append(True)
        return len(asked) > 1

    try:
        with pytest.raises(BakeCancelled):
            job.run(should_cancel=esc_once_the_pilot_traces)
        assert job.chosen is None, "cancelled inside the pilot, not after it"
    finally:
        job.discard()
    assert METADATA_KEY not in ground.data and METADATA_KEY not in box.data


def test_target_error_on_texels_keeps_to_the_bands_gltf_carries(scene):
    """A tight target under a small bright light wants 5 bands: vertices get them; texel maps keep to the 3
    that Export glTF carries (as bake --target-error --gltf does), so the panel's own export takes the bake."""
    from shprt_addon.blender.export.gltf_texel_maps import GLTF_MAX_TEXEL_BANDS
    from world_scenes import environment_world, equirect_cap, float_image
    plate = uv_grid(scene, "plate", segments=4, size=2)
    uv_grid(scene, "roof", segments=1, size=1.2, location=(0, 0, 0.3))
    pixels = equirect_cap(64, 32, (0.6, 0.2, 0.77), 4.0, 20.0) + 0.05
    environment_world(scene, float_image("sky", np.dstack([pixels, np.ones(pixels.shape[:2])]).astype(np.float32)))
    scene.shprt.bands = 5
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    _selected([plate])
    s = scene.shprt
    s.target_error, s.texel_width, s.texel_height, s.assign_preview = 0.01, 8, 8, False
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert plate.data[METADATA_KEY]["bands"] == 5
    s.bake_target = 'TEXELS'
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert plate.data["shprt_texels"]["bands"] == GLTF_MAX_TEXEL_BANDS
