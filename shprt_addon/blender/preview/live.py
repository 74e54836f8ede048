"""Keeping the viewport preview live: the light follows the world, staleness follows edits.

A depsgraph handler watches for changes:

- When the world (or its node tree) changes and the scene's ``live_light`` is on,
  the light is projected again and written into the SHPRT Preview group and the
  scene. An environment image is projected once and cached in its own frame; a
  rotation of its Mapping node is then only an SH rotation (no new projection, no
  new bake). Worlds that need a Cycles render are left to Project World.
- When any object's geometry or transform, a collection or the scene (its stored
  light) changes, every cached "stale" verdict is dropped: a bake depends on all that
  cast shadows on it and on its light (scene/staleness.py). The panel recomputes the
  verdict for the active object on its next draw, cheaply.
"""

import bpy
from bpy.app.handlers import persistent

from ...core.sh.convolution import apply_window, irradiance_range
from ..scene.light_projection import WINDOW_NAMES
from ..scene.light_store import store_light
from ..scene.world_reader import project_world

_stale_cache = {}
_texture_cache = {}
_busy = [False]


def stale_reason_cached(obj):
    """'' when the active object's bake matches it, else why not (cached until it changes)."""
    key = obj.name
    if key not in _stale_cache:
        from ..scene.attributes import METADATA_KEY
        from ..scene.staleness import stale_reason
        try:
            _stale_cache[key] = stale_reason(obj, obj.data[METADATA_KEY].to_dict(),
                                             bpy.context.evaluated_depsgraph_get())
        except Exception as error:            # the panel must draw whatever happens
            _stale_cache[key] = f"cannot check: {error}"
    return _stale_cache[key]


def live_world_light(scene):
    """(bands**2, 3) windowed light of the scene's world by the direct path, or None when it
    needs a render (the image's own-frame projection is cached between calls)."""
    settings = scene.shprt
    light = project_world(scene, settings.bands, allow_render=False, cache=_texture_cache)
    return None if light is None else apply_window(light.coefficients, WINDOW_NAMES[settings.window])


def refresh_light(scene):
    """Project the world again (direct path) and update the stored light and the preview group."""
    from .material import update_preview_light
    light = live_world_light(scene)
    if light is None:
        return False
    store_light(scene, light, scene.shprt.light_origin or f"world '{scene.world.name}'",
                irradiance_range(light)["min_luminance"])
    update_preview_light(light)
    return True


@persistent
def on_depsgraph_update(scene, depsgraph):
    if _busy[0] or not hasattr(scene, "shprt"):
        return
    _busy[0] = True
    try:
        world_changed = False
        for update in depsgraph.updates:
            target = update.id
            if (isinstance(target, (bpy.types.Scene, bpy.types.Collection)) or isinstance(target, bpy.types.Object)
                    and (update.is_updated_geometry or update.is_updated_transform)):
                _stale_cache.clear()
            if isinstance(target, (bpy.types.World, bpy.types.ShaderNodeTree)):
                world_changed = True
            elif isinstance(target, bpy.types.Image):
                _texture_cache.clear()
        if world_changed and scene.world is not None and scene.shprt.live_light and scene.shprt.light_bands:
            try:
                refresh_light(scene)
            except Exception:          # a half-edited world: keep the last good light
                pass
    finally:
        _busy[0] = False


@persistent
def on_load(_dummy=None):
    _stale_cache.clear()
    _texture_cache.clear()


def register():
    bpy.app.handlers.depsgraph_update_post.append(on_depsgraph_update)
    bpy.app.handlers.load_post.append(on_load)


def unregister():
    for handlers, function in ((bpy.app.handlers.depsgraph_update_post, on_depsgraph_update),
                               (bpy.app.handlers.load_post, on_load)):
        while function in handlers:
            handlers.remove(function)
    _stale_cache.clear()
    _texture_cache.clear()
