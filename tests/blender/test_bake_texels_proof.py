"""Proof of the texel bake: read at each vertex's UV it agrees with the vertex bake; normal maps perturb it."""

import bpy
import numpy as np
import pytest

from shprt_addon.core.bake.transfer import AO_NORMALISER
from shprt_addon.core.texels.normal_maps import sample_bilinear
from bake_scenes import bake, attribute_array
from texel_scenes import sphere_corner_uvs, texel_bake, texel_transfer, uv_grid, uv_sphere, uv_triangles_of

pytestmark = pytest.mark.blender

#: Rays per point in the texel-versus-vertex comparison.
COMPARE_RAYS = 256

#: The RMS AO difference between the vertex bake and the texel bake read at the vertices'
#: UVs allowed: two independent estimates of a visible fraction p with R rays differ by
#: sqrt(2 p (1 - p) / R) <= sqrt(0.5 / R) = 0.044 at R = 256 for Monte Carlo sampling (the
#: Fibonacci sampler does better), plus the bilinear read's interpolation between texel
#: centres; measured 0.0046 on this scene, so 0.015 holds both with room, and a texel bake of another point (or normal) fails it.
TEXEL_VERTEX_RMS = 0.015


def test_texel_bake_read_at_vertex_uvs_agrees_with_the_vertex_bake(scene):
    sphere = uv_sphere(scene, segments=48, rings=24)
    uv_grid(scene, "floor", segments=2, size=4, location=(0, 0, -0.5))
    bake([sphere], rays=COMPARE_RAYS)
    vertex_ao = attribute_array(sphere.data, "SHPRT_AO")[:, 0]
    texel_bake([sphere], width=256, rays=COMPARE_RAYS)
    t, _ = texel_transfer("sphere")
    # Read away from the map's border columns and the poles (sphere_corner_uvs' inner corners).
    uv, corners, inner = sphere_corner_uvs(sphere)
    read = sample_bilinear(t[..., :1] / AO_NORMALISER, uv)[:, 0]
    difference = read[inner] - vertex_ao[corners[inner]]
    rms = float(np.sqrt(np.mean(difference ** 2)))
    print(f"texel vs vertex AO: RMS {rms:.4f}, max {np.abs(difference).max():.4f} over {inner.sum()} corners; "
          f"AO range {vertex_ao.min():.3f} .. {vertex_ao.max():.3f}")
    assert vertex_ao.min() < 0.5                 # the floor shadows the sphere's underside: a real test
    assert rms < TEXEL_VERTEX_RMS


#: An open plane's transfer is exact whatever the ray count (the unoccluded-exact estimator):
#: float32 storage only, and the float32 rounding of the normal map's colour.
NORMAL_MAP_TOLERANCE = 1e-5

#: Rays for the tilted normals over a floor, which blocks the tilted hemisphere's part below the plane.
TILT_RAYS = 4096

#: A partly blocked hemisphere's transfer by TILT_RAYS Fibonacci rays against a 400k-point
#: quadrature: the point set's error is O(1 / rays) at the blocked boundary, ~1e-3 measured.
TILT_TOLERANCE = 5e-3


def blocked_below_plane(normal, points=400_000):
    """(9,) transfer of a point with shading normal ``normal`` whose rays below z = 0 are blocked."""
    from shprt_addon.core.sh.basis import sh_basis
    from shprt_addon.core.sh.quadrature import fibonacci_sphere
    w = fibonacci_sphere(points)
    weight = np.maximum(w @ normal, 0.0) * (w[:, 2] > 0)
    return (sh_basis(w, 3) * weight[:, None]).sum(axis=0) * 4 * np.pi / points


