"""Reading the scene's light objects into arrays and projecting them (core/lights) from a centre.

A light counts when it renders: a LIGHT object of the view layer that is not disabled for
rendering (its own or a collection's camera icon) and whose object is visible to diffuse
rays (Object > Visibility > Diffuse, which Cycles honours for lights). Portals emit nothing
and are left out. A light's node tree is read when it is one factor (node_tree_factor: an
Emission of constant Color and Strength); otherwise the light is taken as colour x strength,
with a note naming it.

Point, spot and area lights are projected as seen from one centre, by default the centre
of the baked group's bounds; how far that is from distant over the baked points is in
each source's ``angle_from_distant`` (core/lights/sources.py, DISTANT_WARNING_DEGREES).
With ``--light-centre object`` (scene.shprt.light_centre) each baked object is also seen from
its own centre, its lights stored on its mesh (object_lights.py).
"""

import math

import numpy as np

from ...core.lights.sources import DISTANT_WARNING_DEGREES, LightSource, angle_from_distant, project_light_source

#: The tokens of ``--lights`` besides light names (docs/INTERFACE.md).
LIGHTS_ALL, LIGHTS_WORLD, LIGHTS_NONE = "all", "world", "none"


class LightSelection:
    """What ``--lights`` asks for: the world or not, and every rendering light or the named ones."""

    def __init__(self, world=True, names=None):
        self.world = world
        self.names = names          # None: every light that renders; else a list of object names

    @classmethod
    def parse(cls, text):
        """``all`` (default), ``world``, ``none`` or ``NAME,NAME`` (``world`` among the names adds the world)."""
        text = (text or LIGHTS_ALL).strip()
        if text == LIGHTS_ALL:
            return cls(True, None)
        if text == LIGHTS_WORLD:
            return cls(True, [])
        if text == LIGHTS_NONE:
            return cls(False, [])
        names = [n.strip() for n in text.split(",") if n.strip()]
        if not names:
            raise ValueError(f"--lights needs all, world, none or light names, got {text!r}")
        twice = next((n for i, n in enumerate(names) if n in names[:i]), None)
        if twice is not None:       # each name would be projected and added again
            raise ValueError(f"--lights names '{twice}' twice; name each light once")
        return cls(LIGHTS_WORLD in names, [n for n in names if n != LIGHTS_WORLD])


def light_renders(obj, view_layer):
    """True when Cycles would render ``obj`` as a light that reaches diffuse surfaces."""
    return obj.type == 'LIGHT' and not why_light_does_not_render(obj, view_layer)


def why_light_does_not_render(obj, view_layer):
    """'' when the LIGHT object ``obj`` renders (reaching diffuse surfaces), else why not, in the words of
    Blender's UI (what Project Lights tells a user whose light was left out)."""
    if obj.hide_render:
        return "disabled in renders"
    if obj.name not in view_layer.objects:
        return f"not in view layer '{view_layer.name}' (its collection is excluded)"
    if not getattr(obj, "visible_diffuse", True):
        return "its Diffuse ray visibility is off"
    if obj.data.type == 'AREA' and getattr(obj.data.cycles, "is_portal", False):
        return "a portal"
    if obj.users_collection and all(c.hide_render for c in obj.users_collection):
        return "its collection is disabled in renders"
    return ""


