"""The headless command line: ``python -m shprt_addon CMD ...`` and ``blender -b -c shprt CMD ...``.

Commands and their flags follow docs/INTERFACE.md; flags beyond it are
extensions. Bad input exits with status 2 and one line on stderr.
"""

import argparse
import json
import os
import sys

from .core.bands import MAX_BANDS

EXIT_BAD_INPUT = 2
LIGHTS_HELP = ("which light: all (default: the world plus every light that renders), world, none, or "
               "NAME,NAME (those lights; add 'world' to the names for the world too)")


class CommandError(Exception):
    """Bad input to a command: reported as one line on stderr, exit status 2."""


def _bands(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"bands must be a whole number, got {text!r}") from None
    if not 1 <= value <= MAX_BANDS:
        raise argparse.ArgumentTypeError(f"bands must be between 1 and {MAX_BANDS}, got {value}")
    return value


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (docs/INTERFACE.md), still exit status 2."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"shprt: error: {self.prog.split()[-1]}: {message}\n")


def build_parser():
    parser = OneLineArgumentParser(prog="python -m shprt_addon",
                                   description="Spherical-harmonics PRT for Blender scenes.")
    commands = parser.add_subparsers(dest="command", required=True)
    env = commands.add_parser("project-env", help="project an environment to SH light coefficients")
    source = env.add_mutually_exclusive_group(required=True)
    source.add_argument("--hdri", metavar="IMAGE",
                        help="equirect image, taken as a world Environment Texture (default mapping, strength 1)")
    source.add_argument("--scene", metavar="FILE.blend", help="use this file's scene world")
    env.add_argument("--bands", type=_bands, default=3, help="SH bands (default 3: 9 coefficients)")
    env.add_argument("--json", metavar="OUT.json", help="write the coefficients as JSON")
    env.add_argument("--preview", metavar="OUT.png",
                     help="write a PNG: environment | its SH reconstruction | irradiance / pi")
    env.add_argument("--window", choices=["none", "hanning", "lanczos"], default="none",
                     help="deringing window applied to the coefficients (default none)")
    env.add_argument("--render-width", type=int, default=256, metavar="PIXELS",
                     help="equirect width used when the world must be rendered by Cycles (default 256)")
    env.add_argument("--lights", default="all", metavar="all|world|none|NAME,NAME", help=LIGHTS_HELP)
    bake = commands.add_parser("bake", help="bake SH transfer into mesh color attributes")
    bake.add_argument("blend", metavar="FILE.blend")
    bake.add_argument("--objects", metavar="NAME,NAME",
                      help="objects to bake as one group (default: every visible mesh object)")
    bake.add_argument("--occluders", metavar="group|COLLECTION",
                      help="what casts shadows besides the baked objects: by default every visible object that "
                           "renders; 'group' only the baked objects; a collection's name adds its objects "
                           "('group,NAME' both)")
    bake.add_argument("--hdri", metavar="IMAGE", help="light the bake and the report with this image instead of the world")
    bake.add_argument("--bands", type=_bands, default=3, help="SH bands (default 3)")
    bake.add_argument("--rays", type=int, default=256, help="shadow rays per vertex (default 256)")
    bake.add_argument("--method", default="float", choices=["float", "M1", "M2", "M3", "M4", "auto"],
                      help="storage: float, Ko & Ko's M1 (9 bytes), M2/M3 (6), M4 (4), or auto (--budget bits)")
    bake.add_argument("--quantizer", default="midrise", choices=["midrise", "midtread"],
                      help="uniform quantizer of M1-M4 (default midrise: range ends, so the DC level, exact)")
    bake.add_argument("--budget", type=int, default=48, choices=[32, 48, 64],
                      help="bits per vertex of --method auto (default 48)")
    bake.add_argument("--objective", default="coefficients", choices=["coefficients", "shading"],
                      help="what --method auto minimises: coefficient error (default) or the shaded error "
                           "under the bake's light (needs a light; rotation-proof)")
    bake.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    bake.add_argument("--target-error", type=float, metavar="PERCENT",
                      help="pick bands, rays and method automatically for this shaded RMS error (%% of the mean "
                           "irradiance; a pilot bake measures noise, truncation and quantization on this scene)")
    bake.add_argument("--sampler", default="fibonacci", choices=["fibonacci", "stratified", "sobol"],
                      help="ray directions (default fibonacci)")
    bake.add_argument("--make-single-user", action="store_true",
                      help="give objects that share a mesh their own copy instead of refusing")
    bake.add_argument("--apply-modifiers", action="store_true",
                      help="apply topology-changing modifiers of baked objects instead of refusing")
    bake.add_argument("--workers", type=int, default=None, help="tracing threads (default: CPU count)")
    bake.add_argument("--save", metavar="OUT.blend", help="save the baked scene here")
    bake.add_argument("--gltf", metavar="OUT.glb", help="export the baked scene as glTF binary (.glb) or .gltf")
    bake.add_argument("--no-ao-colour", action="store_true", help="glTF: do not write the AO as COLOR_0")
    bake.add_argument("--report", metavar="OUT.json", help="write the bake report as JSON")
    bake.add_argument("--lights", default="all", metavar="all|world|none|NAME,NAME", help=LIGHTS_HELP)
    preview = commands.add_parser("render-preview",
                                  help="render a baked scene's PRT shading (E/pi x grey) with Cycles to a PNG")
    preview.add_argument("blend", metavar="FILE.blend")
    preview.add_argument("--out", metavar="OUT.png", required=True)
    preview.add_argument("--width", type=int, default=640, help="image width (height from the scene's aspect)")
    preview.add_argument("--samples", type=int, default=8, help="Cycles samples per pixel (anti-aliasing only)")
    preview.add_argument("--standard-view", action="store_true",
                         help="the Standard view transform (pixel = linear value, clipped) instead of the scene's")
    return parser


