"""Rendering a world to an equirect image with Cycles, for worlds the direct path cannot read.

Sky textures, gradients, mixes and anything else are evaluated by Cycles itself, so
the projection is exact up to the render's resolution and samples. The render
happens in a temporary scene that only shares the world; nothing of the user's
scenes or files changes (a world hidden from camera rays is shown for the render
and hidden again), and every temporary datablock and file is removed, even when
the render fails.
"""

import math
import os
import tempfile

import bpy
import numpy as np

from .cycles_settings import configure_cycles

#: Camera rotation (XYZ Euler) that makes Cycles' EQUIRECTANGULAR panorama lay its
#: pixels out exactly like an Environment Texture's equirect image (checked: a
#: rendered world of an image, Closest interpolation, 1 sample, is bit-identical).
PANORAMA_ROTATION = (math.radians(90.0), 0.0, math.radians(-90.0))

#: Samples per pixel, box filter 1 pixel wide: each pixel becomes the mean of the
#: world over its texel (what the projection reads a texel as), and a small sun
#: disc is found by Cycles' low-discrepancy samples rather than missed by one
#: centre sample.
RENDER_SAMPLES = 64


def render_world_equirect(world, width):
    """(width // 2, width, 4) float32 linear radiance of ``world``, row 0 at the bottom."""
    height = max(1, width // 2)
    scene = bpy.data.scenes.new("SHPRT world render")
    camera_data = bpy.data.cameras.new("SHPRT panorama")
    camera = bpy.data.objects.new("SHPRT panorama", camera_data)
    handle, path = tempfile.mkstemp(suffix=".exr", prefix="shprt_world_")
    os.close(handle)
    image = None
    # A world hidden from camera rays (World > Ray Visibility > Camera, common when the
    # HDRI should light but not show) still lights the scene, but a camera render of
    # it is black: show it for the render and restore the user's setting after.
    visibility = getattr(world, "cycles_visibility", None)
    hidden_from_camera = visibility is not None and not visibility.camera
    try:
        if hidden_from_camera:
            visibility.camera = True
        scene.world = world
        configure_cycles(scene, RENDER_SAMPLES)
        scene.cycles.pixel_filter_type = 'BOX'
        scene.cycles.filter_width = 1.0
        scene.cycles.film_exposure = 1.0
        scene.render.film_transparent = False
        scene.render.resolution_x, scene.render.resolution_y = width, height
        scene.render.resolution_percentage = 100
        camera_data.type = 'PANO'
        camera_data.panorama_type = 'EQUIRECTANGULAR'
        camera.rotation_euler = PANORAMA_ROTATION
        scene.collection.objects.link(camera)
        scene.camera = camera
        settings = scene.render.image_settings
        settings.file_format = 'OPEN_EXR'
        settings.color_depth = '32'
        settings.color_mode = 'RGBA'
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True, scene=scene.name)
        image = bpy.data.images.load(path, check_existing=False)
        pixels = np.empty(width * height * image.channels, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        return pixels.reshape(height, width, image.channels)
    finally:
        if hidden_from_camera:
            visibility.camera = False
        if image is not None:
            bpy.data.images.remove(image)
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(camera_data)
        bpy.data.scenes.remove(scene)
        if os.path.exists(path):
            os.remove(path)