def light_source(obj, matrix=None, name=None):
    """LightSource of a LIGHT object (its evaluated transform, or ``matrix`` (4, 4) for an instance of
    it, named ``name``), with Cycles' strength."""
    data = obj.data
    name = name or obj.name
    colour = np.array(data.color, dtype=np.float64)
    if getattr(data, "use_temperature", False):
        colour = colour * np.array(data.temperature_color, dtype=np.float64)
    strength = colour * data.energy * 2.0 ** getattr(data, "exposure", 0.0)
    settings = dict(name=name, type=data.type, strength=strength,
                    matrix=np.array(obj.matrix_world if matrix is None else matrix, dtype=np.float64),
                    normalize=getattr(data, "normalize", True))
    if data.type == 'SUN':
        settings.update(angle=data.angle)
    elif data.type in ('POINT', 'SPOT'):
        settings.update(radius=data.shadow_soft_size, soft_falloff=getattr(data, "use_soft_falloff", False))
        if data.type == 'SPOT':
            settings.update(spot_size=data.spot_size, spot_blend=data.spot_blend)
    elif data.type == 'AREA':
        settings.update(shape=data.shape, size=data.size, size_y=data.size_y,
                        spread=getattr(data, "spread", math.pi))
    factor, note = node_tree_factor(data, name)
    settings["strength"] = strength * factor
    source = LightSource(**settings)
    if note:
        source.notes.append(note)
    linking = getattr(obj, "light_linking", None)
    if linking is not None and (linking.receiver_collection is not None or linking.blocker_collection is not None):
        # Cycles lights (and shadows) only the objects the collections choose; PRT's light is one
        # environment for every baked object: say so instead of baking it silently.
        source.notes.append(f"light '{name}' uses light linking (its Receivers or Blockers collection), which "
                            f"shprt does not follow: it lights every baked object, and every object shadows it")
    return source


def node_tree_factor(data, name):
    """((3,) float64 factor, note) of a light's node tree: Cycles multiplies the light's colour x
    power by its shader's emission. An Emission node straight into the active Light Output, with
    constant (unlinked) Color and Strength, gives Color x Strength, read exactly; without nodes the
    factor is 1. Anything else (textures, IES, Blackbody or other nodes linked into the Emission,
    a Mix or a group in between, no emission linked) cannot be one factor: it is left out (the
    light is taken as colour x power) and ``note`` names the light and says why."""
    tree = data.node_tree if getattr(data, "use_nodes", False) else None
    if tree is None:
        return np.ones(3), ""
    outputs = [n for n in tree.nodes if n.type == 'OUTPUT_LIGHT']
    output = next((n for n in outputs if getattr(n, "is_active_output", False)), outputs[0] if outputs else None)
    why = None
    if output is None or not output.inputs["Surface"].is_linked:
        why = "no Emission reaches its Light Output"
    else:
        emission = output.inputs["Surface"].links[0].from_node
        if emission.type != 'EMISSION':
            why = f"its Light Output is fed by a {emission.bl_label} node, not an Emission"
        elif emission.inputs["Color"].is_linked or emission.inputs["Strength"].is_linked:
            linked = [n for n in ("Color", "Strength") if emission.inputs[n].is_linked]
            why = f"its Emission's {' and '.join(linked)} {'is' if len(linked) == 1 else 'are'} linked to other nodes"
        else:
            colour = np.array(emission.inputs["Color"].default_value[:3], dtype=np.float64)
            return colour * float(emission.inputs["Strength"].default_value), ""
    return np.ones(3), (f"light '{name}' has a node tree shprt cannot read as one factor ({why}; textures "
                        f"and IES are not read): it is taken as colour x power, without the node tree")


def scene_lights(scene, selection=None, view_layer=None):
    """The LightSources that ``selection`` names (default: every light that renders): the scene's LIGHT
    objects and the lights instanced by collections or geometry nodes (instanced_lights).

    A name that is neither is a ValueError naming it."""
    import bpy
    view_layer = view_layer or bpy.context.view_layer
    selection = selection or LightSelection()
    instances = instanced_lights()
    if selection.names is None:
        sources = [light_source(o) for o in scene.objects if light_renders(o, view_layer)]
        sources += [light_source(obj, matrix, name) for name, (obj, matrix, parent) in instances.items()
                    if instance_renders(obj, parent)]
    else:
        sources = []
        for name in selection.names:
            obj = scene.objects.get(name)
            if obj is not None and obj.type == 'LIGHT':
                sources.append(light_source(obj))
            elif name in instances:
                sources.append(light_source(instances[name][0], instances[name][1], name))
            else:
                raise ValueError(f"--lights: '{name}' is not a light object of scene '{scene.name}'")
    return sorted(sources, key=lambda s: s.name)


#: Separates an instanced light's instancer from its own name: "Empty/Lamp".
INSTANCE_SEPARATOR = "/"


