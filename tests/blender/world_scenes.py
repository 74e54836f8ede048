"""Helpers for the Blender-side tests: images, worlds, the six-quad probe, Cycles bakes,
and the exact irradiance of piecewise-constant environment images.

Imported by tests/blender/conftest.py and the test modules (pytest puts this folder
on sys.path). Everything that makes bpy data takes the scene to use; nothing here
resets Blender (the ``blender`` fixture of conftest.py does).
"""

import math

import bpy  # before bmesh, which is bpy's
import bmesh
import numpy as np

from shprt_addon.blender.scene.cycles_settings import configure_cycles
from shprt_addon.core.env.equirect import equirect_directions
from shprt_addon.core.env.mirror_ball import mirror_ball_directions, mirror_ball_texel_solid_angles

#: The six outward normals of the probe mesh, in the order the quads are made.
FACE_NORMALS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


# --------------------------------------------------------------------------- images

def float_image(name, pixels, pack=True):
    """A float32 bpy image holding ``pixels`` (h, w, 3|4), row 0 at the bottom, linear.

    Packed by default: the packed bytes are a linear float EXR that Cycles and
    image.pixels read exactly (docs/NOTES-blender.md; Image.save() would
    write sRGB-encoded values instead).
    """
    pixels = np.asarray(pixels, dtype=np.float32)
    h, w = pixels.shape[:2]
    rgba = np.ones((h, w, 4), np.float32)
    rgba[..., :pixels.shape[2]] = pixels[..., :4]
    image = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
    image.pixels.foreach_set(np.ascontiguousarray(rgba).ravel())
    if pack:
        image.pack()
    return image


def save_exr(image, path, scene):
    """Write ``image`` as a linear 32-bit float EXR (save_render with the scene's EXR settings)."""
    settings = scene.render.image_settings
    settings.file_format = 'OPEN_EXR'
    settings.color_depth = '32'
    image.save_render(path, scene=scene)


def cap_pixels(directions, centre, half_angle_deg, radiance, inside=None):
    """(h, w, 3) image: ``radiance`` where the texel centre is within the cap, else 0."""
    c = np.asarray(centre, float) / np.linalg.norm(centre)
    in_cap = directions @ c >= math.cos(math.radians(half_angle_deg))
    if inside is not None:
        in_cap &= inside
    return np.repeat(np.where(in_cap, float(radiance), 0.0)[..., None], 3, axis=2)


def equirect_cap(width, height, centre, half_angle_deg, radiance):
    return cap_pixels(equirect_directions(width, height), centre, half_angle_deg, radiance)


def mirror_ball_cap(size, centre, half_angle_deg, radiance):
    inside = mirror_ball_texel_solid_angles(size, size) > 0
    return cap_pixels(mirror_ball_directions(size, size), centre, half_angle_deg, radiance, inside)


# --------------------------------------------------------------------------- worlds

def new_world(scene, name="World"):
    """A fresh world on ``scene`` with no nodes at all."""
    world = bpy.data.worlds.new(name)
    scene.world = world
    world.use_nodes = True
    world.node_tree.nodes.clear()
    return world


def environment_world(scene, image, projection='EQUIRECTANGULAR', interpolation='Closest',
                      strength=1.0, rotation_deg=None, mapping_type='POINT'):
    """World: [TexCoord.Generated -> Mapping ->] Environment Texture -> Background -> Output."""
    world = new_world(scene)
    nodes, links = world.node_tree.nodes, world.node_tree.links
    env = nodes.new('ShaderNodeTexEnvironment')
    env.image, env.projection, env.interpolation = image, projection, interpolation
    background = nodes.new('ShaderNodeBackground')
    background.inputs['Strength'].default_value = strength
    output = nodes.new('ShaderNodeOutputWorld')
    links.new(env.outputs['Color'], background.inputs['Color'])
    links.new(background.outputs['Background'], output.inputs['Surface'])
    if rotation_deg is not None:
        coords = nodes.new('ShaderNodeTexCoord')
        mapping = nodes.new('ShaderNodeMapping')
        mapping.vector_type = mapping_type
        mapping.inputs['Rotation'].default_value = [math.radians(a) for a in rotation_deg]
        links.new(coords.outputs['Generated'], mapping.inputs['Vector'])
        links.new(mapping.outputs['Vector'], env.inputs['Vector'])
    return world


