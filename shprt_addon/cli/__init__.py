"""The headless command line: ``python -m shprt_addon CMD ...`` and ``blender -b -c shprt CMD ...``.

Commands and their flags are documented in docs/INTERFACE.md. Bad input exits with
status 2 and one ``shprt: error:`` line on stderr. Every output is checked before any
work starts and written whole, all of a run's outputs or none (outputs.py); progress
goes to stderr (progress.py).
"""

import argparse
import json
import os
import sys

from ..core.bake.fit_bake import FITS
from ..core.bands import MAX_BANDS
from ..core.codec.compression import AUTO_BUDGETS, DEFAULT_RGB_CODEC, METHODS, OBJECTIVES, RGB_CODECS
from ..core.codec.quantizers import QUANTIZER_KINDS
from ..core.lights.sources import LIGHT_CENTRES
from ..core.sampling.hemisphere import SAMPLERS
from ..core.sh.convolution import AUTO_WINDOW, DEFAULT_WINDOW, WINDOWS
from ..raytrace.traversal import DEFAULT_TRAVERSAL, TRAVERSAL_NAMES, TRAVERSALS
from . import jobs, notes
from .errors import EXIT_BAD_INPUT, CommandError
from .native_output import QuietOutput, held_output, replay
from .outputs import Outputs, check_gltf_output, check_output_path
from .progress import Progress

__all__ = ["CommandError", "EXIT_BAD_INPUT", "build_parser", "main", "blender_command", "export_gltf"]

#: Every --window choice: the fixed windows and the automatic one.
WINDOW_CHOICES = WINDOWS + (AUTO_WINDOW,)
#: The flags a bake's result can be kept with; a bake needs at least one. Flags not
#: (yet) in the parser are left out of the refusal's message.
BAKE_OUTPUT_FLAGS = ("--save", "--gltf", "--report", "--export-job")
#: render-preview --out: the image format follows the file's extension.
IMAGE_FORMATS = {".png": 'PNG', ".jpg": 'JPEG', ".jpeg": 'JPEG', ".exr": 'OPEN_EXR'}
LIGHTS_HELP = ("which light: all (default: the world plus every light that renders), world, none, or "
               "NAME,NAME (those lights; add 'world' to the names for the world too)")
#: What render-preview --mode shows (the preview material's modes).
PREVIEW_MODES = ("float", "decoded", "difference")


def help_text(text):
    """``text`` as argparse help: its ``%`` signs doubled (argparse formats help with ``%``, so a
    description like '8% of rays' from a list would break ``--help``)."""
    return text.replace("%", "%%")


#: bake --traversal's help, from the list's descriptions (raytrace/traversal.py).
TRAVERSAL_HELP = help_text("how Embree tests rays against triangles: " + "; ".join(
    f"{name}{' (default)' if name == DEFAULT_TRAVERSAL else ''}: {description}"
    for name, _, description in TRAVERSALS))


def _bands(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"bands must be a whole number, got {text!r}") from None
    if not 1 <= value <= MAX_BANDS:
        raise argparse.ArgumentTypeError(f"bands must be between 1 and {MAX_BANDS}, got {value}")
    return value


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr, still exit status 2."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"shprt: error: {self.prog.split()[-1]}: {message}\n")


# --------------------------------------------------------------------------- the parser

def _add_common(command):
    command.add_argument("--quiet", action="store_true", help="print no progress on stderr, and keep Blender's own lines off stdout "
                         "(only shprt's lines)")


def _add_project_env(commands):
    env = commands.add_parser("project-env", help="project an environment to SH light coefficients")
    source = env.add_mutually_exclusive_group(required=True)
    source.add_argument("--hdri", metavar="IMAGE",
                        help="equirect image, taken as a world Environment Texture (default mapping, strength 1)")
    source.add_argument("--scene", metavar="FILE.blend", help="use this file's scene world")
    env.add_argument("--scene-name", metavar="NAME",
                     help="with --scene: the scene of that file whose world is used (default: the file's active "
                          "scene); --scene names the file here, as it always has")
    env.add_argument("--bands", type=_bands, default=3, help="SH bands (default 3: 9 coefficients)")
    env.add_argument("--json", metavar="OUT.json", help="write the coefficients as JSON")
    env.add_argument("--preview", metavar="OUT.png",
                     help="write a PNG: the radiance (the world and the --lights scene lights, seen from the "
                          "centre; lights smaller than a pixel are left out of it, with a note) | the total's SH "
                          "reconstruction | irradiance / pi")
    env.add_argument("--window", choices=WINDOW_CHOICES, default=DEFAULT_WINDOW,
                     help=f"deringing window applied to the coefficients (default {DEFAULT_WINDOW}; auto: the "
                          "widest Hanning window whose irradiance is non-negative over the sphere; bake's auto "
                          "looks at its shadowed vertices instead)")
    env.add_argument("--render-width", type=int, default=256, metavar="PIXELS",
                     help="equirect width used when the world must be rendered by Cycles (default 256)")
    env.add_argument("--lights", default="all", metavar="all|world|none|NAME,NAME", help=LIGHTS_HELP)
    _add_common(env)


