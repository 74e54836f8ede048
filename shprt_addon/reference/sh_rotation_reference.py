"""Slow reference for :func:`shprt_addon.core.sh.rotation.sh_rotation_matrix`. No bpy use.

M_ij = integral over the sphere of Y_i(w) Y_j(R^T w) dw, by a Gauss product rule exact
for the degree-2(bands - 1) polynomials the integrand is.
"""

from ..core.bands import check_bands
from ..core.sh.basis import sh_basis
from ..core.sh.quadrature import gauss_sphere_quadrature
from ..core.sh.rotation import check_rotation


def sh_rotation_matrix_by_quadrature(rotation, bands):
    """The same matrix as :func:`shprt_addon.core.sh.rotation.sh_rotation_matrix`, by exact spherical quadrature (slow)."""
    bands = check_bands(bands)
    r = check_rotation(rotation)
    dirs, weights = gauss_sphere_quadrature(2 * (bands - 1))
    original = sh_basis(dirs, bands)
    turned = sh_basis(dirs @ r, bands)
    return (original * weights[:, None]).T @ turned