@pytest.mark.parametrize("angle", [0.0, 30.0, 60.0])
def test_a_tangent_space_normal_map_tilts_the_texel_normals(scene, angle):
    """Open plane: rays that dip below it pass through it (as Cycles traces them), so the transfer is
    exactly the open transfer about the tilted normal; over a floor they are blocked by the floor."""
    from bake_scenes import expected_open_transfer
    from texel_scenes import normal_map_material
    plane = uv_grid(scene, segments=2)
    theta = np.radians(angle)
    # Tangent space (T, B, N) = (+X, +Y, +Z) on bmesh's grid (u along x, v along y).
    normal_map_material(plane, (0.5 + 0.5 * np.sin(theta), 0.5, 0.5 + 0.5 * np.cos(theta)))
    tilted = np.array([np.sin(theta), 0.0, np.cos(theta)])
    result = texel_bake([plane], width=8, rays=16, dilate=0, occluder_scope="group")
    t, _ = texel_transfer("grid")
    np.testing.assert_allclose(t.reshape(-1, 9), np.broadcast_to(expected_open_transfer(tilted[None])[0], (64, 9)),
                               atol=NORMAL_MAP_TOLERANCE)
    assert result.objects[0].as_report()["normal_maps"] == ["bumpy"]
    floor = uv_grid(scene, "floor", segments=1, size=400, location=(0, 0, -0.01))
    texel_bake([plane], width=8, rays=TILT_RAYS, dilate=0)
    t, _ = texel_transfer("grid")
    np.testing.assert_allclose(t.reshape(-1, 9), np.broadcast_to(blocked_below_plane(tilted), (64, 9)),
                               atol=TILT_TOLERANCE)
    # The vertex bake has no normal map: every vertex keeps the plane's own normal.
    bpy.data.objects.remove(floor)
    bake([plane], rays=16, occluder_scope="group")
    np.testing.assert_allclose(attribute_array(plane.data, "SHPRT_T0")[:, :3],
                               np.broadcast_to(expected_open_transfer(np.array([[0, 0, 1.0]]))[0, :3], (9, 3)),
                               atol=NORMAL_MAP_TOLERANCE)


# --------------------------------------------------------------------------- normal maps reached other ways

#: The tilt of the routed normal maps: far enough from the plane's normal that following or not
#: following the map differs by far more than NORMAL_MAP_TOLERANCE in every coefficient of band 1.
ROUTED_TILT = 50.0


@pytest.mark.parametrize("route", ["reroute", "group", "bump", "vector-math", "mapped"])
def test_normal_maps_through_reroutes_groups_and_bump_nodes(scene, route):
    """Open plane, a 50-degree tangent-space tilt: through Reroutes, a node group and under a Bump node the
    texels hold the exact open transfer about the tilted normal; the Bump's Height, a Normalize node in
    between and a Mapping into the image are not followed, each with a note naming the material (the plain
    normal for Normalize; the uniform image is the same without its mapping)."""
    from bake_scenes import expected_open_transfer
    from texel_scenes import routed_normal_map_material
    plane = uv_grid(scene, segments=2)
    theta = np.radians(ROUTED_TILT)
    routed_normal_map_material(plane, (0.5 + 0.5 * np.sin(theta), 0.5, 0.5 + 0.5 * np.cos(theta)), route)
    followed = route != "vector-math"
    normal = np.array([np.sin(theta), 0.0, np.cos(theta)]) if followed else np.array([0.0, 0.0, 1.0])
    result = texel_bake([plane], width=8, rays=16, dilate=0, occluder_scope="group")
    t, _ = texel_transfer("grid")
    np.testing.assert_allclose(t.reshape(-1, 9), np.broadcast_to(expected_open_transfer(normal[None])[0], (64, 9)),
                               atol=NORMAL_MAP_TOLERANCE)
    assert result.objects[0].as_report()["normal_maps"] == (["routed"] if followed else [])
    notes = [n for n in result.notes if "material 'routed'" in n]
    if route == "bump":
        assert len(notes) == 1 and "Bump node" in notes[0] and "height" in notes[0], result.notes
    elif route == "vector-math":
        assert len(notes) == 1 and "ShaderNodeVectorMath" in notes[0] and "mesh's normal" in notes[0], result.notes
    elif route == "mapped":
        assert len(notes) == 1 and "linked Vector" in notes[0] and "routed_normal" in notes[0], result.notes
    else:
        assert notes == [], result.notes


