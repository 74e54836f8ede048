"""The add-on's settings and stored light, a PropertyGroup at ``scene.shprt``."""

import bpy

from ...core.bands import MAX_BANDS
from ...core.bake.bounces import MAX_BOUNCES
from ...core.bake.fit_bake import FITS
from ...core.bake.transfer import MAX_RAYS
from ...core.codec.compression import AUTO_BUDGETS, DEFAULT_RGB_CODEC, METHODS, RGB_CODECS
from ...core.codec.quantizers import QUANTIZER_KINDS
from ...core.sampling.hemisphere import SAMPLERS
from ...core.sh.convolution import WINDOWS
from ...core.texels.coverage import MAX_TEXEL_SAMPLES
from ...core.texels.texel_settings import BAKE_TARGETS
from ...raytrace.traversal import DEFAULT_TRAVERSAL, TRAVERSALS
from ..scene.bake_inputs import OCCLUDER_SCOPES
from ..scene.light_store import LIGHT_ROWS
from .light_source_properties import SHPRT_PG_light_source
from .light_source_properties import classes as light_source_classes

SAMPLER_DESCRIPTIONS = {
    "fibonacci": ("Fibonacci", "One fixed low-discrepancy set, turned per vertex: the fastest and most accurate"),
    "stratified": ("Stratified", "A jittered grid per vertex, as in Ko & Ko's stratified2D"),
    "sobol": ("Sobol", "An Owen-scrambled Sobol set per vertex"),
}

WINDOW_DESCRIPTIONS = {
    "none": ("None", "Keep the coefficients as projected"),
    "hanning": ("Hanning", "(1 + cos(pi l / w)) / 2, w = bands + 1"),
    "lanczos": ("Lanczos", "sinc(pi l / w), w = bands + 1"),
}

FIT_DESCRIPTIONS = {
    "point": ("Point", "Each vertex gets the transfer traced at it"),
    "least-squares": ("Least Squares", "Also trace samples over the faces and fit the vertex values to them where "
                                       "that is measured to be closer (Kavan, Bargteil and Sloan 2011); "
                                       "vertices only"),
}

METHOD_DESCRIPTIONS = {
    "float": ("Float", "36 bytes: the float coefficients only"),
    "M1": ("M1 (9 bytes)", "8 bits per coefficient, scale-bias (Ko & Ko's Method 1)"),
    "M2": ("M2 (6 bytes)", "8; 6,6,6; 6,4,4,4,4 bits (Ko & Ko's Method 2)"),
    "M3": ("M3 (6 bytes)", "M2's bits with Lloyd-Max levels on the four 4-bit terms"),
    "M4": ("M4 (4 bytes)", "5; 4,4,4; 3,3,3,3,3 bits (Ko & Ko's Method 4)"),
    "auto": ("Automatic", "Bits per coefficient chosen per mesh for the budget"),
}

RGB_CODEC_DESCRIPTIONS = {
    "3x48": ("3 x 48 bits (18 bytes)", "Each colour channel its own 48-bit method (M2/M3, or auto at 48 bits)"),
    "3x32": ("3 x 32 bits (12 bytes)", "Each colour channel its own 32-bit method (M4, or auto at 32 bits)"),
    "48+565": ("48 bits + 5,6,5 colour (8 bytes)", "A 48-bit method of the channels' mean and a 5,6,5 colour "
               "per vertex; good where the bounce has the direct light's shape, weak beside coloured surfaces"),
}

QUANTIZER_DESCRIPTIONS = {
    "midrise": ("Mid-rise", "2^b - 1 steps; the range's ends (and the DC level) are exact"),
    "midtread": ("Mid-tread", "2^b bins reconstructed at their centres"),
}


#: The path settings take '//' (relative to the .blend, as Blender's own do): Blender 4.5 and later are told
#: so by this option (else they warn of every such value and cannot make the path relative); older ones
#: have no such option, and take '//' anyway.
BLEND_RELATIVE_PATH = ({'ANIMATABLE', 'PATH_SUPPORTS_BLEND_RELATIVE'}
                       if "is_path_supports_blend_relative" in bpy.types.Property.bl_rna.properties
                       else {'ANIMATABLE'})


def enum_items(names, descriptions):
    """Blender enum items for a vocabulary the core defines once: identifiers are the core's names
    upper-cased; a name without a description fails at import, so a new core entry is not missed."""
    return [(name.upper(), *descriptions[name]) for name in names]