def constant_world(scene, colour, strength=1.0):
    world = new_world(scene)
    nodes = world.node_tree.nodes
    background = nodes.new('ShaderNodeBackground')
    background.inputs['Color'].default_value = (*colour, 1.0)
    background.inputs['Strength'].default_value = strength
    output = nodes.new('ShaderNodeOutputWorld')
    world.node_tree.links.new(background.outputs['Background'], output.inputs['Surface'])
    return world


def euler_xyz_matrix(rotation_deg):
    """Blender's Euler(rotation, 'XYZ').to_matrix(), R = Rz Ry Rx, as numpy."""
    x, y, z = (math.radians(a) for a in rotation_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(x), -math.sin(x)], [0, math.sin(x), math.cos(x)]])
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rz = np.array([[math.cos(z), -math.sin(z), 0], [math.sin(z), math.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx


# --------------------------------------------------------------------------- Cycles

def cycles_scene(scene, samples=64, seed=0):
    """Cycles on the CPU at fixed ``samples`` and ``seed`` (the add-on's configure_cycles)."""
    return configure_cycles(scene, samples, seed=seed)


def six_quads(scene, name="probe"):
    """Six separate unit quads (4 own vertices each) facing +X, -X, +Y, -Y, +Z, -Z.

    Returns the object; vertex 4 f + i belongs to face f (normal FACE_NORMALS[f]).
    """
    bm = bmesh.new()
    for n in FACE_NORMALS:
        axis = int(np.argmax(np.abs(n)))
        a = np.zeros(3)
        a[(axis + 1) % 3] = 1.0
        b = np.cross(n, a)
        verts = [bm.verts.new(tuple(n + p * a + q * b)) for p, q in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        bm.faces.new(verts)
    bm.normal_update()
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    normals = np.array([p.normal[:] for p in mesh.polygons])
    assert np.allclose(normals, FACE_NORMALS), normals
    return obj


def bake_direct_diffuse(scene, obj):
    """Cycles DIFFUSE bake, pass_filter {'DIRECT'}, into a FLOAT_COLOR POINT attribute.

    Returns (faces, 3) float64: the mean over each face's 4 vertices of the baked
    RGB, which is irradiance / pi (docs/NOTES-blender.md).
    """
    mesh = obj.data
    attr = mesh.color_attributes.new("bake", 'FLOAT_COLOR', 'POINT')
    mesh.color_attributes.active_color = attr
    for other in scene.objects:
        other.select_set(False)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    scene.render.bake.target = 'VERTEX_COLORS'
    bpy.ops.object.bake(type='DIFFUSE', pass_filter={'DIRECT'}, target='VERTEX_COLORS')
    buf = np.empty(len(mesh.vertices) * 4, np.float32)
    mesh.color_attributes.active_color.data.foreach_get('color', buf)
    per_vertex = buf.reshape(-1, 4)[:, :3].astype(np.float64)
    return per_vertex.reshape(len(mesh.polygons), 4, 3).mean(axis=1)


# --------------------------------------------------------------------------- exact irradiance

#: Sub-cells per texel side for the exact irradiance. Each sub-cell's first moment
#: (integral of d over it) is exact; only sub-cells cut by a normal's horizon are
#: approximated, and they are pi / (H * SUBDIVISION) wide.
SUBDIVISION = 8


def equirect_irradiance(pixels, normals, subdivision=SUBDIVISION):
    """(n, 3) E(n) = integral of L max(0, n.w) dw of a piecewise-constant equirect image.

    Each non-zero texel is cut into subdivision^2 cells; per cell the moment
    m = integral of w dw is closed form, and the cell adds L max(0, n.m).
    """
    pixels = np.asarray(pixels, np.float64)[..., :3]
    h, w = pixels.shape[:2]
    normals = np.asarray(normals, np.float64)
    rows, cols = np.nonzero(np.any(pixels != 0, axis=2))
    t = np.arange(subdivision + 1) / subdivision
    out = np.zeros((len(normals), 3))
    for row, col in zip(rows, cols):
        e = math.pi * ((row + t) / h - 0.5)             # elevation edges of the cells
        phi = math.pi - 2 * math.pi * (col + t) / w      # decreasing azimuth edges
        cos2 = (e / 2 + np.sin(2 * e) / 4)               # antiderivative of cos^2 e
        sin2 = np.sin(e) ** 2 / 2                        # antiderivative of sin e cos e
        de_c2, de_s2 = np.diff(cos2), np.diff(sin2)      # per elevation cell
        p0, p1 = phi[1:], phi[:-1]                       # p0 < p1
        mx = de_c2[:, None] * (np.sin(p1) - np.sin(p0))[None, :]
        my = de_c2[:, None] * (np.cos(p0) - np.cos(p1))[None, :]
        mz = de_s2[:, None] * (p1 - p0)[None, :]
        moments = np.stack([mx.ravel(), my.ravel(), mz.ravel()], axis=1)
        cosines = np.maximum(normals @ moments.T, 0.0).sum(axis=1)
        out += cosines[:, None] * pixels[row, col][None, :]
    return out


def mirror_ball_irradiance(pixels, normals, subdivision=SUBDIVISION):
    """(n, 3) E(n) of a piecewise-constant mirror-ball image (midpoint rule per sub-cell).

    dw = 4 dA in the disk coordinates (x, z) = (2u - 1, 2v - 1) (core/env/mirror_ball.py);
    only sub-cells whose centre is inside the disk count.
    """
    pixels = np.asarray(pixels, np.float64)[..., :3]
    h, w = pixels.shape[:2]
    normals = np.asarray(normals, np.float64)
    rows, cols = np.nonzero(np.any(pixels != 0, axis=2))
    t = (np.arange(subdivision) + 0.5) / subdivision
    out = np.zeros((len(normals), 3))
    for row, col in zip(rows, cols):
        x = 2 * (col + t) / w - 1
        z = 2 * (row + t) / h - 1
        xx, zz = np.meshgrid(x, z)
        r2 = xx ** 2 + zz ** 2
        s = np.sqrt(np.clip(1 - r2, 0, None))
        d = np.stack([2 * s * xx, 1 - 2 * s * s, 2 * s * zz], -1).reshape(-1, 3)
        weight = np.where(r2 < 1, 4.0 * (2 / w) * (2 / h) / subdivision ** 2, 0.0).ravel()
        cosines = (np.maximum(normals @ d.T, 0.0) * weight[None, :]).sum(axis=1)
        out += cosines[:, None] * pixels[row, col][None, :]
    return out


def clamped_cosine_factor(l):
    """A_l of Ramamoorthi-Hanrahan, computed with log-gamma so that l may be large."""
    if l == 0:
        return math.pi
    if l == 1:
        return 2 * math.pi / 3
    if l % 2:
        return 0.0
    half = l // 2
    return (2 * math.pi * (-1) ** (half - 1) / ((l + 2) * (l - 1))
            * math.exp(math.lgamma(l + 1) - l * math.log(2) - 2 * math.lgamma(half + 1)))


def cap_truncation_error(half_angle_deg, radiance, bands, terms=400):
    """max over the sphere of |E - E_bands| for a uniform cap of ``radiance``.

    A cap is zonal: E(theta) = sum_l A_l (2l+1)/2 I_l P_l(cos theta) with
    I_l = integral of P_l over [cos alpha, 1] = (P_(l-1) - P_(l+1))(cos alpha)/(2l+1),
    so the error of keeping ``bands`` bands is the tail of that series (summed to
    ``terms``; the terms beyond are below 1e-6 of the peak).
    """
    ca = math.cos(math.radians(half_angle_deg))
    x = np.concatenate([[ca], np.cos(np.linspace(0, math.pi, 1441))])
    p_prev, p = np.ones_like(x), x.copy()          # P_0, P_1 (Bonnet's recurrence below)
    values = [p_prev, p]
    for l in range(1, terms + 1):
        p_prev, p = p, ((2 * l + 1) * x * p - l * p_prev) / (l + 1)
        values.append(p)
    tail = np.zeros(len(x) - 1)
    for l in range(bands, terms):
        a_l = clamped_cosine_factor(l)
        if a_l == 0.0:
            continue
        i_l = (values[l - 1][0] - values[l + 1][0]) / (2 * l + 1)
        tail += a_l * (2 * l + 1) / 2 * i_l * values[l][1:]
    return radiance * float(np.abs(tail).max())


# --------------------------------------------------------------------------- files

def write_png16(path, width, height, value):
    """A 16-bit RGB PNG of one constant ``value`` (0..65535), written by hand."""
    import struct
    import zlib

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    row = b"\x00" + struct.pack(">H", value) * 3 * width
    header = struct.pack(">IIBBBBB", width, height, 16, 2, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(row * height))
                + chunk(b"IEND", b""))


def srgb_decode(v):
    """The sRGB EOTF (IEC 61966-2-1), in float64."""
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def assert_one_line_naming(error, *names):
    """The error's message is one line and contains every one of ``names``."""
    message = str(error)
    assert message and "\n" not in message.strip(), message
    for name in names:
        assert name in message, f"{name!r} is not named in: {message}"