def instanced_lights(depsgraph=None):
    """{name: (light object, (4, 4) world matrix, instancer object or None)} of the lights the evaluated depsgraph instances
    (collection instance empties, geometry-node instances, particles), named "Instancer/Light";
    a light the same instancer instances again is "Instancer/Light 2", "... 3" in the depsgraph's
    order. A light inside an instanced collection is taken at the instance's world matrix."""
    import bpy
    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    out = {}
    for instance in depsgraph.object_instances:
        if not instance.is_instance or instance.object.type != 'LIGHT':
            continue
        parent = instance.parent.original.name if instance.parent is not None else "instance"
        base = f"{parent}{INSTANCE_SEPARATOR}{instance.object.original.name}"
        name, count = base, 1
        while name in out:
            count += 1
            name = f"{base} {count}"
        out[name] = (instance.object, np.array(instance.matrix_world, dtype=np.float64),
                     instance.parent.original if instance.parent is not None else None)
    return out


def instance_renders(obj, parent=None):
    """Whether an instanced light renders to diffuse surfaces (the depsgraph has already left out
    instancers hidden in the viewport): the instancer's render toggle and the light's own render,
    diffuse and portal settings."""
    if (parent is not None and parent.hide_render) or obj.hide_render or not getattr(obj, "visible_diffuse", True):
        return False
    return not (obj.data.type == 'AREA' and getattr(obj.data.cycles, "is_portal", False))


def group_bounds_centre(objects):
    """(3,) float64 centre of the world bounds of ``objects``' bounding boxes; the origin when none."""
    corners = [np.array(o.matrix_world, dtype=np.float64) @ np.append(np.array(c), 1.0)
               for o in objects for c in o.bound_box]
    if not corners:
        return np.zeros(3)
    corners = np.array(corners)[:, :3]
    return 0.5 * (corners.min(axis=0) + corners.max(axis=0))


def group_points(objects):
    """(n, 3) float64 world positions of the objects' mesh vertices (for angle_from_distant)."""
    out = []
    for o in objects:
        if o.type != 'MESH':
            continue
        co = np.empty(len(o.data.vertices) * 3, dtype=np.float32)
        o.data.vertices.foreach_get("co", co)
        m = np.array(o.matrix_world, dtype=np.float64)
        out.append(co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3])
    return np.concatenate(out) if out else np.zeros((0, 3))


def project_lights(lights, centre, bands, points=None, seen_from="the group's"):
    """Project each LightSource from ``centre``; a list of dicts, one per light:

    name, type, coefficients (bands**2, 3) float64, angle_from_distant (degrees), warning
    (a sentence, or '' when the light is near enough to distant), notes. ``points`` (n, 3),
    the baked vertices, also give the group's size (core: AT_CENTRE_FRACTION); ``seen_from`` names
    the centre in the warning ("the group's", or "the object's" for --light-centre object)."""
    points = np.zeros((0, 3)) if points is None else points
    low, high = (points.min(axis=0), points.max(axis=0)) if len(points) else (np.zeros(3), np.zeros(3))
    size = float(np.linalg.norm(high - low))
    out = []
    for light in lights:
        coefficients = project_light_source(light, centre, bands, size)
        if not np.all(np.isfinite(coefficients)):
            raise ValueError(f"light '{light.name}': its projection is not finite")
        angle = angle_from_distant(light, centre, points)
        warning = ""
        if angle > DISTANT_WARNING_DEGREES:
            warning = (f"light '{light.name}' is near the baked objects: its direction varies by up to "
                       f"{angle:.1f} degrees over them (more than {DISTANT_WARNING_DEGREES:g}); "
                       f"PRT takes it as distant, seen from {seen_from} centre")
        out.append({"name": light.name, "type": light.type, "coefficients": coefficients,
                    "angle_from_distant": angle, "warning": warning, "notes": list(light.notes),
                    "centre": np.asarray(centre, dtype=np.float64), "bounds": (low, high)})
    return out


def bounds_corners(low, high):
    """(8, 3) float64 corners of the box low..high."""
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    return np.array([[(low, high)[i][0], (low, high)[j][1], (low, high)[k][2]]
                     for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def sources_report(projected):
    """The report's / JSON's list: [{name, type, coefficients (list), angle_from_distant}]."""
    return [{"name": p["name"], "type": p["type"], "coefficients": np.asarray(p["coefficients"]).tolist(),
             "angle_from_distant": p["angle_from_distant"]} for p in projected]