class SHPRT_PG_settings(bpy.types.PropertyGroup):
    """Settings of shprt for one scene, and the light last projected from its world."""

    bands: bpy.props.IntProperty(
        name="Bands",
        description="SH bands (Ko & Ko's 'order'): 3 bands are 9 coefficients per colour",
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
        subtype='FILE_PATH', default="", options=BLEND_RELATIVE_PATH)
    window: bpy.props.EnumProperty(
        name="Deringing",
        description="Window applied per band to tame the ringing of bright, small lights",
        items=enum_items(WINDOWS, WINDOW_DESCRIPTIONS),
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
        items=enum_items(SAMPLERS, SAMPLER_DESCRIPTIONS),
        default='FIBONACCI')
    traversal: bpy.props.EnumProperty(
        name="Traversal", description="How Embree tests rays against triangles (Blender's BVHTree has one test only)",
        items=[(name.upper(), label, description) for name, label, description in TRAVERSALS],
        default=DEFAULT_TRAVERSAL.upper())
    target_error: bpy.props.FloatProperty(
        name="Target Error",
        description="Shaded RMS error to bake for, in % of the mean irradiance under the stored light: a pilot "
                    "bake then chooses the bands (up to the stored light's), and each object's rays and method. "
                    "0: bake with the settings as they are",
        default=0.0, min=0.0, soft_max=20.0, precision=2)
    fit: bpy.props.EnumProperty(
        name="Fit", description="How vertex values are found from the rays",
        items=enum_items(FITS, FIT_DESCRIPTIONS), default='POINT')
    denoise: bpy.props.BoolProperty(
        name="Denoise",
        description="Filter each object's transfer with its neighbours (vertices: the one-ring; texels: the 3 x 3 "
                    "block), keeping creases and contact shadows; pays at low ray counts on smooth, dense surfaces",
        default=False)
    seed: bpy.props.IntProperty(
        name="Seed", description="Random seed: the same seed gives bit-identical bakes",
        default=0, min=0)
    bounces: bpy.props.IntProperty(
        name="Bounces",
        description="Diffuse bounces gathered on top of the shadowed direct light, with the materials' colours; "
                    "more than 0 also writes the RGB transfer (SHPRT_TR*, SHPRT_TG*, SHPRT_TB*)",
        default=0, min=0, max=MAX_BOUNCES, soft_max=4)
    bounce_tolerance: bpy.props.FloatProperty(
        name="Bounce Tolerance",
        description="Stop early after a bounce that adds less than this fraction of the energy so far (0: never)",
        default=0.0, min=0.0, max=0.99)
    occluder_scope: bpy.props.EnumProperty(
        name="Shadows From",
        description="What casts shadows on the baked objects (the selection chooses only what is baked)",
        items=[(name.upper(), label, description) for name, label, description in OCCLUDER_SCOPES],
        default='SCENE')
    occluders: bpy.props.PointerProperty(
        name="Occluders", type=bpy.types.Collection,
        description="A collection whose objects also cast shadows on the baked objects, whatever their render "
                    "settings, but are not baked themselves")

    apply_modifiers: bpy.props.BoolProperty(
        name="Apply Modifiers",
        description="Bake Selected applies the modifiers that change the topology of baked objects first "
                    "(as bake --apply-modifiers); off: such an object is refused by name",
        default=False)
    make_single_user: bpy.props.BoolProperty(
        name="Make Single User",
        description="Bake Selected gives baked objects that share a mesh their own copy, so that each holds "
                    "its own transfer (as bake --make-single-user); off: they are refused by name",
        default=False)

    bake_target: bpy.props.EnumProperty(
        name="Bake Into",
        description="Per vertex into mesh attributes, or per texel of a UV map into images",
        items=[(name.upper(), label, description) for name, label, description in BAKE_TARGETS],
        default='VERTICES')
    texel_uv: bpy.props.StringProperty(
        name="UV Map", description="The UV map to bake texels into (empty: each mesh's active UV map)", default="")
    texel_width: bpy.props.IntProperty(name="Width", description="Texel map width", default=1024, min=1, max=65535)
    texel_height: bpy.props.IntProperty(name="Height", description="Texel map height", default=1024, min=1,
                                        max=65535)
    texel_samples: bpy.props.IntProperty(
        name="Texel Samples", description="Sample points in a texel that straddles triangles (an edge or a seam)",
        default=4, min=1, max=MAX_TEXEL_SAMPLES)
    texel_dilate: bpy.props.IntProperty(
        name="Margin", description="Texels every UV island grows by, so filtering finds no empty texel "
                                   "(-1: max(2, size / 256))", default=-1, min=-1, max=4096)
    texel_folder: bpy.props.StringProperty(
        name="Image Folder", description="Write the maps here (OpenEXR, PNG for codes); empty: pack them into "
                                         "the .blend", subtype='DIR_PATH', default="",
        options=BLEND_RELATIVE_PATH)

    cluster: bpy.props.StringProperty(
        name="Cluster",
        description="Trace the rays on a Dask cluster (vertex bakes; needs the distributed package): local:N "
                    "starts N worker processes on this machine, tcp://HOST:PORT uses a running Dask scheduler. "
                    "Empty: bake on this machine. Dask's tcp:// is unauthenticated and unencrypted: never point "
                    "this at a scheduler on a public network; across machines use tls://HOST:PORT with "
                    "certificates (docs/DISTRIBUTED.md)",
        default="")

    method: bpy.props.EnumProperty(
        name="Method",
        description="How the transfer is stored per vertex",
        items=enum_items(METHODS, METHOD_DESCRIPTIONS),
        default='FLOAT')
    quantizer: bpy.props.EnumProperty(
        name="Quantizer",
        description="Uniform quantizer of M1-M4",
        items=enum_items(QUANTIZER_KINDS, QUANTIZER_DESCRIPTIONS),
        default='MIDRISE')
    budget: bpy.props.EnumProperty(
        name="Budget",
        description="Bits per vertex of the automatic method",
        items=[(str(bits), f"{bits} bits", f"{bits // 8} bytes per vertex") for bits in AUTO_BUDGETS],
        default='48')
    rgb_codec: bpy.props.EnumProperty(
        name="RGB Codec",
        description="With bounces and a packed method: how the RGB transfer is packed beside the direct codes "
                    "(each channel's method is the Method at the codec's size)",
        items=enum_items(RGB_CODECS, RGB_CODEC_DESCRIPTIONS),
        default=DEFAULT_RGB_CODEC.upper())
    preview_mode: bpy.props.EnumProperty(
        name="Preview",
        description="What the SHPRT Preview material shows",
        items=[('FLOAT', "Float", "Shading from the float transfer"),
               ('DECODED', "Decoded", "Shading from the quantized method's decoded transfer"),
               ('DIFFERENCE', "Difference x10", "How far the decoded shading is from the float shading, x10")],
        default='FLOAT', update=lambda self, context: _preview_mode_changed(self, context))
    light_centre: bpy.props.EnumProperty(
        name="Light Centre",
        description="Where Project Lights sees point, spot and area lights from",
        items=[('GROUP', "Group", "The centre of the meshes' bounds: one light for all of them"),
               ('OBJECT', "Each Object", "Each mesh's own centre: a light per object, stored on its mesh "
                                         "(the preview and the glTF export use it)")],
        default='GROUP')
    live_light: bpy.props.BoolProperty(
        name="Live Light",
        description="Project the world again when it changes or rotates (direct worlds only; sky textures "
                    "and other rendered worlds need Project World), and a stored scene light when it moves, "
                    "turns or changes (that light alone)",
        default=True)
    assign_preview: bpy.props.BoolProperty(
        name="Preview After Bake",
        description="After a bake, give each baked object that has no material the SHPRT Preview material, "
                    "so the viewport shows the bake (objects with materials keep them: Assign Preview Material)",
        default=True)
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
    # The stored light's parts (light_store.py): the world's and each scene light's.
    light_world_bands: bpy.props.IntProperty(
        name="World Light Bands", description="Bands of the world's part of the stored light; 0 when none",
        default=0, min=0, max=MAX_BANDS)
    light_world_coefficients: bpy.props.FloatVectorProperty(
        name="World Light Coefficients", description="The world's part of the stored light, Blender frame",
        size=(LIGHT_ROWS, 3), default=[(0.0, 0.0, 0.0)] * LIGHT_ROWS)
    light_sources: bpy.props.CollectionProperty(type=SHPRT_PG_light_source)
    light_sources_index: bpy.props.IntProperty(name="Active Light Source", default=0, min=0)


def _preview_mode_changed(settings, context):
    from ..preview.material import set_preview_mode
    set_preview_mode(settings.preview_mode)


classes = light_source_classes + (SHPRT_PG_settings,)


def register():
    bpy.types.Scene.shprt = bpy.props.PointerProperty(type=SHPRT_PG_settings)


def unregister():
    del bpy.types.Scene.shprt