def _add_bake(commands):
    bake = commands.add_parser("bake", help="bake SH transfer into mesh color attributes")
    bake.add_argument("blend", metavar="FILE.blend")
    bake.add_argument("--scene", metavar="NAME", help="the scene to bake (default: the file's active scene)")
    bake.add_argument("--objects", metavar="NAME,NAME",
                      help="objects to bake as one group (default: every visible mesh object)")
    bake.add_argument("--occluders", metavar="group|COLLECTION",
                      help="what casts shadows besides the baked objects: by default every visible object that "
                           "renders; 'group' only the baked objects; a collection's name adds its objects "
                           "('group,NAME' both)")
    bake.add_argument("--hdri", metavar="IMAGE", help="light the bake and the report with this image instead of the world")
    bake.add_argument("--window", choices=WINDOW_CHOICES, default=DEFAULT_WINDOW,
                      help=f"deringing window applied to the stored light (default {DEFAULT_WINDOW}; auto: the widest "
                           "Hanning window that shades every baked vertex non-negatively; docs/NOTES-window.md)")
    bake.add_argument("--bands", type=_bands, default=3, help="SH bands (default 3)")
    bake.add_argument("--rays", type=int, default=256, help="shadow rays per vertex (default 256)")
    bake.add_argument("--method", default="float", choices=METHODS,
                      help="storage: float, Ko & Ko's M1 (9 bytes), M2/M3 (6), M4 (4), or auto (--budget bits)")
    bake.add_argument("--quantizer", default="midrise", choices=QUANTIZER_KINDS,
                      help="uniform quantizer of M1-M4 (default midrise: range ends, so the DC level, exact)")
    bake.add_argument("--budget", type=int, default=48, choices=AUTO_BUDGETS,
                      help="bits per vertex of --method auto (default 48)")
    bake.add_argument("--objective", default="coefficients", choices=OBJECTIVES,
                      help="what --method auto minimises: coefficient error (default) or the shaded error "
                           "under the bake's light (needs a light; the codes keep their error when that light "
                           "turns, not under another light)")
    bake.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    bake.add_argument("--target-error", type=float, metavar="PERCENT",
                      help="pick bands, rays and method automatically for this shaded RMS error (%% of the mean "
                           "irradiance; a pilot bake measures noise, truncation and quantization on this scene)")
    bake.add_argument("--sampler", default="fibonacci", choices=SAMPLERS, help="ray directions (default fibonacci)")
    bake.add_argument("--traversal", default=DEFAULT_TRAVERSAL, choices=TRAVERSAL_NAMES, help=TRAVERSAL_HELP)
    bake.add_argument("--make-single-user", action="store_true",
                      help="give objects that share a mesh their own copy instead of refusing")
    bake.add_argument("--apply-modifiers", action="store_true",
                      help="apply topology-changing modifiers of baked objects instead of refusing")
    bake.add_argument("--bounces", type=int, default=0, metavar="N",
                      help="diffuse bounces gathered on top of the shadowed direct light (default 0); "
                           "N > 0 also writes the RGB transfer SHPRT_TR*, SHPRT_TG*, SHPRT_TB* (texels: the "
                           "maps <object>_SHPRT_TR*, _TG*, _TB*)")
    bake.add_argument("--albedo", metavar="R,G,B",
                      help="with --bounces: this diffuse albedo for every surface instead of the materials' "
                           "(each from 0 to 1)")
    bake.add_argument("--bounce-tolerance", type=float, default=0.0, metavar="F",
                      help="with --bounces: stop early after a bounce that adds less than F of the energy so far "
                           "(default 0: all N bounces)")
    bake.add_argument("--rgb-codec", choices=RGB_CODECS, default=None,
                      help=f"with --bounces and a quantized --method: how the RGB transfer is packed (default "
                           f"{DEFAULT_RGB_CODEC}: each channel its own 48-bit method, 18 bytes; 3x32: 32-bit "
                           f"methods, 12 bytes; 48+565: a 48-bit method of the channel mean and a 5,6,5 colour, "
                           f"8 bytes); each channel's method is --method at that size (M2/M3 for 48 bits, M4 for "
                           f"32, others become M2 or M4; auto takes the codec's budget)")
    bake.add_argument("--workers", type=int, default=None, help="tracing threads (default: CPU count)")
    _add_texel_arguments(bake)
    bake.add_argument("--save", metavar="OUT.blend", help="save the baked scene here")
    bake.add_argument("--gltf", metavar="OUT.glb", help="export the baked scene as glTF binary (.glb) or .gltf")
    bake.add_argument("--no-ao-colour", action="store_true", help="glTF: do not write the AO as COLOR_0")
    bake.add_argument("--report", metavar="OUT.json", help="write the bake report as JSON")
    bake.add_argument("--lights", default="all", metavar="all|world|none|NAME,NAME", help=LIGHTS_HELP)
    bake.add_argument("--light-centre", default="group", choices=list(LIGHT_CENTRES),
                      help="where point, spot and area lights are seen from: group (default: the centre of the "
                           "baked objects' bounds, one light for all) or object (each object's own centre, a light "
                           "per object, stored on its mesh and exported per glTF mesh)")
    bake.add_argument("--fit", default="point", choices=list(FITS),
                      help="how vertex values are found: point (traced at each vertex, default) or least-squares "
                           "(the point bake plus surface samples over the triangles; the vertex values are fitted so "
                           "the interpolated transfer matches the surface, Kavan, Bargteil and Sloan 2011, where "
                           "held-out samples show it pays, else the point values are kept; 1/64 more rays on a "
                           "large mesh, 512 samples at least)")
    bake.add_argument("--denoise", action="store_true",
                      help="filter each vertex's transfer with its mesh neighbours (distance, normal and value "
                           "weights, so creases and contact shadows survive); off by default: it pays only on "
                           "smooth, dense surfaces at low ray counts (docs/NOTES-surface.md)")
    bake.add_argument("--surface-error", type=int, metavar="POINTS",
                      help="measure each object's surface error (the interpolated transfer against a reference "
                           "at this many random surface points) for the report; off by default: it costs "
                           "POINTS x --surface-error-rays extra rays per object")
    bake.add_argument("--surface-error-rays", type=int, default=4096, metavar="RAYS",
                      help="reference rays per surface-error point (default 4096)")
    jobs.add_bake_flags(bake)
    _add_common(bake)


def _add_render_preview(commands):
    preview = commands.add_parser("render-preview",
                                  help="render a baked scene's PRT shading (E/pi x grey) with Cycles to an image")
    preview.add_argument("blend", metavar="FILE.blend")
    preview.add_argument("--out", metavar="OUT.png", required=True,
                         help="the image file; its extension chooses the format: "
                              + ", ".join(IMAGE_FORMATS) + " (written under exactly this name)")
    preview.add_argument("--scene", metavar="NAME", help="the scene to render (default: the file's active scene)")
    preview.add_argument("--width", type=int, default=640, help="image width (height from the scene's aspect)")
    preview.add_argument("--samples", type=int, default=8, help="Cycles samples per pixel (anti-aliasing only)")
    preview.add_argument("--mode", choices=PREVIEW_MODES, default="float",
                         help="float shading (default), the quantized method's decoded shading, or "
                              "|decoded - float| x 10")
    preview.add_argument("--window", choices=WINDOW_CHOICES,
                         help="re-project the scene's world with this deringing window (auto: searched over the "
                              "baked meshes; default: show the light the bake stored, with the bake's window)")
    preview.add_argument("--standard-view", action="store_true",
                         help="the Standard view transform (pixel = linear value, clipped) instead of the scene's")
    _add_common(preview)


