"""The command line's scene lights: ``--lights all|world|none|NAME,NAME`` on project-env and bake.

Kept apart from cli.py so that the commands call it in a line or two; bad input is a
ValueError with a one-line message (the command line turns it into exit status 2). The
light of a command is the total: the world's (when selected) plus every selected scene light,
projected from the centre of the baked group's bounds (project-env: the scene's visible
meshes); each light's own coefficients go under ``sources`` (project-env --json) and
``light_sources`` (the bake report) as ``{name, type, coefficients, angle_from_distant,
warning}``, and onto ``scene.shprt.light_sources``.
"""

import sys

import numpy as np


def selection_of(args):
    from .light_sources import LightSelection
    return LightSelection.parse(getattr(args, "lights", "all"))


def print_note(note):
    """The default of ``note=`` below: print it as the command line prints its notes."""
    print(f"shprt: note: {note}", file=sys.stderr)


def _project_sources(scene, selection, bands, objects, window=None, lights=None, note=print_note):
    """(projected list, sources report list) for the selected lights, seen from the objects' centre.
    ``lights``: the LightSources when the caller has read them (scene_lights); ``note``: called with
    each light's note (a str), so that the command can keep it for its report."""
    from ...core.sh.convolution import apply_window
    from .light_sources import group_bounds_centre, group_points, project_lights, scene_lights
    lights = scene_lights(scene, selection) if lights is None else lights
    projected = project_lights(lights, group_bounds_centre(objects), bands, group_points(objects))
    for p in projected:
        if window is not None:
            p["coefficients"] = apply_window(p["coefficients"], window)
        for line in p["notes"]:
            note(line)
        if p["warning"]:
            print(f"shprt: warning: {p['warning']}", file=sys.stderr)
    report = [{"name": p["name"], "type": p["type"], "coefficients": np.asarray(p["coefficients"]).tolist(),
               "angle_from_distant": p["angle_from_distant"], "warning": p["warning"]} for p in projected]
    return projected, report


def _no_world(bands, why):
    from .world_reader import WorldLight
    return WorldLight(np.zeros((bands * bands, 3)), "none", why, [], lambda dirs: np.zeros((len(dirs), 3)))


def project_env_light(scene, args, source):
    """project-env's (light, total coefficients, report, sources): the world's light as
    project_scene_light gives it (or none), plus the selected scene lights."""
    from ...core.sh.convolution import (AUTO_WINDOW, AUTO_WINDOW_SHAPE, apply_window, irradiance_range,
                                        unoccluded_nonnegative_width)
    from .light_projection import WINDOW_NAMES, project_scene_light
    from .light_store import store_light, store_light_sources
    from .light_sources import group_bounds_centre, scene_lights
    selection = selection_of(args)
    objects = [o for o in scene.objects if o.type == 'MESH' and o.visible_get()]
    # 'auto' (the command line's default) is chosen on the total light below; until then nothing is windowed.
    auto = args.window == AUTO_WINDOW
    window = "none" if auto else WINDOW_NAMES[args.window.upper()]
    lights = scene_lights(scene, selection)
    light_notes = []                 # the lights' notes go with the world's (light.notes: printed and in --json)
    projected, sources = _project_sources(scene, selection, args.bands, objects, window, lights, light_notes.append)
    if selection.world and not (source == 'WORLD' and scene.world is None and projected):
        world_window = "none" if auto and projected else args.window
        light, coefficients, report = project_scene_light(scene, args.bands, source, args.hdri, world_window)
    else:
        why = "no world (--lights)" if not selection.world else "no world"
        light = _no_world(args.bands, why)
        coefficients, report = light.coefficients, {"window": window}
    light.notes = light_notes + list(light.notes)
    total = coefficients + sum((p["coefficients"] for p in projected), np.zeros_like(coefficients))
    unwindowed = total
    if auto and projected:
        width = unoccluded_nonnegative_width(total)
        shape = AUTO_WINDOW_SHAPE if width is not None else "none"
        coefficients, total = apply_window(coefficients, shape, width), apply_window(total, shape, width)
        for p, entry in zip(projected, sources):
            p["coefficients"] = apply_window(p["coefficients"], shape, width)
            entry["coefficients"] = np.asarray(p["coefficients"]).tolist()
        report.update(window=AUTO_WINDOW, window_width=width)
    store_light(scene, coefficients, light.origin)
    store_light_sources(scene, projected)
    if lights and getattr(args, "preview", None):   # the preview's left panel: the world and the lights
        # as seen from the centre (its notes only when there is a --preview to speak of)
        light.radiance, hidden = radiance_with_lights(light.radiance, lights, group_bounds_centre(objects),
                                                      PREVIEW_PIXEL)
        light.notes = list(light.notes) + [f"light '{name}' is smaller than a pixel of --preview's left panel "
                                           f"(or a delta): it is in the other two panels only" for name in hidden]
    if projected or not selection.world:
        report["irradiance_range"] = irradiance_range(unwindowed)
        report["windowed_irradiance_range"] = irradiance_range(total)
        light.origin = " + ".join([light.origin] * selection.world + [f"light '{p['name']}'" for p in projected]) \
            or "nothing (--lights none)"
    return light, total, report, sources


