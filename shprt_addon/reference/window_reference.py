"""The slow twin of core/sh/convolution.py's automatic window: every width tried. No bpy use."""

import numpy as np

from ..core.bands import bands_from_n_coeffs
from ..core.codec.metrics import negative_irradiance_share
from ..core.sh.convolution import AUTO_WINDOW_MAX_WIDTH_PER_BAND, AUTO_WINDOW_SHAPE, apply_window


def scan_nonnegative_width(transfers, light, shape=AUTO_WINDOW_SHAPE, count=2000):
    """The slow twin of convolution.widest_nonnegative_width: the widest of ``count`` evenly
    spaced widths in [1, 8 x bands] that shades every point non-negatively, by trying each; the
    points negative at width 1 (no window helps them) are left out, one by one."""
    t = np.asarray(transfers, dtype=np.float64)
    c = np.asarray(light, dtype=np.float64)[:t.shape[1]]
    t = np.array([row for row in t if negative_irradiance_share(row[None], apply_window(c, shape, 1.0)) == 0.0])\
        .reshape(-1, t.shape[1])
    bands = bands_from_n_coeffs(t.shape[1])
    best = None
    for width in np.linspace(1.0, AUTO_WINDOW_MAX_WIDTH_PER_BAND * bands, count):
        if negative_irradiance_share(t, apply_window(c, shape, width)) == 0.0:
            best = float(width)
    return best