def _add_texel_arguments(bake):
    """The texel target's flags (docs/INTERFACE.md: texel maps)."""
    from ..core.texels.texel_settings import BAKE_TARGET_NAMES
    bake.add_argument("--target", choices=BAKE_TARGET_NAMES, default="vertices",
                      help="bake per vertex into attributes (default) or per texel of a UV map into images")
    bake.add_argument("--uv", metavar="NAME", help="texels: the UV map (default: each mesh's active UV map)")
    bake.add_argument("--resolution", metavar="W[xH]", default="1024",
                      help="texels: the maps' size in texels, 1 to 65535 each (default 1024)")
    bake.add_argument("--texel-samples", type=int, default=4, metavar="K",
                      help="texels: sample points in a texel that straddles triangles (default 4)")
    bake.add_argument("--dilate", type=int, default=None, metavar="PX",
                      help="texels: grow every UV island by PX texels (default max(2, size / 256))")
    bake.add_argument("--save-images", metavar="DIR",
                      help="texels: write the maps here (float maps as OpenEXR, codes as PNG); "
                           "without it they are packed into the .blend")


def _texel_settings(args):
    """(TexelSettings, image folder) of a texel bake, checked before any work; (None, None) for vertices."""
    if args.target != "texels":
        for flag, value in (("--uv", args.uv), ("--save-images", args.save_images), ("--dilate", args.dilate)):
            if value is not None:
                raise CommandError(f"{flag} needs --target texels")
        return None, None
    from ..blender.scene.texel_images import check_image_folder
    from ..core.texels.texel_settings import TexelSettings, parse_resolution
    try:
        width, height = parse_resolution(args.resolution)
        texels = TexelSettings(width, height, args.uv, args.texel_samples, args.dilate)
    except ValueError as error:
        message = str(error)
        if "samples" in message:
            message = f"--texel-samples: {message}"
        elif "dilation" in message:
            message = f"--dilate: {message}"
        raise CommandError(message) from None
    if args.gltf:
        from ..blender.export.gltf_texel_maps import texel_gltf_refusal
        refusal = texel_gltf_refusal(args.bands)
        if refusal:
            raise CommandError(f"--gltf: {refusal}")
    if args.fit != "point":
        raise CommandError("--fit least-squares works with --target vertices only")
    folder = None
    if args.save_images:
        try:
            folder = check_image_folder(args.save_images)
        except ValueError as error:
            raise CommandError(str(error)) from None
    return texels, folder


def build_parser():
    parser = OneLineArgumentParser(prog="python -m shprt_addon",
                                   description="Spherical-harmonics PRT for Blender scenes.")
    commands = parser.add_subparsers(dest="command", required=True)
    _add_project_env(commands)
    _add_bake(commands)
    _add_render_preview(commands)
    jobs.add_job_commands(commands, _add_common)
    return parser


# --------------------------------------------------------------------------- shared steps

def _open_blend(path, scene_name=None, flag="--scene"):
    """Open ``path`` and make the scene named ``scene_name`` (default: the file's active one) current."""
    import bpy
    if not os.path.isfile(path):
        raise CommandError(f"blend file '{path}' not found")
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
    except RuntimeError as error:
        raise CommandError(f"blend file '{path}' cannot be opened: {str(error).strip()}") from None
    if scene_name is not None:
        scene = bpy.data.scenes.get(scene_name)
        if scene is None:
            names = ", ".join(f"'{s.name}'" for s in bpy.data.scenes)
            raise CommandError(f"{flag}: blend file '{path}' has no scene '{scene_name}' (its scenes: {names})")
        bpy.context.window.scene = scene          # the depsgraph, save and export follow the window's scene
    return bpy.context.scene


def _write_json(path, data):
    """Write JSON to ``path`` (a staging path: Outputs renames it into place)."""
    text = json.dumps(data, indent=2) + "\n"          # fails before anything is written
    with open(path, "w") as f:
        f.write(text)


def _print_notes(lines):
    """Print notes on stderr and keep them for the run's report (notes.py)."""
    notes.print_notes(lines)


def _files_the_scene_reads():
    """(name, absolute path) of every file the open .blend reads: its libraries and its images' files
    (not packed ones), for Outputs.add_inputs; known only once the file is open."""
    import bpy
    files = [(f"library '{library.name}'", bpy.path.abspath(library.filepath)) for library in bpy.data.libraries]
    files += [(f"image '{image.name}'", bpy.path.abspath(image.filepath, library=image.library))
              for image in bpy.data.images
              if image.source in {'FILE', 'SEQUENCE', 'MOVIE'} and image.packed_file is None and image.filepath]
    return files


def _commit(outputs, progress):
    outputs.add_inputs(_files_the_scene_reads())          # no output replaces a file the scene reads
    if outputs.planned:
        progress.stage("writing " + ", ".join(f"{o.flag} '{o.path}'" for o in outputs.planned))
    for path in outputs.commit():
        print(f"shprt: wrote {path}")


# --------------------------------------------------------------------------- project-env

