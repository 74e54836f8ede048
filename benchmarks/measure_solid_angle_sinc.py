"""Measure how far Ko & Ko's sinc(theta) solid-angle weight is from the exact one.

Ko & Ko (2008, after Ramamoorthi's prefilter.c) weights a texel by
``2*PI/width * 2*PI/height * sinc(theta)``: the Jacobian of the angular
("light probe") map at the texel's centre. This script measures

1. on the angular map it was written for: per-texel relative error of the centre
   Jacobian against the exact texel integral, and the error of the total (4 pi);
2. on Blender's equirect map, where the same idea is (2pi/W)(pi/H) cos(elevation):
   the per-row error (exactly 1 - sinc(pi / 2H)), and
3. the effect on real light coefficients: Blender's bundled HDRIs projected (a) the
   paper's way, centre samples with centre-Jacobian weights, (b) centre samples with
   exact texel solid angles, and (c) shprt's exact texel integrals.

Usage: .venv/bin/python benchmarks/measure_solid_angle_sinc.py   (needs bpy for 3)
"""

import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from shprt_addon.core.env.projection import project_equirect, project_samples  # noqa: E402
from shprt_addon.core.env.equirect import equirect_directions, equirect_texel_solid_angles  # noqa: E402
from shprt_addon.reference.equirect_reference import equirect_texel_solid_angles_midpoint  # noqa: E402

#: Gauss nodes per texel side for the angular map's exact texel integral.
NODES = 12


def angular_map_errors(size):
    """Centre-Jacobian vs exact solid angle of texels fully inside an angular map's disk."""
    nodes, weights = np.polynomial.legendre.leggauss(NODES)
    edges = 2.0 * np.arange(size + 1) / size - 1.0
    centres = 0.5 * (edges[:-1] + edges[1:])
    half = 1.0 / size
    xs = (centres[:, None] + half * nodes[None, :])            # (size, NODES)
    r = np.sqrt(xs[:, None, :, None] ** 2 + xs[None, :, None, :] ** 2)
    jac = math.pi ** 2 * np.sinc(r)                            # d omega / dA = pi sin(pi r) / r; np.sinc(x) = sin(pi x)/(pi x)
    inside = r <= 1.0
    exact = np.einsum("ijab,a,b->ij", np.where(inside, jac, 0.0), weights, weights) * half * half
    rc = np.sqrt(centres[:, None] ** 2 + centres[None, :] ** 2)
    seed = (2 * math.pi / size) ** 2 * np.sinc(rc)              # Ko & Ko's formula, np.sinc(rc) = sinc(pi rc)
    fully_inside = inside.all(axis=(2, 3))
    rel = np.abs(seed[fully_inside] / exact[fully_inside] - 1.0)
    seed_total = seed[rc <= 1.0].sum()
    return rel.max(), np.median(rel), seed_total / (4 * math.pi) - 1.0, exact.sum() / (4 * math.pi) - 1.0


def bundled_hdri_effect():
    try:
        import bpy
    except ImportError:
        print("(bpy not importable: skipping the bundled-HDRI part)")
        return
    from shprt_addon.blender.scene.image_pixels import read_image_pixels
    folder = bpy.utils.system_resource('DATAFILES', path='studiolights/world')
    print("\n3. Bundled HDRIs, 3 bands: max |difference| / |L00| against exact texel integrals")
    print(f"   {'hdri':<14} {'paper (centre, sinc weight)':>27} {'centre, exact weight':>21}")
    for name in sorted(os.listdir(folder)):
        if not name.endswith(".exr"):
            continue
        image = bpy.data.images.load(os.path.join(folder, name))
        pixels, _ = read_image_pixels(image)
        h, w = pixels.shape[:2]
        rgb = np.clip(pixels[..., :3].astype(np.float64), 0, None)
        exact = project_equirect(rgb, 3).coefficients
        dirs = equirect_directions(w, h).reshape(-1, 3)
        weights_seed = np.repeat(equirect_texel_solid_angles_midpoint(w, h), w)
        weights_exact = np.repeat(equirect_texel_solid_angles(w, h), w)
        seed = project_samples(rgb.reshape(-1, 3), dirs, weights_seed, 3)
        centre = project_samples(rgb.reshape(-1, 3), dirs, weights_exact, 3)
        scale = np.abs(exact[0]).max()
        print(f"   {name:<14} {np.abs(seed - exact).max() / scale:>27.2e} {np.abs(centre - exact).max() / scale:>21.2e}")


def main():
    print("1. Angular map (Ko & Ko's parameterisation): paper's weight vs exact texel solid angle")
    print(f"   {'size':>6} {'max rel err':>12} {'median':>10} {'total err (paper)':>17} {'total err (exact)':>18}")
    for size in (64, 256, 1024):
        mx, med, total, total_exact = angular_map_errors(size)
        print(f"   {size:>6} {mx:>12.2e} {med:>10.2e} {total:>17.2e} {total_exact:>18.2e}")
    print("\n2. Equirect: centre-Jacobian (2pi/W)(pi/H)cos(e) vs exact (2pi/W)(sin e1 - sin e0)")
    for h in (128, 512, 2048):
        w = 2 * h
        rel = np.abs(equirect_texel_solid_angles_midpoint(w, h) / equirect_texel_solid_angles(w, h) - 1).max()
        print(f"   H={h:<5} max rel err {rel:.2e} (1 - sinc(pi/2H) = {1 - math.sin(math.pi / (2 * h)) / (math.pi / (2 * h)):.2e})")
    bundled_hdri_effect()


if __name__ == "__main__":
    main()
