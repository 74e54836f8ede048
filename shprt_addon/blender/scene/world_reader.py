"""Projecting a scene's world (or an HDRI file) into SH light coefficients.

The common world, a Background fed by an Environment Texture (optionally through
a Mapping node), is read directly: the image's texels are projected exactly and
the Mapping rotation is applied by an SH rotation. A Background with a plain colour
is a constant, projected in closed form. Every other world (sky textures, mixes,
gradients, linked strengths, colour spaces that need OpenColorIO) is rendered by
Cycles to an equirect image (world_render.py) and that is projected: exact for
what Cycles shows, at the cost of a render. Only that case renders.
"""

import math

import numpy as np

from ...core.env.lookup import lookup_environment
from ...core.env.projection import project_equirect, project_samples
from ...core.env.mirror_ball import mirror_ball_directions, mirror_ball_texel_solid_angles
from ...core.sh.rotation import rotate_sh
from .image_pixels import ImageNeedsRender, ImageReadError, load_image_file, read_image_pixels
from .world_render import render_world_equirect

SQRT_4PI = math.sqrt(4.0 * math.pi)


class WorldError(ValueError):
    """The world cannot give a light (missing, empty, broken image)."""


class WorldLight:
    """A projected light and how it was obtained.

    Attributes
    ----------
    coefficients : (bands**2, 3) float64, Blender frame.
    method : 'image' (direct projection of an environment image), 'constant' or
        'render' (Cycles rendered the world first).
    origin : str, a one-line description for reports and the UI.
    notes : list of str, repairs and warnings (clamped texels, 8-bit images).
    radiance : callable (n, 3) world directions -> (n, 3) radiance, for previews.
    """

    def __init__(self, coefficients, method, origin, notes, radiance):
        self.coefficients = coefficients
        self.method = method
        self.origin = origin
        self.notes = notes
        self.radiance = radiance


class _Plan:
    """What the world graph says: the direct path's inputs, or why it must be rendered."""

    def __init__(self, kind, reason="", colour=None, image=None, projection=None,
                 rotation=None, strength=1.0, node_name=""):
        self.kind, self.reason = kind, reason
        self.colour, self.image, self.projection = colour, image, projection
        self.rotation = np.eye(3) if rotation is None else rotation
        self.strength, self.node_name = strength, node_name


class _NeedsRender(Exception):
    """The graph is one only Cycles can evaluate (e.g. a muted node passing a constant)."""


def _source_node(socket, muted=None):
    """The node feeding an input socket as Cycles sees it; (None, None) when it is unlinked.

    Reroutes are followed, and so are muted nodes: Cycles replaces a muted node by
    its internal link (a muted Mapping passes its Vector through unrotated), and
    where the node has none for the output used (a muted Environment Texture or
    Background) the input is as good as unlinked. The names of the muted nodes
    passed are appended to ``muted`` when given. A muted node whose passed input is
    itself unlinked gives that input's default value: _NeedsRender.
    """
    while socket.is_linked:
        link = socket.links[0]
        if not link.is_valid or link.is_muted:
            return None, None
        node = link.from_node
        if node.type == 'REROUTE':
            socket = node.inputs[0]
            continue
        if node.mute:
            if muted is not None:
                muted.append(node.name)
            through = [l for l in node.internal_links if l.to_socket == link.from_socket]
            if not through:
                return None, None
            socket = through[0].from_socket
            if not socket.is_linked:
                raise _NeedsRender(f"muted node '{node.name}' passes its unlinked {socket.name} through")
            continue
        return node, link.from_socket
    return None, None


def _active_output(tree):
    outputs = [n for n in tree.nodes if n.type == 'OUTPUT_WORLD']
    for node in outputs:
        if node.is_active_output and node.target in {'ALL', 'CYCLES'}:
            return node
    return outputs[0] if outputs else None