def run_project_env(args):
    import bpy
    from ..blender.scene.command_lights import project_env_light
    from ..core.env.light_preview import light_preview_png_pixels
    from ..core.png_writer import write_png

    if args.render_width < 16:
        raise CommandError(f"--render-width must be at least 16, got {args.render_width}")
    if args.scene_name is not None and not args.scene:
        raise CommandError("--scene-name needs --scene FILE.blend")
    progress = Progress(args.quiet)
    with Outputs([("--hdri", args.hdri), ("--scene", args.scene)]) as outputs:
        for flag, path in (("--json", args.json), ("--preview", args.preview)):
            if path is not None:
                outputs.plan(flag, path)
        if args.scene:
            scene = _open_blend(args.scene, args.scene_name, "--scene-name")
            source = 'WORLD'
        else:
            bpy.ops.wm.read_homefile(use_empty=True)
            scene = bpy.context.scene
            source = 'HDRI'
        scene.shprt.world_render_width = args.render_width
        progress.stage(f"projecting {'the world of scene ' + repr(scene.name) if args.scene else repr(args.hdri)}")
        try:
            light, coefficients, report, sources = project_env_light(scene, args, source)   # world + --lights
        except ValueError as error:            # WorldError, a bad --lights
            raise CommandError(str(error)) from None
        _print_notes(light.notes)
        low = report["windowed_irradiance_range"]["min_luminance"]
        print(f"shprt: projected {light.origin} to {args.bands} bands ({light.method}); "
              f"irradiance luminance {low:.4g} .. {report['windowed_irradiance_range']['max_luminance']:.4g}")
        if args.json:
            _write_json(outputs.staging_path("--json"), {
                "frame": "blender", "bands": args.bands, "coefficients": coefficients.tolist(),
                "source": light.origin, "method": light.method, "notes": notes.printed(), "sources": sources,
                **report,
            })
        if args.preview:
            write_png(outputs.staging_path("--preview"), light_preview_png_pixels(light.radiance, coefficients))
        _commit(outputs, progress)
    return 0


# --------------------------------------------------------------------------- bake

def _bake_settings(args):
    """(TransferSettings, CompressionSettings) from the flags, or CommandError; touches no file."""
    from ..core.bake.transfer import TransferSettings
    from ..core.codec.compression import CompressionSettings
    try:
        compression = CompressionSettings(args.method, args.quantizer, args.budget, args.objective,
                                          getattr(args, "rgb_codec", None) or DEFAULT_RGB_CODEC)
        compression.check_bands(args.bands)
        settings = TransferSettings(bands=args.bands, rays=args.rays, sampler=args.sampler, seed=args.seed)
    except ValueError as error:
        message = str(error)          # the core's words; the flag that set the value named in front
        flag = next((f for f in ("--rays", "--seed") if message.startswith(f[2:])), None)
        raise CommandError(f"{flag}: {message}" if flag else message) from None
    if args.workers is not None and args.workers < 1:
        raise CommandError(f"--workers must be at least 1, got {args.workers}")
    if args.target_error is not None and args.target_error <= 0:
        raise CommandError(f"--target-error must be a percentage above 0, got {args.target_error}")
    _surface_error_settings(args)          # checked here, before any file is read
    bounces, _ = _bounce_options(args)
    # --target-error chooses each object's method itself (whatever --method says): a codec given
    # there packs the objects the pilot quantizes.
    chosen_here = compression.quantized or args.target_error is not None
    if getattr(args, "rgb_codec", None) and (not bounces.bounces or not chosen_here):
        raise CommandError(f"--rgb-codec {args.rgb_codec} packs the RGB transfer of --bounces 1 or more with a "
                           f"quantized --method (got --bounces {args.bounces}, --method {args.method})")
    if args.denoise and args.fit != "point":
        raise CommandError("--denoise filters the point bake; --fit least-squares already fits over many samples: "
                           "give one of them")
    return settings, compression


def _bounce_options(args):
    """(BounceSettings, albedo override or None) from --bounces, --bounce-tolerance and --albedo."""
    from ..core.bake.bounces import BounceSettings
    if args.bounces < 0:
        raise CommandError(f"--bounces must be 0 or more, got {args.bounces}")
    try:
        bounces = BounceSettings(args.bounces, args.bounce_tolerance)
    except ValueError as error:
        raise CommandError(f"--bounces/--bounce-tolerance: {error}") from None
    if args.bounce_tolerance and not args.bounces:
        raise CommandError("--bounce-tolerance needs --bounces 1 or more (it stops the bounces early)")
    if args.albedo is None:
        return bounces, None
    try:
        albedo = [float(x) for x in args.albedo.split(",")]
    except ValueError:
        albedo = []
    if len(albedo) != 3 or not all(0.0 <= a <= 1.0 for a in albedo):
        # Refused, not clamped: a typed number outside [0, 1] is a mistake, not a material.
        raise CommandError(f"--albedo must be three numbers from 0 to 1 as R,G,B, got {args.albedo!r}")
    if args.bounces == 0:
        raise CommandError("--albedo needs --bounces 1 or more (the direct transfer does not use albedo)")
    return bounces, albedo


def _surface_error_settings(args):
    """--surface-error POINTS [--surface-error-rays RAYS]: core.bake.surface_error.SurfaceErrorSettings or None."""
    from ..core.bake.surface_error import SurfaceErrorSettings
    if args.surface_error is None:
        return None
    try:
        return SurfaceErrorSettings(args.surface_error, args.surface_error_rays)
    except ValueError as error:
        raise CommandError(f"--surface-error: {error}") from None


def _plan_bake_outputs(outputs, args):
    """Plan --save, --gltf and --report; a bake that keeps nothing is refused."""
    given = [(flag, getattr(args, flag[2:].replace("-", "_"), None)) for flag in BAKE_OUTPUT_FLAGS]
    if not any(path for _, path in given) and not getattr(args, "save_images", None):
        known = [flag for flag in BAKE_OUTPUT_FLAGS if hasattr(args, flag[2:].replace("-", "_"))]
        raise CommandError("bake keeps nothing without an output: give " + ", ".join(known[:-1])
                           + f" or {known[-1]}")
    if args.gltf:
        check_gltf_output("--gltf", args.gltf)
    for flag, path in given:
        if path and flag != "--export-job":
            outputs.plan(flag, path, may_replace=("FILE.blend",) if flag == "--save" else ())   # an in-place save


def bake_inputs(args):
    """The files a bake reads, for Outputs: no output may replace one (but --save its own .blend)."""
    return [("FILE.blend", args.blend), ("--hdri", getattr(args, "hdri", None))]


def _bake_objects_named(scene, names):
    import bpy
    objects = []
    names = [n.strip() for n in names.split(",") if n.strip()]
    twice = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if twice is not None:           # as --lights: a repeated name is a typing slip, not a request
        raise CommandError(f"--objects names '{twice}' twice; name each object once")
    for name in names:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.name not in scene.objects:
            raise CommandError(f"object '{name}' is not in scene '{scene.name}'")
        objects.append(obj)
    return objects