def _open_blend(path):
    import bpy
    if not os.path.isfile(path):
        raise CommandError(f"blend file '{path}' not found")
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
    except RuntimeError as error:
        raise CommandError(f"blend file '{path}' cannot be opened: {str(error).strip()}") from None
    return bpy.context.scene


def _write_json(path, data):
    """Write JSON to ``path`` whole or not at all (a temporary file renamed into place)."""
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    text = json.dumps(data, indent=2) + "\n"          # fails before anything is written
    temporary = os.path.join(directory, f".{os.path.basename(path)}.partial")
    with open(temporary, "w") as f:
        f.write(text)
    os.replace(temporary, path)


def run_project_env(args):
    import bpy
    from .blender.scene.world_reader import WorldError
    from .core.env.light_preview import light_preview_png_pixels
    from .core.png_writer import write_png

    if args.render_width < 16:
        raise CommandError(f"--render-width must be at least 16, got {args.render_width}")
    if args.scene:
        scene = _open_blend(args.scene)
        source = 'WORLD'
    else:
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        source = 'HDRI'
    scene.shprt.world_render_width = args.render_width
    from .blender.scene.command_lights import project_env_light
    try:
        light, coefficients, report, sources = project_env_light(scene, args, source)   # world + --lights
    except ValueError as error:            # WorldError, a bad --lights
        raise CommandError(str(error)) from None
    for note in light.notes:
        print(f"shprt: note: {note}", file=sys.stderr)
    low = report["windowed_irradiance_range"]["min_luminance"]
    print(f"shprt: projected {light.origin} to {args.bands} bands ({light.method}); "
          f"irradiance luminance {low:.4g} .. {report['windowed_irradiance_range']['max_luminance']:.4g}")
    if args.json:
        _write_json(args.json, {
            "frame": "blender",
            "bands": args.bands,
            "coefficients": coefficients.tolist(),
            "source": light.origin,
            "method": light.method,
            "notes": light.notes,
            "sources": sources,
            **report,
        })
    if args.preview:
        os.makedirs(os.path.dirname(os.path.abspath(args.preview)), exist_ok=True)
        write_png(args.preview, light_preview_png_pixels(light.radiance, coefficients))
    return 0


def _bake_objects_named(scene, names):
    import bpy
    if names is None:
        return [o for o in scene.objects if o.type == 'MESH' and o.visible_get()]
    objects = []
    for name in [n.strip() for n in names.split(",") if n.strip()]:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.name not in scene.objects:
            raise CommandError(f"object '{name}' is not in scene '{scene.name}'")
        objects.append(obj)
    return objects


def _bake_light(scene, args):
    """Light coefficients for the report (None without a world); stored on the scene too."""
    from .blender.scene.light_store import store_light
    from .blender.scene.world_reader import WorldError, project_hdri_file, project_world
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
            print(f"shprt: note: no light for the report: {error}", file=sys.stderr)
            return None, None
    for note in light.notes:
        print(f"shprt: note: {note}", file=sys.stderr)
    store_light(scene, light.coefficients, light.origin)
    return light.coefficients.tolist(), light.origin