def _mapping_rotation(node):
    """Lookup rotation of a Mapping node fed by world directions, or a reason it is not one.

    Checked against Cycles (docs/NOTES-blender.md): POINT gives
    R (S d) + L, TEXTURE R^T (d - L) / S, VECTOR R (S d), NORMAL normalize(R d / S),
    with R = Euler(rotation, 'XYZ'); the texture normalises the result, so a
    direction lookup is a pure rotation exactly when L = 0 (for POINT and TEXTURE)
    and S is uniform and positive.
    """
    from mathutils import Euler

    for name in ("Location", "Rotation", "Scale"):
        if name in node.inputs and node.inputs[name].is_linked:
            return None, f"Mapping '{node.name}' has a linked {name}"
    source, socket = _source_node(node.inputs["Vector"])
    if source is None:
        return None, f"Mapping '{node.name}' has no vector input"
    if not (source.type == 'TEX_COORD' and socket.name in {"Generated", "Object"}
            and getattr(source, "object", None) is None):
        return None, f"Mapping '{node.name}' is fed by {source.name}, not world directions"
    scale = np.array(node.inputs["Scale"].default_value)
    if not (np.allclose(scale, scale[0]) and scale[0] > 0):
        return None, f"Mapping '{node.name}' has a non-uniform or negative scale"
    # VECTOR and NORMAL disable their Location socket: inputs["Location"] raises KeyError.
    if node.vector_type in {'POINT', 'TEXTURE'} and np.any(np.array(node.inputs["Location"].default_value) != 0):
        return None, f"Mapping '{node.name}' has a location"
    r = np.array(Euler(node.inputs["Rotation"].default_value, 'XYZ').to_matrix())
    return (r.T if node.vector_type == 'TEXTURE' else r), ""


def _plan_world(world):
    try:
        return _plan_world_graph(world)
    except _NeedsRender as why:
        return _Plan('render', str(why))


def _plan_world_graph(world):
    if not getattr(world, "use_nodes", True) or world.node_tree is None:
        return _Plan('constant', colour=np.array(world.color[:3], dtype=np.float64))
    output = _active_output(world.node_tree)
    if output is None:
        raise WorldError(f"world '{world.name}' has no World Output node, so it gives no light")
    muted = []
    shader, _ = _source_node(output.inputs["Surface"], muted)
    if shader is None and muted:
        raise WorldError(f"world '{world.name}': node '{muted[0]}' is muted, so nothing reaches "
                         "the World Output's Surface")
    if shader is None:
        raise WorldError(f"world '{world.name}': nothing is connected to the World Output's Surface")
    if shader.type != 'BACKGROUND':
        return _Plan('render', f"the world's shader is {shader.name}, not a Background")
    if shader.inputs["Strength"].is_linked:
        return _Plan('render', f"Background '{shader.name}' has a linked Strength")
    strength = float(shader.inputs["Strength"].default_value)
    colour_node, _ = _source_node(shader.inputs["Color"])
    if colour_node is None:
        return _Plan('constant', colour=np.array(shader.inputs["Color"].default_value[:3]), strength=strength)
    if colour_node.type != 'TEX_ENVIRONMENT':
        return _Plan('render', f"Background '{shader.name}' is fed by {colour_node.name}")
    if colour_node.image is None:
        raise WorldError(f"world '{world.name}': Environment Texture '{colour_node.name}' has no image")
    rotation = np.eye(3)
    vector_node, socket = _source_node(colour_node.inputs["Vector"])
    if vector_node is not None:
        if vector_node.type == 'MAPPING':
            rotation, reason = _mapping_rotation(vector_node)
            if rotation is None:
                return _Plan('render', reason)
        elif not (vector_node.type == 'TEX_COORD' and socket.name in {"Generated", "Object"}
                  and getattr(vector_node, "object", None) is None):
            return _Plan('render', f"Environment Texture '{colour_node.name}' is fed by {vector_node.name}")
    return _Plan('image', image=colour_node.image, projection=colour_node.projection,
                 rotation=rotation, strength=strength, node_name=colour_node.name)


def _constant_light(colour, strength, bands):
    c = np.zeros((bands * bands, 3))
    c[0] = np.asarray(colour[:3], dtype=np.float64) * strength * SQRT_4PI   # L00 = c * Y00 * 4 pi
    return c