def _occluders(args):
    """(occluder scope, collection or None) of --occluders group|COLLECTION|group,COLLECTION."""
    import bpy
    from ..blender.scene.bake_inputs import OCCLUDER_SCOPE_NAMES
    scope, occluders = "scene", None
    for name in [n.strip() for n in (args.occluders or "").split(",") if n.strip()]:
        if name in OCCLUDER_SCOPE_NAMES:
            scope = name
        elif occluders is not None:
            raise CommandError(f"--occluders names two collections ('{occluders.name}', '{name}'); give one")
        else:
            occluders = bpy.data.collections.get(name)
            if occluders is None:
                raise CommandError(f"occluder collection '{name}' not found")
    return scope, occluders


def _bake_light(scene, args):
    """(unwindowed (bands**2, 3) light, its origin), or (None, None) without a world; stored on the
    scene as the light's world part (command_lights adds the scene lights; the window comes after)."""
    from ..blender.scene.light_store import store_light
    from ..blender.scene.world_reader import WorldError, project_hdri_file, project_world
    if args.hdri:
        try:
            light = project_hdri_file(args.hdri, args.bands)
        except WorldError as error:
            raise CommandError(str(error)) from None
    elif scene.world is None:
        return None, None
    else:
        try:
            light = project_world(scene, args.bands, scene.shprt.world_render_width)
        except WorldError as error:
            _print_notes([f"no light for the report: {error}"])
            return None, None
    _print_notes(light.notes)
    store_light(scene, light.coefficients, light.origin)
    return light.coefficients, light.origin


def _bake_window(job):
    """The bake's window as a function of (bands**2, 3) coefficients, or None when the light is as given."""
    from ..core.sh.convolution import apply_window
    if job.light is None or job.window is None:
        return None
    width = job.window_width if job.window == AUTO_WINDOW else job.settings.bands + 1
    shape = job.window_shape
    return lambda coefficients: apply_window(coefficients, shape, width)


def _store_bake_light(scene, job):
    """The bake's window on every stored part of the light (the world's and each scene light's): the
    window is linear per band, so the stored total (what the preview and the glTF export shade with)
    is then the light the bake used, and the parts still add up to it."""
    from ..blender.scene.light_store import (replace_source_coefficients, store_light, stored_light_sources,
                                             stored_world_light)
    from ..core.sh.convolution import apply_window, irradiance_range
    if job.light is None or job.window is None:
        return
    settings = scene.shprt
    shape = job.window_shape
    width = job.window_width if job.window == AUTO_WINDOW else job.settings.bands + 1
    world = stored_world_light(scene)
    if world is not None:
        windowed = apply_window(world, shape, width)
        store_light(scene, windowed, settings.light_origin, irradiance_range(windowed)["min_luminance"])
    for source in stored_light_sources(scene):
        replace_source_coefficients(scene, source["name"], apply_window(source["coefficients"], shape, width),
                                    settings.light_sources[source["name"]].angle_from_distant)
    if job.window in WINDOWS:
        settings.window = job.window.upper()      # the panel names the window the stored light carries


def _run_job(job, progress, scene, trace=None):
    """Run and finish a BakeJob (discarding its repairs on any failure); returns the BakeResult.

    trace : optional callable() that fills the job instead of tracing here (apply-job's and the
    cluster's rows traced elsewhere: ``job.run_traced``). Between it and ``finish``, the windowed
    light goes on the scene and into the meshes' fingerprints."""
    from ..blender.scene.staleness import scene_light
    try:
        if trace is None:
            job.run(progress=lambda done, total: progress.rays(done, total, job.settings.rays))
        else:
            trace()
        _store_bake_light(scene, job)
        job.record_light(scene_light(scene))
        return job.finish()
    except MemoryError as error:
        job.discard()
        raise _out_of_memory(job, error) from None
    except BaseException:
        job.discard()
        raise
    finally:
        progress.close()


def _out_of_memory(job, error):
    """The one line for a bake (or its pilot) that ran out of memory: numpy's request, what to lower."""
    asked = str(error).strip().splitlines()[0] if str(error).strip() else "out of memory"
    lower = ("a smaller --resolution" if getattr(job, "texel_settings", None) is not None
             else "fewer --rays, or fewer objects at once")
    return CommandError(f"not enough memory for the bake ({asked}); bake with {lower}; nothing was written")


def _bake_to_target(job, args, light, progress, scene):
    """--target-error: a pilot per object picks rays and method, and one band count for the group
    (blender/bake/target_error.py), for ``job``; each object's report says what it got and why."""
    from ..blender.bake.target_error import choose_presets, group_preset, preset_line, record_presets
    from ..blender.export.gltf_texel_maps import target_error_bands
    try:
        progress.stage("pilot bake for --target-error")
        chosen = choose_presets(job, args.target_error, light, args.seed, args.sampler,
                                max_bands=target_error_bands(args.target == "texels", bool(args.gltf)))
    except MemoryError as error:
        job.discard()
        raise _out_of_memory(job, error) from None
    except BaseException:
        job.discard()
        raise
    for name, preset in chosen["objects"].items():
        print(f"shprt: --target-error {args.target_error}%: {preset_line(name, chosen['bands'], preset)}",
              file=sys.stderr)
    result = _run_job(job, progress, scene)
    record_presets(result, chosen, args.target_error)
    args.bands = chosen["bands"]
    args.rays, args.method = group_preset(chosen, job)
    return result


def _windowed_sources(light_sources, job):
    """The report's scene light sources with the bake's window, so that they still add up to ``light``."""
    from ..core.sh.convolution import apply_window
    if job.window is None or not light_sources:
        return light_sources
    width = job.window_width if job.window == AUTO_WINDOW else job.settings.bands + 1
    return [dict(source, coefficients=apply_window(source["coefficients"], job.window_shape, width).tolist())
            for source in light_sources]


def _object_lights(scene, args, job, result):
    """After the bake: each baked object's own light with --light-centre object (command_lights.
    object_centre_lights, the bake's window applied); {object name: its report entries}."""
    from ..blender.scene.command_lights import object_centre_lights
    try:
        baked = [scene.objects[o.name] for o in result.objects if o.name in scene.objects]
        return object_centre_lights(scene, args, baked, _bake_window(job))
    except ValueError as error:
        raise CommandError(str(error)) from None


