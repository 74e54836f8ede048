"""Deterministic point sets on the sphere. No bpy use."""

import math

import numpy as np


def fibonacci_sphere(count):
    """(count, 3) float64 unit vectors, nearly uniform (spherical Fibonacci lattice).

    Point i has z = 1 - (2i + 1)/count and azimuth 2 pi i / golden ratio
    (Marques et al. 2013, "Spherical Fibonacci Point Sets for Illumination Integrals").
    """
    if count < 1:
        raise ValueError(f"a sphere point set needs at least 1 point, got {count}")
    i = np.arange(count, dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / count
    phi = 2.0 * math.pi * ((i * (math.sqrt(5.0) - 1.0) / 2.0) % 1.0)
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def gauss_sphere_quadrature(degree):
    """Quadrature exact for polynomials of total degree <= ``degree`` on the sphere.

    Gauss-Legendre in z times the uniform rule in azimuth.
    Returns (directions (n, 3) float64, weights (n,) float64 summing to 4 pi).
    """
    n_z = degree // 2 + 1
    n_phi = degree + 1
    z, w = np.polynomial.legendre.leggauss(n_z)
    phi = 2.0 * math.pi * (np.arange(n_phi) + 0.5) / n_phi
    r = np.sqrt(1.0 - z * z)
    dirs = np.stack([np.outer(r, np.cos(phi)), np.outer(r, np.sin(phi)),
                     np.outer(z, np.ones(n_phi))], axis=-1).reshape(-1, 3)
    weights = np.outer(w, np.full(n_phi, 2.0 * math.pi / n_phi)).ravel()
    return dirs, weights
