"""Keeping the viewport preview live: the light follows the world, staleness follows edits.

A depsgraph handler watches for changes:

- When the scene's world (or its node tree, or a node group inside it) changes, the
  scene's ``live_light`` is on and its light source is the world, the light is
  projected again and written into the SHPRT Preview group and the scene. Live
  updates follow only the source the user chose: with Light = HDRI File, edits of
  the world leave the stored (file's) light alone, and edits of materials (whose
  node trees are ShaderNodeTrees too) never count as world changes. An environment
  image is projected once and cached in its own frame; a rotation of its Mapping node
  is then only an SH rotation (no new projection, no new bake). Worlds that need a
  Cycles render are left to Project World.
- When any object's geometry or transform, a collection or the scene (its stored
  light) changes, every cached "stale" verdict is dropped: a bake depends on all that
  cast shadows on it and on its light (scene/staleness.py). The panel recomputes the
  verdict for the active object on its next draw, cheaply. A material, its node tree or
  an image changing drops them too: a bake with bounces depends on the colours it read.
"""

import bpy
from bpy.app.handlers import persistent

from ...core.sh.convolution import apply_window, irradiance_range
from ..scene.light_projection import WINDOW_NAMES
from ..scene.light_store import store_light, stored_light
from .live_lights import changed_light_names, refresh_light_sources
from ..scene.world_reader import project_world

_stale_cache = {}
_texture_cache = {}
_busy = [False]


def stale_reason_cached(obj):
    """'' when the active object's bake matches it, else why not (cached until it changes)."""
    key = obj.name
    if key not in _stale_cache:
        from ..scene.attributes import METADATA_KEY
        from ..scene.staleness import stale_reason, texel_stale_reason
        try:
            depsgraph = bpy.context.evaluated_depsgraph_get()
            if METADATA_KEY in obj.data:
                _stale_cache[key] = stale_reason(obj, obj.data[METADATA_KEY].to_dict(), depsgraph)
            else:                              # a texel bake (the mesh holds one bake, of one kind)
                _stale_cache[key] = texel_stale_reason(obj, depsgraph)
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
    """Project the world again (direct path) and update the stored light and the preview group;
    False (nothing changed) when the light source is not the world or the world needs a render."""
    from .material import update_preview_light
    if scene.shprt.light_source != 'WORLD':
        return False              # the stored light is a file's: the world does not replace it
    light = live_world_light(scene)
    if light is None:
        return False
    store_light(scene, light, scene.shprt.light_origin or f"world '{scene.world.name}'",
                irradiance_range(light)["min_luminance"])
    update_preview_light(stored_light(scene))          # the total: the world and the scene lights
    return True


def world_node_trees(world):
    """Names of the node trees a world's shading depends on: its own and every group inside, nested."""
    found = set()
    pending = [world.node_tree] if world is not None and world.node_tree is not None else []
    while pending:
        tree = pending.pop()
        if tree.name in found:
            continue
        found.add(tree.name)
        pending += [n.node_tree for n in tree.nodes if n.type == 'GROUP' and n.node_tree is not None]
    return found


def changes_the_world(update, world, trees):
    """Whether a depsgraph update is of ``world`` or of a node tree its shading uses."""
    target = getattr(update.id, "original", update.id)
    if isinstance(target, bpy.types.World):
        return world is not None and target == world
    if isinstance(target, bpy.types.ShaderNodeTree):
        # A world's embedded tree is named "Shader Nodetree" like a material's: compare the objects.
        if world is not None and target == world.node_tree:
            return True
        return not target.is_embedded_data and target.name in trees
    return False


def follows_world(settings):
    """Whether live updates re-project the world: Live Light on, a light stored, Light = World."""
    return settings.live_light and settings.light_bands and settings.light_source == 'WORLD'


@persistent
def on_depsgraph_update(scene, depsgraph):
    if _busy[0] or not hasattr(scene, "shprt"):
        return
    _busy[0] = True
    try:
        world_changed = False
        world = scene.world
        trees = world_node_trees(world) if follows_world(scene.shprt) else set()
        for update in depsgraph.updates:
            target = update.id
            if (isinstance(target, (bpy.types.Scene, bpy.types.Collection)) or isinstance(target, bpy.types.Object)
                    and (update.is_updated_geometry or update.is_updated_transform)):
                _stale_cache.clear()
            elif isinstance(target, bpy.types.Image):
                _texture_cache.clear()
                _stale_cache.clear()         # a bake with bounces read image colours
            elif isinstance(target, (bpy.types.Material, bpy.types.ShaderNodeTree)):
                _stale_cache.clear()         # ... and material colours (scene/staleness_albedo.py)
                if trees and changes_the_world(update, world, trees):
                    world_changed = True
            elif trees and changes_the_world(update, world, trees):
                world_changed = True
        if scene.shprt.live_light and len(scene.shprt.light_sources):
            refresh_light_sources(scene, changed_light_names(depsgraph, scene), depsgraph)   # moved lights alone
        if world_changed:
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