def _report_notes(result_notes):
    """Every note the run printed (the world's, the scene lights', the bake's), then any of the
    bake's own not printed (a caller that reports before printing them)."""
    printed = notes.printed()
    return printed + [note for note in result_notes if note not in printed]


def _bake_report(args, job, result, compression, light_origin, light_sources, own_lights=None):
    light = job.light.tolist() if job.light is not None else None
    objects = [dict(o.as_report(), **(own_lights or {}).get(o.name, {})) for o in result.objects]
    # What packed the objects: the flags' settings, or with --target-error each object's own (the pilot's
    # methods, its quantizer), which the flags' --method float does not tell.
    used = [own for _, own in getattr(job, "target_settings", {}).values()] or [compression]
    packed = [c for c in used if c.quantized]
    fixed = [c for c in packed if c.method != "auto"]
    return {
        "rays": int(result.rays),
        "seconds": result.seconds,
        "stages": result.stages,
        "bands": args.bands,
        "method": args.method if args.method != "auto" else f"auto{args.budget}",
        "quantizer": fixed[0].quantizer if fixed else None,
        "light": light,
        "light_unwindowed": job.unwindowed_light.tolist() if job.unwindowed_light is not None else None,
        "light_source": light_origin,
        "light_sources": _windowed_sources(light_sources, job),
        "window": args.window,
        "window_width": job.window_width,
        "rays_per_vertex": args.rays,
        "target": args.target,
        "sampler": args.sampler,
        "traversal": args.traversal,
        "seed": args.seed,
        "fit": args.fit,
        "denoise": bool(args.denoise),
        "backend": result.backend,
        "rays_per_second": result.rays / max(result.seconds, 1e-9),
        "notes": _report_notes(result.notes),          # the selection's notes too: printed, so kept
        "occluders": result.occluders,
        "bounces": args.bounces,
        "bounces_done": getattr(result, "bounces_done", 0),
        "bounce_tolerance": args.bounce_tolerance,
        "bounces_stopped_early": getattr(result, "bounces_stopped_early", False),
        "albedo": _bounce_options(args)[1],
        "light_centre": getattr(args, "light_centre", "group"),
        "rgb_codec": packed[0].rgb_codec if packed and args.bounces else None,
        "objects": objects,
    }


def _write_bake_outputs(outputs, scene, args, report):
    import bpy
    if args.save:
        bpy.ops.wm.save_as_mainfile(filepath=outputs.staging_path("--save"), copy=True)
    if args.gltf:
        scene.shprt.export_ao_colour = not args.no_ao_colour
        export_gltf(outputs.staging_path("--gltf"), flag_path=outputs.get("--gltf").path)
    if args.report:
        _write_json(outputs.staging_path("--report"), report)


def _read_bake_inputs(args, progress):
    """Open the file; (scene, objects to bake, occluder scope, occluder collection, light, light origin,
    light sources): the light is the world's or --hdri's plus the scene lights --lights selects."""
    import bpy
    import numpy as np
    from ..blender.scene.command_lights import bake_light
    progress.stage(f"reading '{args.blend}'")
    scene = _open_blend(args.blend, args.scene)
    if bpy.context.mode.startswith('EDIT'):          # a file saved in Edit Mode opens in it: leave it first
        bpy.ops.object.mode_set(mode='OBJECT')
    if args.objects is None:
        from ..blender.scene.bake_inputs import default_bake_objects
        objects, left_out = default_bake_objects(scene, bpy.context.evaluated_depsgraph_get())
        _print_notes(left_out)
        if not objects:
            raise CommandError(f"no objects to bake: scene '{scene.name}' has no visible mesh object that can hold "
                               f"a bake" + (f" ({'; '.join(left_out)})" if left_out else ""))
    else:
        objects = _bake_objects_named(scene, args.objects)
    occluder_scope, occluders = _occluders(args)
    if args.target_error is not None:
        args.bands = 5        # the pilot compares 1..5 bands: project the light to all of them
    try:
        light, light_origin, light_sources = bake_light(scene, args, objects, _bake_light,   # world + --lights
                                                        note=lambda line: _print_notes([line]))
    except ValueError as error:            # a bad --lights, a light that cannot be projected
        raise CommandError(str(error)) from None
    light = None if light is None else np.asarray(light, dtype=np.float64)
    # What is measured under the bake's light needs one that is not black (all coefficients 0:
    # a world of strength 0, --lights none): every shaded error would be 0, whatever the codes.
    needs = [flag for flag, on in (("--target-error", args.target_error is not None),
                                   ("--objective shading", args.objective == "shading" and args.method == "auto"))
             if on]
    if needs and (light is None or not np.any(light)):
        why = "there is none" if light is None else "it is black (the world and the lights taken are all 0)"
        raise CommandError(f"{needs[0]} needs a light to measure the shaded error under, and {why}: give a world "
                           f"or --hdri, or other --lights")
    return scene, objects, occluder_scope, occluders, light, light_origin, light_sources


def _bake(args, settings, compression, inputs, progress, texels=None, image_folder=None):
    """The bake itself (BakeJob, TexelBakeJob, or the --target-error pilot and bake); returns (job, BakeResult)."""
    import bpy
    from ..blender.bake.bake_job import BakeJob
    from ..blender.scene.bake_inputs import BakeInputError
    from ..core.bake.fit_bake import FitSettings
    scene, objects, occluder_scope, occluders, light, _, _ = inputs
    if texels is not None:
        from ..blender.bake.texel_bake import TexelBakeJob
        try:
            job = TexelBakeJob(objects, bpy.context.evaluated_depsgraph_get(), settings, texels, image_folder,
                               occluder_collection=occluders, make_single_user=args.make_single_user,
                               apply_modifiers=args.apply_modifiers, workers=args.workers, compression=compression,
                               light=light, occluder_scope=occluder_scope, window=args.window,
                               stage=progress.stage, surface_error=_surface_error_settings(args),
                               bounces=_bounce_options(args)[0], albedo=_bounce_options(args)[1],
                               traversal=args.traversal, denoise=args.denoise)
            return job, (_bake_to_target(job, args, light, progress, scene) if args.target_error is not None
                         else _run_job(job, progress, scene))
        except BakeInputError as error:
            raise CommandError(str(error)) from None
    try:
        job = BakeJob(objects, bpy.context.evaluated_depsgraph_get(), settings, occluders, args.make_single_user,
                      args.apply_modifiers, workers=args.workers, compression=compression, light=light,
                      occluder_scope=occluder_scope, window=args.window, stage=progress.stage,
                      surface_error=_surface_error_settings(args), fit=FitSettings(args.fit), denoise=args.denoise,
                      bounces=_bounce_options(args)[0], albedo=_bounce_options(args)[1], traversal=args.traversal)
        result = (_bake_to_target(job, args, light, progress, scene) if args.target_error is not None
                  else _run_job(job, progress, scene))
    except BakeInputError as error:
        raise CommandError(str(error)) from None
    return job, result