#: The angular size (radians) of a pixel of project-env's --preview panels (512 wide, 2 pi).
PREVIEW_PIXEL = 2.0 * np.pi / 512


def radiance_with_lights(world_radiance, lights, centre, pixel):
    """(callable (n, 3) directions -> (n, 3) radiance of the world plus the lights seen from
    ``centre``, names of the lights left out): for the preview picture, the lights drawn ray by
    ray (core/lights/radiance.py), those seen under less than ``pixel`` radians (and deltas, and
    a sphere light around the centre itself) left out, as a picture would miss them."""
    from ...core.lights.radiance import drawable_size, light_radiance
    centre = np.asarray(centre, dtype=np.float64)
    drawn = [light for light in lights if drawable_size(light, centre) >= pixel]
    hidden = [light.name for light in lights if drawable_size(light, centre) < pixel]

    def radiance(dirs):
        dirs = np.asarray(dirs, dtype=np.float64)
        out = world_radiance(dirs)[:, :3].astype(np.float64) if world_radiance is not None \
            else np.zeros((dirs.shape[0], 3))
        for light in drawn:
            out = out + light_radiance(light, centre, dirs)
        return out
    return radiance, hidden


def bake_light(scene, args, objects, world_light, note=print_note):
    """bake's (total light as a list or None, origin, light_sources): ``world_light`` is cli's
    _bake_light (the world or --hdri, stored on the scene), called only when the world is selected;
    ``note`` is called with each scene light's note (the command line prints it and reports it)."""
    from .light_store import store_light, store_light_sources
    selection = selection_of(args)
    light, origin = world_light(scene, args) if selection.world else (None, None)
    projected, sources = _project_sources(scene, selection, args.bands, objects, note=note)
    if not projected:
        if not selection.world:
            store_light(scene, np.zeros((args.bands ** 2, 3)), "nothing (--lights none)")
            store_light_sources(scene, [])
            return np.zeros((args.bands ** 2, 3)).tolist(), "nothing (--lights none)", []
        if light is not None:
            store_light_sources(scene, [])
        return light, origin, []
    world = np.asarray(light) if light is not None else np.zeros((args.bands ** 2, 3))
    if light is None:
        store_light(scene, world, "no world")
    store_light_sources(scene, projected)
    total = world + sum(p["coefficients"] for p in projected)
    names = [origin] if light is not None else []
    return total.tolist(), " + ".join(names + [f"light '{p['name']}'" for p in projected]), sources


def object_centre_lights(scene, args, objects, window=None):
    """After a bake: with ``--light-centre object``, each baked object's selected lights projected from
    its own centre and stored on its mesh (object_lights.py); with ``group``, the baked objects' own
    lights removed (they show the scene's again). ``window``: a function applied to each projection
    (the bake's window, as on the scene's sources). Returns {object name: report entries}:
    ``light_centre``, ``light`` (the object's total) and ``light_sources`` (angles from its own centre)."""
    from .object_lights import clear_object_light, object_light, project_object_lights, store_object_light
    if getattr(args, "light_centre", "group") != "object":
        for obj in objects:
            clear_object_light(obj.data)
        return {}
    from .light_sources import scene_lights
    lights = scene_lights(scene, selection_of(args))
    out = {}
    for name, projected in project_object_lights(lights, objects, args.bands).items():
        obj = scene.objects[name]
        for p in projected:
            if window is not None:
                p["coefficients"] = window(p["coefficients"])
            if p["warning"]:
                print(f"shprt: warning: object '{name}': {p['warning']}", file=sys.stderr)
        store_object_light(scene, obj, projected)
        total = object_light(scene, obj.data)
        out[name] = {"light_centre": [float(v) for v in projected[0]["centre"]] if projected else None,
                     "light": None if total is None else total.tolist(),
                     "light_sources": [{"name": p["name"], "type": p["type"],
                                        "coefficients": np.asarray(p["coefficients"]).tolist(),
                                        "angle_from_distant": p["angle_from_distant"], "warning": p["warning"]}
                                       for p in projected]}
    return out