def _last_error_line(error):
    """The one line that says what went wrong in an operator's RuntimeError.

    Blender puts the whole Python traceback of a failed operator into the message
    ("Error: Python: Traceback ...", then "Location: ..."); its last line before
    Location names the exception, e.g. "IsADirectoryError: [Errno 21] Is a directory: ...".
    """
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    lines = [line for line in lines if not line.startswith("Location:")] or ["unknown error"]
    return lines[-1]


def export_gltf(path):
    """Export the open scene through Blender's glTF exporter, with shprt's hooks (docs/INTERFACE.md)."""
    import bpy
    from .blender.export.gltf_export import remove_helpers
    path = os.path.abspath(path)
    if os.path.isdir(path):
        raise CommandError(f"glTF export to '{path}' failed: it is a folder")
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
    except OSError as error:
        raise CommandError(f"glTF export to '{path}' failed: cannot make its folder: {error.strerror}") from None
    try:
        bpy.ops.export_scene.gltf(filepath=path, export_format='GLB' if path.lower().endswith(".glb") else 'GLTF_SEPARATE',
                                  export_attributes=True, export_apply=True, export_extras=True,
                                  export_cameras=True)
    except RuntimeError as error:
        raise CommandError(f"glTF export to '{path}' failed: {_last_error_line(error)}") from None
    finally:
        remove_helpers()          # also when the exporter failed before its post-export hook
    from .blender.export.gltf_export import last_export_summary
    for line in last_export_summary():      # what the file holds, with the error of its codes
        print(line)


def _bake_to_target(objects, settings, occluders, args, light):
    """--target-error: a pilot picks bands, rays and method (core/bake/auto_preset.py), then the bake."""
    import bpy
    import numpy as np
    from .blender.bake.bake_job import BakeJob
    from .core.bake.auto_preset import choose_preset
    from .core.codec.compression import CompressionSettings
    from .core.bake.transfer import TransferSettings
    if light is None:
        raise CommandError("--target-error needs a light to measure against: a world or --hdri")
    light = np.asarray(light)
    lights = {b: light[:b * b] for b in range(1, 6)}
    job = BakeJob(objects, bpy.context.evaluated_depsgraph_get(), settings, occluders, args.make_single_user,
                  args.apply_modifiers, workers=args.workers, occluder_scope=args.occluder_scope)
    try:
        points = np.concatenate([t.samples.positions for t in job.targets])
        normals = np.concatenate([t.samples.normals for t in job.targets])
        preset = choose_preset(points, normals, job.occluder, lights, args.target_error, seed=args.seed)
        job.settings = TransferSettings(bands=preset["bands"], rays=preset["rays"], sampler=args.sampler,
                                        seed=args.seed)
        job.compression = CompressionSettings(preset["method"], "midrise", preset["budget"] or 48, "shading")
        job.light = lights[preset["bands"]]
        print(f"shprt: --target-error {args.target_error}%: {preset['bands']} bands, {preset['rays']} rays, "
              f"method {preset['method']}{preset['budget'] or ''}", file=sys.stderr)
        job.run()
        result = job.finish()
    except BaseException:
        job.discard()
        raise
    result.settings, result.light = job.settings, lights[preset["bands"]]
    result.method = preset["method"] if preset["method"] != "auto" else f"auto{preset['budget']}"
    return result