def run_bake(args):
    settings, compression = _bake_settings(args)
    if jobs.elsewhere(args):
        return jobs.run_bake_elsewhere(args, settings, compression)
    texels, image_folder = _texel_settings(args)
    progress = Progress(args.quiet)
    with Outputs(bake_inputs(args)) as outputs:
        _plan_bake_outputs(outputs, args)
        inputs = _read_bake_inputs(args, progress)
        scene, light_origin, light_sources = inputs[0], inputs[-2], inputs[-1]
        job, result = _bake(args, settings, compression, inputs, progress, texels, image_folder)
        own_lights = _object_lights(scene, args, job, result)            # --light-centre
        _print_notes(result.notes)
        print(f"shprt: baked {len(result.objects)} object(s), {result.rays:,} rays in {result.seconds:.2f} s "
              f"({result.rays / max(result.seconds, 1e-9) / 1e6:.2f} M rays/s, {result.backend})")
        if result.stages:
            progress.stage_times(result.stages)
        _write_bake_outputs(outputs, scene, args, _bake_report(args, job, result, compression, light_origin,
                                                                light_sources, own_lights))
        _commit(outputs, progress)
    return 0


# --------------------------------------------------------------------------- glTF

def _last_error_line(error):
    """The one line that says what went wrong in an operator's RuntimeError.

    Blender puts the whole Python traceback of a failed operator into the message
    ("Error: Python: Traceback ...", then "Location: ..."); its last line before
    Location names the exception, e.g. "IsADirectoryError: [Errno 21] Is a directory: ...".
    """
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    lines = [line for line in lines if not line.startswith("Location:")] or ["unknown error"]
    return lines[-1]


def export_gltf(path, flag_path=None):
    """Export the open scene through Blender's glTF exporter, with shprt's hooks.

    ``path`` is where the file is written (a staging path under the bake); ``flag_path``
    the target named in error messages (default ``path``). What the exporter prints (a
    traceback when it fails) is held back: a failure is one CommandError line.
    """
    import bpy
    from ..blender.export.gltf_export import exported_objects, remove_helpers, take_export_failure
    from ..blender.export.gltf_texel_maps import texel_gltf_refusals
    path = os.path.abspath(path)
    named = flag_path or path
    if os.path.isdir(path):
        raise CommandError(f"glTF export to '{named}' failed: it is a folder")
    refusals = texel_gltf_refusals(exported_objects(bpy.context.scene, {}))
    if refusals:
        raise CommandError(f"glTF export to '{named}' refused: {refusals[0]}")
    take_export_failure()           # nothing left over from an earlier export
    try:
        with held_output() as held:
            bpy.ops.export_scene.gltf(filepath=path,
                                      export_format='GLB' if path.lower().endswith(".glb") else 'GLTF_SEPARATE',
                                      export_attributes=True, export_apply=True, export_extras=True,
                                      export_cameras=True, use_active_scene=True)
    except RuntimeError as error:
        raise CommandError(f"glTF export to '{named}' failed: {_last_error_line(error)}") from None
    finally:
        remove_helpers()          # also when the exporter failed before its post-export hook
    failure = take_export_failure()
    if failure:
        # The exporter logged the hook's exception and wrote a file without shprt's data: the
        # command fails instead (the file is in the staging folder, removed with it).
        raise CommandError(f"glTF export to '{named}' failed: {failure}")
    replay(held)                   # the exporter's log and warnings of an export that worked
    from ..blender.export.gltf_export import last_export_summary
    for line in last_export_summary():      # what the file holds, with the error of its codes
        print(line)


# --------------------------------------------------------------------------- render-preview

def _check_preview_arguments(args):
    if args.width < 1:
        raise CommandError(f"--width must be at least 1 pixel, got {args.width}")
    if args.samples < 1:
        raise CommandError(f"--samples must be at least 1, got {args.samples}")
    extension = os.path.splitext(args.out)[1].lower()
    if extension not in IMAGE_FORMATS:
        check_output_path("--out", args.out)           # a folder or a missing folder is said first
        raise CommandError(f"--out '{args.out}': the extension chooses the image format; use one of "
                           + ", ".join(IMAGE_FORMATS))
    return IMAGE_FORMATS[extension]


def _preview_light(scene, args, baked):
    """(bands**2, 3) light to show: the stored one, or the world re-projected with --window."""
    import numpy as np
    from ..blender.scene.attributes import METADATA_KEY, read_transfer
    from ..blender.scene.light_store import stored_light
    from ..blender.scene.world_reader import WorldError, project_world
    from ..core.sh.convolution import AUTO_WINDOW_SHAPE, apply_window, widest_nonnegative_width
    light = stored_light(scene)
    if light is not None and args.window is None:
        return light
    try:
        projected = project_world(scene, 3, scene.shprt.world_render_width)
    except WorldError as error:
        raise CommandError(f"no stored light and {error}" if light is None else f"--window: {error}") from None
    if light is not None and projected.origin != scene.shprt.light_origin:
        _print_notes([f"--window re-projects the world ({projected.origin}); the stored light came from "
                      f"{scene.shprt.light_origin}"])
    if args.window != AUTO_WINDOW:
        return apply_window(projected.coefficients, args.window or "none")
    if not baked:                 # texel bakes only: no vertex transfer to choose the width from
        return projected.coefficients
    bands = min(3, *(int(o.data.get(METADATA_KEY, {}).get("bands", 3)) for o in baked))
    transfers = np.concatenate([read_transfer(o.data, bands) for o in baked])
    width = widest_nonnegative_width(transfers, projected.coefficients)
    return projected.coefficients if width is None else apply_window(projected.coefficients, AUTO_WINDOW_SHAPE, width)