def project_image_pixels(pixels, projection, bands, name):
    """Light coefficients (bands**2, 3) of an environment image in its own frame, and repair notes."""
    if projection == 'MIRROR_BALL':
        h, w = pixels.shape[:2]
        dirs = mirror_ball_directions(w, h).reshape(-1, 3)
        weights = mirror_ball_texel_solid_angles(w, h).ravel()
        rgb = np.asarray(pixels[..., :3], dtype=np.float64).reshape(-1, 3)
        inside = weights > 0
        if not np.all(np.isfinite(rgb[inside])):
            raise WorldError(f"{name}: texels inside the ball are NaN or Inf")
        negative = int(np.count_nonzero(rgb[inside] < 0))
        rgb = np.where(rgb < 0, 0.0, rgb)
        coefficients = project_samples(np.where(inside[:, None], rgb, 0.0), dirs, weights, bands)
    else:
        result = project_equirect(pixels, bands, name=name)
        coefficients, negative = result.coefficients, result.negative_texels
    notes = [f"{name}: {negative} negative texel channel(s) clamped to 0"] if negative else []
    return coefficients, notes


def _image_light(plan, bands, cache=None):
    """WorldLight of an environment-image plan.

    cache : optional dict; the image's own-frame projection is kept there by the image's
        state, so that a Mapping rotation or a strength change is only an SH rotation and a
        scale (preview_live.py keeps one, cleared when images change).
    """
    image, projection = plan.image, plan.projection
    name = f"image '{image.name}'"
    key = (image.name, image.filepath, tuple(image.size), projection, bands)
    if cache is not None and key in cache:
        texture_frame, notes = cache[key]
    else:
        try:
            pixels, notes = read_image_pixels(image)
        except ImageReadError as error:
            raise WorldError(str(error)) from None
        try:
            texture_frame, repairs = project_image_pixels(pixels, projection, bands, name)
        except ValueError as error:
            raise WorldError(str(error)) from None
        notes = notes + repairs
        if cache is not None:
            cache[key] = (texture_frame, notes)
    # The texture is looked up at R d, so the world is f(R d) = f((R^T)^T d): turn by R^T.
    coefficients = rotate_sh(texture_frame, plan.rotation.T) * plan.strength
    rotation, strength = plan.rotation, plan.strength

    def radiance(dirs):
        pixels, _ = read_image_pixels(image)          # only previews ask for it
        return lookup_environment(pixels, dirs, projection, rotation)[:, :3] * strength

    rotated = "" if np.allclose(rotation, np.eye(3)) else ", rotated by its Mapping node"
    origin = f"{name} ({projection.lower()}{rotated}, strength {strength:g})"
    return WorldLight(coefficients, 'image', origin, notes, radiance)


def project_world(scene, bands, render_width=256, allow_render=True, cache=None):
    """Project ``scene.world`` to (bands**2, 3) light coefficients; see the module docstring.

    allow_render : False returns None for a world that only a Cycles render can read.
    cache : optional dict for :func:`_image_light`.
    Raises WorldError with a one-line message naming the scene, world, node or image.
    """
    world = scene.world
    if world is None:
        raise WorldError(f"scene '{scene.name}' has no world to project")
    plan = _plan_world(world)
    if plan.kind == 'image':
        try:
            return _image_light(plan, bands, cache)
        except ImageNeedsRender as why:
            plan = _Plan('render', str(why))
    if plan.kind == 'constant':
        coefficients = _constant_light(plan.colour, plan.strength, bands)
        value = plan.colour[:3] * plan.strength
        return WorldLight(coefficients, 'constant',
                          f"world '{world.name}' constant colour {tuple(round(float(v), 4) for v in value)}",
                          [], lambda dirs: np.tile(value, (len(dirs), 1)))
    if not allow_render:
        return None
    pixels = render_world_equirect(world, render_width)
    result = project_equirect(pixels, bands, name=f"render of world '{world.name}'")
    notes = [f"world '{world.name}' rendered by Cycles at {render_width}x{render_width // 2} because {plan.reason}"]
    return WorldLight(result.coefficients, 'render', f"world '{world.name}' (rendered by Cycles)", notes,
                      lambda dirs: lookup_environment(pixels, dirs)[:, :3])


def project_hdri_file(path, bands):
    """Project an image file as a world Environment Texture with default mapping and strength 1."""
    image = None
    try:
        image = load_image_file(path)
    except ImageReadError as error:
        raise WorldError(str(error)) from None
    plan = _Plan('image', image=image, projection='EQUIRECTANGULAR')
    try:
        light = _image_light(plan, bands)
    except ImageNeedsRender as why:
        raise WorldError(f"{why}; set the image's colour space to Linear Rec.709 or sRGB") from None
    light.origin = f"file '{path}' (equirectangular, strength 1)"
    return light