def run_bake(args):
    import bpy
    from .blender.scene.bake_inputs import OCCLUDER_SCOPE_NAMES, BakeInputError
    from .blender.bake.bake_job import bake_objects
    from .core.bake.transfer import TransferSettings

    from .core.codec.compression import CompressionSettings
    try:
        compression = CompressionSettings(args.method, args.quantizer, args.budget, args.objective)
        compression.check_bands(args.bands)
    except ValueError as error:
        raise CommandError(str(error)) from None
    try:
        settings = TransferSettings(bands=args.bands, rays=args.rays, sampler=args.sampler, seed=args.seed)
    except ValueError as error:
        raise CommandError(str(error)) from None
    if args.workers is not None and args.workers < 1:
        raise CommandError(f"--workers must be at least 1, got {args.workers}")
    scene = _open_blend(args.blend)
    if bpy.context.mode.startswith('EDIT'):          # a file saved in Edit Mode opens in it: leave it first
        bpy.ops.object.mode_set(mode='OBJECT')
    objects = _bake_objects_named(scene, args.objects)
    args.occluder_scope, occluders = "scene", None
    for name in [n.strip() for n in (args.occluders or "").split(",") if n.strip()]:
        if name in OCCLUDER_SCOPE_NAMES:
            args.occluder_scope = name
        elif occluders is not None:
            raise CommandError(f"--occluders names two collections ('{occluders.name}', '{name}'); give one")
        else:
            occluders = bpy.data.collections.get(name)
            if occluders is None:
                raise CommandError(f"occluder collection '{name}' not found")
    if args.target_error is not None:
        if args.target_error <= 0:
            raise CommandError(f"--target-error must be a percentage above 0, got {args.target_error}")
        args.bands = 5            # the pilot compares 1..5 bands: project the light to all of them
    from .blender.scene.command_lights import bake_light
    try:
        light, light_origin, light_sources = bake_light(scene, args, objects, _bake_light)   # world + --lights
    except ValueError as error:            # a bad --lights, a light that cannot be projected
        raise CommandError(str(error)) from None
    try:
        if args.target_error is not None:
            result = _bake_to_target(objects, settings, occluders, args, light)
            settings, light = result.settings, result.light.tolist()
            args.bands, args.rays, args.method = settings.bands, settings.rays, result.method
        else:
            result = bake_objects(objects, bpy.context.evaluated_depsgraph_get(), settings, occluders,
                                  args.make_single_user, args.apply_modifiers, workers=args.workers,
                                  compression=compression, light=light, occluder_scope=args.occluder_scope)
    except BakeInputError as error:
        raise CommandError(str(error)) from None
    for note in result.notes:
        print(f"shprt: note: {note}", file=sys.stderr)
    print(f"shprt: baked {len(result.objects)} object(s), {result.rays:,} rays in {result.seconds:.2f} s "
          f"({result.rays / max(result.seconds, 1e-9) / 1e6:.2f} M rays/s, {result.backend})")
    if args.save:
        os.makedirs(os.path.dirname(os.path.abspath(args.save)), exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.save), copy=True)
    if args.gltf:
        scene.shprt.export_ao_colour = not args.no_ao_colour
        export_gltf(args.gltf)
    if args.report:
        _write_json(args.report, {
            "rays": int(result.rays),
            "seconds": result.seconds,
            "bands": args.bands,
            "method": args.method if args.method != "auto" else f"auto{args.budget}",
            "quantizer": args.quantizer if compression.quantized and args.method != "auto" else None,
            "light": light,
            "light_source": light_origin,
            "light_sources": light_sources,
            "rays_per_vertex": args.rays,
            "sampler": args.sampler,
            "seed": args.seed,
            "backend": result.backend,
            "rays_per_second": result.rays / max(result.seconds, 1e-9),
            "notes": result.notes,
            "occluders": result.occluders,
            "objects": [o.as_report() for o in result.objects],
        })
    return 0


def run_render_preview(args):
    import bpy
    from .blender.scene.light_store import stored_light
    from .blender.preview.material import preview_material, update_preview_light
    from .blender.preview.render import prepare_preview_render
    from .blender.scene.world_reader import WorldError, project_world

    scene = _open_blend(args.blend)
    if scene.camera is None:
        raise CommandError(f"scene '{scene.name}' has no camera to render from")
    light = stored_light(scene)
    if light is None:
        try:
            light = project_world(scene, 3).coefficients
        except WorldError as error:
            raise CommandError(f"no stored light and {error}") from None
    baked = [o for o in scene.objects if o.type == 'MESH' and "SHPRT_T0" in o.data.attributes]
    if not baked:
        raise CommandError(f"blend file '{args.blend}' has no baked meshes (no SHPRT_T0 attributes)")
    update_preview_light(light)
    prepare_preview_render(scene, baked, preview_material(), args.width, args.samples)
    render = scene.render
    if args.standard_view:
        scene.view_settings.view_transform = 'Standard'
    render.image_settings.file_format = 'PNG'
    render.filepath = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(render.filepath), exist_ok=True)
    bpy.ops.render.render(write_still=True)
    print(f"shprt: rendered {len(baked)} baked object(s) to {args.out}")
    return 0


COMMANDS = {"project-env": run_project_env, "bake": run_bake, "render-preview": run_render_preview}


def _ensure_enabled():
    """Enable this package as an add-on (not just registered), so that the glTF exporter
    finds our hooks. Its name is whatever this package is imported as: ``shprt_addon``
    under ``python -m shprt_addon``, ``bl_ext.<repo>.shprt`` once installed. Under
    ``blender -c shprt`` it is enabled already (that is what registered the command)."""
    import bpy                    # before addon_utils, which bpy puts on the path
    import addon_utils
    name = __package__
    if name not in bpy.context.preferences.addons:
        addon_utils.enable(name, default_set=True)
        if name not in bpy.context.preferences.addons:
            raise CommandError(f"could not enable the add-on {name!r}")


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        _ensure_enabled()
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
