"""Cycles set up the one way shprt uses it, and Cycles' own vertex bake.

Cycles serves shprt twice: it renders worlds the direct path cannot read
(world_render.py), and its bake into a FLOAT_COLOR vertex attribute is the project's
validation oracle (the tests and benchmarks hold shprt's AO and irradiance against it).
Both want the same, reproducible Cycles: the CPU, a fixed number of samples, no adaptive
sampling and no denoising (either would make the result depend on more than the samples).
"""

import bpy
import numpy as np


def configure_cycles(scene, samples, seed=None, max_bounces=None):
    """Make ``scene`` render and bake with Cycles on the CPU at exactly ``samples`` samples.

    ``seed`` and ``max_bounces`` are left as the scene has them unless given (a DIRECT
    bake needs no bounces: max_bounces = 0 leaves its values bit-identical and skips
    the indirect paths). Returns the scene.
    """
    scene.render.engine = 'CYCLES'
    cycles = scene.cycles
    cycles.device = 'CPU'
    cycles.samples = samples
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    if seed is not None:
        cycles.seed = seed
    if max_bounces is not None:
        cycles.max_bounces = max_bounces
    return scene


def bake_vertex_colors(scene, objects, bake_type, name, pass_filter=None, keep=True):
    """Cycles' bake of ``bake_type`` ('AO', 'DIFFUSE', ...) into a new FLOAT_COLOR POINT
    attribute ``name`` of each of ``objects``, with the scene's Cycles settings.

    Only ``objects`` are selected; every other visible object of the scene still casts
    shadows. A POINT bake stores the plain mean of each vertex's corners. ``pass_filter``
    (e.g. {'DIRECT'}) is passed on when given; ``keep=False`` removes the attributes
    after reading them.

    Returns a list, per object, of its (v, 4) float32 RGBA values.
    """
    names = []
    for other in scene.objects:
        other.select_set(False)
    for obj in objects:
        attribute = obj.data.color_attributes.new(name, 'FLOAT_COLOR', 'POINT')
        obj.data.color_attributes.active_color = attribute
        names.append(attribute.name)             # "name.001" if the mesh had one already
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]
    scene.render.bake.target = 'VERTEX_COLORS'
    options = {} if pass_filter is None else {"pass_filter": set(pass_filter)}
    bpy.ops.object.bake(type=bake_type, target='VERTEX_COLORS', **options)
    out = []
    for obj, actual in zip(objects, names):
        attributes = obj.data.color_attributes
        values = np.empty(len(obj.data.vertices) * 4, dtype=np.float32)
        attributes[actual].data.foreach_get("color", values)
        out.append(values.reshape(-1, 4))
        if not keep:
            attributes.remove(attributes[actual])
    return out