def _baked_meshes(scene, args):
    baked = [o for o in scene.objects if o.type == 'MESH' and "SHPRT_T0" in o.data.attributes]
    if not baked and not _texel_baked_meshes(scene):
        raise CommandError(f"blend file '{args.blend}' has no baked meshes (no SHPRT_T0 attributes or texel maps)")
    if args.mode != "float":
        floats = [o.name for o in baked if "SHPRT_D0" not in o.data.attributes]
        if floats:
            raise CommandError(f"--mode {args.mode} needs a quantized bake (SHPRT_D0 attributes); "
                               f"'{floats[0]}' holds the float transfer only")
    return baked


def _texel_baked_meshes(scene):
    """Meshes baked into texel maps (and not per vertex): render-preview shows them through their maps."""
    return [o for o in scene.objects if o.type == 'MESH' and "shprt_texels" in o.data
            and "SHPRT_T0" not in o.data.attributes]


def _set_up_texel_previews(scene, args):
    """Give each texel-baked mesh its texel preview material (blender/preview/texel_material.py); returns them."""
    from ..blender.preview.render import prepare_preview_render
    from ..blender.preview.texel_material import texel_preview_material
    texel = _texel_baked_meshes(scene)
    if args.mode != "float":
        floats = [o.name for o in texel if "codec" not in o.data["shprt_texels"]]
        if floats:
            raise CommandError(f"--mode {args.mode} needs a quantized bake (code maps); '{floats[0]}' holds "
                               f"float texel maps only")
    for obj in texel:
        try:
            material = texel_preview_material(obj, need_decoded=args.mode != "float")
        except ValueError as error:
            raise CommandError(str(error)) from None
        prepare_preview_render(scene, [obj], material, args.width, args.samples)
    return texel


def _set_up_render(scene, args, baked, file_format):
    from ..blender.preview.material import preview_material
    from ..blender.preview.render import prepare_preview_render
    prepare_preview_render(scene, baked, preview_material(), args.width, args.samples)
    render = scene.render
    if args.standard_view:
        scene.view_settings.view_transform = 'Standard'
    render.image_settings.file_format = file_format
    if file_format == 'JPEG':
        render.image_settings.color_mode = 'RGB'
        render.image_settings.quality = 95


def run_render_preview(args):
    import bpy
    from ..blender.preview.material import set_preview_mode, update_preview_light

    file_format = _check_preview_arguments(args)
    progress = Progress(args.quiet)
    with Outputs([("FILE.blend", args.blend)]) as outputs:
        outputs.plan("--out", args.out)
        progress.stage(f"reading '{args.blend}'")
        scene = _open_blend(args.blend, args.scene)
        if scene.camera is None:
            raise CommandError(f"scene '{scene.name}' has no camera to render from")
        baked = _baked_meshes(scene, args)
        update_preview_light(_preview_light(scene, args, baked))
        set_preview_mode(args.mode.upper())
        _set_up_render(scene, args, baked, file_format)
        texel = _set_up_texel_previews(scene, args)
        update_preview_light(_preview_light(scene, args, baked))     # into the texel group, now that it exists
        set_preview_mode(args.mode.upper())                           # likewise
        baked = baked + texel
        progress.stage(f"rendering {scene.render.resolution_x} x {scene.render.resolution_y} at {args.samples} spp")
        bpy.ops.render.render()
        bpy.data.images["Render Result"].save_render(filepath=outputs.staging_path("--out"), scene=scene)
        _commit(outputs, progress)
    print(f"shprt: rendered {len(baked)} baked object(s) to {outputs.get('--out').path}")
    return 0


COMMANDS = {"project-env": run_project_env, "bake": run_bake, "render-preview": run_render_preview,
            "trace": jobs.run_trace, "apply-job": jobs.run_apply_job}


# --------------------------------------------------------------------------- entry points

def _ensure_enabled():
    """Enable this package as an add-on (not just registered), so that the glTF exporter
    finds our hooks. Its name is whatever this package is imported as: ``shprt_addon``
    under ``python -m shprt_addon``, ``bl_ext.<repo>.shprt`` once installed. Under
    ``blender -c shprt`` it is enabled already (that is what registered the command).

    addon_utils.enable reloads a module that is already imported unless its
    ``__time__`` equals the file's mtime (it prints "module changed on disk ...
    reloading..." and runs the package's __init__ a second time); ``python -m``
    imported the package before any add-on machinery, so it has no ``__time__`` yet.
    Setting it as addon_utils itself would have is what addon_utils does for its own
    bl_pkg in the same situation."""
    import bpy                    # before addon_utils, which bpy puts on the path
    import addon_utils
    name = __package__.rpartition(".")[0]
    if name not in bpy.context.preferences.addons:
        package = sys.modules[name]
        if getattr(package, "__time__", 0) == 0 and getattr(package, "__file__", None):
            package.__time__ = os.path.getmtime(package.__file__)
        addon_utils.enable(name, default_set=True)
        if name not in bpy.context.preferences.addons:
            raise CommandError(f"could not enable the add-on {name!r}")


def main(argv=None):
    args = build_parser().parse_args(argv)
    notes.reset()
    try:
        if args.command not in jobs.WITHOUT_BLENDER:
            try:
                import bpy  # noqa: F401
            except ImportError:
                raise CommandError(f"'{args.command}' needs Blender (the bpy module); without it only "
                                   f"{', '.join(jobs.WITHOUT_BLENDER)} runs (docs/DISTRIBUTED.md)") from None
            _ensure_enabled()
        with QuietOutput(getattr(args, "quiet", False)):
            return COMMANDS[args.command](args)
    except CommandError as error:
        print(f"shprt: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


def blender_command(argv):
    """The handler of ``blender -c shprt ARGS``, registered by the add-on's register().

    Blender passes the arguments after the command id and wants an exit status back;
    argparse's exits (usage errors: 2, --help: 0) become return values instead of a
    SystemExit escaping into Blender."""
    try:
        return main(list(argv))
    except SystemExit as exit_:
        code = exit_.code
        return code if isinstance(code, int) else (0 if code is None else 1)
