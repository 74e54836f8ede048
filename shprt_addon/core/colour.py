"""Colour, defined once: Rec. 709 luminance and the sRGB transfer function both ways. No bpy use."""

import numpy as np

#: Rec. 709 (and sRGB) luminance weights of linear R, G, B; they sum to 1.
REC709_LUMA = np.array([0.2126, 0.7152, 0.0722])


def luminance(rgb):
    """Rec. 709 luminance (...,) of (..., 3) linear RGB."""
    rgb = np.asarray(rgb, dtype=np.float64)
    return rgb @ REC709_LUMA


def srgb_to_linear(values):
    """The sRGB transfer function's inverse (IEC 61966-2-1), elementwise, float32."""
    v = np.asarray(values, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, np.power((v + 0.055) / 1.055, 2.4)).astype(np.float32)


def linear_to_srgb_bytes(linear):
    """(..., 3) linear values in [0, 1] (clipped) to sRGB-encoded uint8 (IEC 61966-2-1)."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.round(srgb * 255.0).astype(np.uint8)
