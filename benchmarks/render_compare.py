"""Render a baked scene's shading from float and from M1-decoded transfer, and compare the images.

Used by compression_figures.py --render. Each baked object gets a FLOAT_COLOR attribute
holding its irradiance E = sum_k L_k T_k (RGB) and an emission material showing E / pi
(the radiance of a white Lambertian surface); the world stays visible behind. Cycles
renders with no bounces (emission and background only), the same seed and samples
for both images, so they differ only where the transfer does. The PSNR of the two
images is given with three peaks: the maximum over the whole rendered image (the
world included), the maximum over the objects' pixels, and 255 after an 8-bit sRGB
(Standard view) encoding.
"""

import math
import os
import tempfile

import bpy
import numpy as np

from shprt_addon.blender.preview.render import prepare_preview_render
from shprt_addon.core.codec.compression import design_codec

ATTRIBUTE = "CMP_E"
#: Image width; the height follows the scene's aspect. Small: the figure is a ratio of sums.
WIDTH = 480
#: Samples per pixel (anti-aliasing only: emission and background have no noise).
SAMPLES = 16


def _emission_material():
    material = bpy.data.materials.new("CMP_emission")
    material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    attribute = nodes.new("ShaderNodeAttribute")
    attribute.attribute_name = ATTRIBUTE
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0 / math.pi
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(attribute.outputs["Color"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def _set_irradiance(obj, transfer, light):
    """Write E = T L (RGB) into the object's CMP_E attribute, in SHPRT_T0's domain."""
    mesh = obj.data
    if ATTRIBUTE not in mesh.attributes:
        mesh.color_attributes.new(ATTRIBUTE, 'FLOAT_COLOR', mesh.attributes["SHPRT_T0"].domain)
    e = transfer @ np.asarray(light)[:transfer.shape[1]]
    rgba = np.ones((e.shape[0], 4), dtype=np.float32)
    rgba[:, :3] = e
    mesh.attributes[ATTRIBUTE].data.foreach_set("color", rgba.ravel())
    mesh.update()


def _render(scene, path, transparent=False):
    scene.render.film_transparent = transparent
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(path)
    pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    return pixels.reshape(-1, 4).astype(np.float64)


def _psnr(peak, a, b):
    mse = float(np.mean((a - b) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(peak * peak / mse)


def _srgb8(linear):
    x = np.clip(linear, 0.0, 1.0)
    return np.round(255 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055))


def render_m1_against_float(objects, transfers, light):
    """PSNR of the M1 (mid-rise) render against the float render, three ways; and the coverage."""
    scene = bpy.context.scene
    prepare_preview_render(scene, objects, _emission_material(), WIDTH, SAMPLES, seed=0, max_bounces=0)
    render = scene.render
    render.image_settings.file_format = 'OPEN_EXR'
    render.image_settings.color_depth = '32'
    folder = tempfile.mkdtemp(prefix="shprt_render_")
    images = {}
    for label in ("float", "M1"):
        for obj in objects:
            t = transfers[obj.name]
            if label == "M1":
                codec = design_codec(t, "M1", "midrise")
                t = codec.decode(codec.encode(t))
            _set_irradiance(obj, t, light)
        images[label] = _render(scene, os.path.join(folder, f"{label}.exr"))
    for obj in objects:
        _set_irradiance(obj, transfers[obj.name], light)
    coverage = _render(scene, os.path.join(folder, "alpha.exr"), transparent=True)[:, 3]
    a, b = images["float"][:, :3], images["M1"][:, :3]
    on_objects = coverage > 0.999
    return {
        "width": render.resolution_x, "height": render.resolution_y,
        "object_coverage": float(np.mean(coverage)),
        "image_max": float(a.max()), "object_max": float(a[on_objects].max()),
        "psnr": {
            "peak = max over the rendered image (world included)": _psnr(float(a.max()), a, b),
            "peak = max over the objects' pixels, MSE over the image": _psnr(float(a[on_objects].max()), a, b),
            "peak = max over the objects' pixels, MSE over those pixels":
                _psnr(float(a[on_objects].max()), a[on_objects], b[on_objects]),
            "8-bit sRGB (Standard view), peak 255, whole image": _psnr(255.0, _srgb8(a), _srgb8(b)),
        },
    }
