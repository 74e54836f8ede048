"""The headless command line: ``python -m shprt_addon CMD ...`` (and, later, ``blender -b -c shprt``).

Commands and their flags follow ../shared/notes/interface.md; flags beyond it are
extensions. Bad input exits with status 2 and one line on stderr.
"""

import argparse
import json
import os
import sys

from .core.bands import MAX_BANDS

EXIT_BAD_INPUT = 2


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


def build_parser():
    parser = argparse.ArgumentParser(prog="python -m shprt_addon",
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
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    with open(path, "w") as f:
        json.dump(data, f, indent=2)
        f.write("\n")


def run_project_env(args):
    import bpy
    from .blender.light_projection import project_scene_light
    from .blender.world_reader import WorldError
    from .core.light_preview import light_preview_png_pixels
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
    try:
        light, coefficients, report = project_scene_light(scene, args.bands, source, args.hdri, args.window)
    except WorldError as error:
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
            **report,
        })
    if args.preview:
        os.makedirs(os.path.dirname(os.path.abspath(args.preview)), exist_ok=True)
        write_png(args.preview, light_preview_png_pixels(light.radiance, coefficients))
    return 0


COMMANDS = {"project-env": run_project_env}


def main(argv=None):
    args = build_parser().parse_args(argv)
    from .blender import registration
    if not registration.is_registered():
        registration.register()
    try:
        return COMMANDS[args.command](args)
    except CommandError as error:
        print(f"shprt: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
