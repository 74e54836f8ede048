"""The add-on's settings and stored light, a PropertyGroup at ``scene.shprt``."""

import bpy

from ..core.bands import MAX_BANDS
from ..core.hemisphere_sampling import SAMPLERS
from ..core.transfer import MAX_RAYS

SAMPLER_DESCRIPTIONS = {
    "fibonacci": ("Fibonacci", "One fixed low-discrepancy set, turned per vertex: the fastest and most accurate"),
    "stratified": ("Stratified", "A jittered grid per vertex, as in the seed's stratified2D"),
    "sobol": ("Sobol", "An Owen-scrambled Sobol set per vertex"),
}

#: The stored light holds up to MAX_BANDS bands: (bands**2, RGB).
LIGHT_ROWS = MAX_BANDS * MAX_BANDS


class SHPRT_PG_settings(bpy.types.PropertyGroup):
    """Settings of shprt for one scene, and the light last projected from its world."""

    bands: bpy.props.IntProperty(
        name="Bands",
        description="SH bands (the seed's 'order'): 3 bands are 9 coefficients per colour",
        default=3, min=1, max=MAX_BANDS)
    light_source: bpy.props.EnumProperty(
        name="Light",
        description="Where the light coefficients come from",
        items=[('WORLD', "World", "Project the scene's world"),
               ('HDRI', "HDRI File", "Project an equirect image file, as a world with default mapping")],
        default='WORLD')
    hdri_path: bpy.props.StringProperty(
        name="HDRI",
        description="Equirect environment image used when the light source is an HDRI file",
        subtype='FILE_PATH', default="")
    window: bpy.props.EnumProperty(
        name="Deringing",
        description="Window applied per band to tame the ringing of bright, small lights",
        items=[('NONE', "None", "Keep the coefficients as projected"),
               ('HANNING', "Hanning", "(1 + cos(pi l / w)) / 2, w = bands + 1"),
               ('LANCZOS', "Lanczos", "sinc(pi l / w), w = bands + 1")],
        default='NONE')
    world_render_width: bpy.props.IntProperty(
        name="World Render Width",
        description="Width of the equirect render used for worlds that are not a plain "
                    "environment image (sky textures, mixes); the height is half of it",
        default=256, min=16, max=8192)

    rays: bpy.props.IntProperty(
        name="Rays",
        description="Shadow rays per vertex; error falls roughly as 1 / rays^0.75 with the Fibonacci sampler",
        default=256, min=1, max=MAX_RAYS, soft_max=4096)
    sampler: bpy.props.EnumProperty(
        name="Sampler", description="How ray directions are chosen",
        items=[(name.upper(), *SAMPLER_DESCRIPTIONS[name]) for name in SAMPLERS],
        default='FIBONACCI')
    seed: bpy.props.IntProperty(
        name="Seed", description="Random seed: the same seed gives bit-identical bakes",
        default=0, min=0)
    occluders: bpy.props.PointerProperty(
        name="Occluders", type=bpy.types.Collection,
        description="Objects that cast shadows on the baked objects but are not baked themselves")

    export_ao_colour: bpy.props.BoolProperty(
        name="AO as COLOR_0",
        description="glTF export: write the ambient occlusion as COLOR_0, so that plain glTF viewers show something",
        default=True)

    # The stored light (read and written by light_store.py).
    light_bands: bpy.props.IntProperty(
        name="Light Bands", description="Bands of the stored light; 0 when none is stored",
        default=0, min=0, max=MAX_BANDS)
    light_coefficients: bpy.props.FloatVectorProperty(
        name="Light Coefficients",
        description="SH light coefficients (rows k = l(l+1)+m, RGB), Blender frame",
        size=(LIGHT_ROWS, 3), default=[(0.0, 0.0, 0.0)] * LIGHT_ROWS)
    light_origin: bpy.props.StringProperty(
        name="Light Origin", description="What the stored light was projected from, and how",
        default="")
    light_min_irradiance: bpy.props.FloatProperty(
        name="Minimum Irradiance",
        description="Lowest luminance of the stored light's irradiance over the sphere; "
                    "negative means ringing", default=0.0)


classes = (SHPRT_PG_settings,)


def register():
    bpy.types.Scene.shprt = bpy.props.PointerProperty(type=SHPRT_PG_settings)


def unregister():
    del bpy.types.Scene.shprt