def test_a_bump_node_without_a_height_passes_its_normal_map_on_silently(scene):
    from bake_scenes import expected_open_transfer
    from texel_scenes import routed_normal_map_material
    plane = uv_grid(scene, segments=2)
    theta = np.radians(ROUTED_TILT)
    material = routed_normal_map_material(plane, (0.5 + 0.5 * np.sin(theta), 0.5, 0.5 + 0.5 * np.cos(theta)), "bump")
    material.node_tree.nodes.remove(next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeTexNoise"))
    result = texel_bake([plane], width=8, rays=16, dilate=0, occluder_scope="group")
    t, _ = texel_transfer("grid")
    tilted = np.array([[np.sin(theta), 0.0, np.cos(theta)]])
    np.testing.assert_allclose(t.reshape(-1, 9), np.broadcast_to(expected_open_transfer(tilted)[0], (64, 9)),
                               atol=NORMAL_MAP_TOLERANCE)
    assert not [n for n in result.notes if "routed" in n], result.notes


def test_normal_maps_behind_a_mix_shader_and_under_a_muted_bump_are_followed(scene, cli, tmp_path):
    """Through the command line: a Principled BSDF with a normal map reached through a Mix Shader (with a
    Transparent BSDF), and a normal map under a muted Bump node (Blender passes a muted Bump's Normal input
    on), bake the exact open transfer about the tilted normal, with no note; they were dropped (the mesh's
    normal: one silently, the other with a note calling the Bump 'not a Normal Map')."""
    import json
    from bake_scenes import expected_open_transfer, save_blend
    from texel_scenes import normal_map_material, routed_normal_map_material
    theta = np.radians(ROUTED_TILT)
    colour = (0.5 + 0.5 * np.sin(theta), 0.5, 0.5 + 0.5 * np.cos(theta))
    mixed = uv_grid(scene, "mixed", segments=2, location=(-3.0, 0.0, 0.0))
    normal_map_material(mixed, colour, name="mixmat")
    tree = mixed.data.materials[0].node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    mix, transparent = tree.nodes.new("ShaderNodeMixShader"), tree.nodes.new("ShaderNodeBsdfTransparent")
    tree.links.new(transparent.outputs[0], mix.inputs[1])      # the BSDF with the normal map second
    tree.links.new(bsdf.outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], output.inputs["Surface"])
    muted = uv_grid(scene, "muted", segments=2, location=(3.0, 0.0, 0.0))
    material = routed_normal_map_material(muted, colour, "bump", name="bumpmat")
    next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeBump").mute = True
    blend, report, baked = tmp_path / "in.blend", tmp_path / "r.json", tmp_path / "out.blend"
    for image in bpy.data.images:
        image.pack()            # generated pixels are not saved otherwise
    save_blend(blend)
    run = cli("bake", blend, "--target", "texels", "--resolution", "8", "--dilate", "0", "--rays", "16",
              "--lights", "none", "--occluders", "group", "--report", report, "--save", baked, "--quiet")
    assert run.returncode == 0, run.stderr
    data = json.loads(report.read_text())
    assert {o["name"]: o["normal_maps"] for o in data["objects"]} == {"mixed": ["mixmat"], "muted": ["bumpmat"]}
    assert data["notes"] == [], data["notes"]
    bpy.ops.wm.open_mainfile(filepath=str(baked))
    tilted = expected_open_transfer(np.array([[np.sin(theta), 0.0, np.cos(theta)]]))[0]
    for name in ("mixed", "muted"):
        t, _ = texel_transfer(name)
        np.testing.assert_allclose(t.reshape(-1, 9), np.broadcast_to(tilted, (64, 9)), atol=NORMAL_MAP_TOLERANCE)
