"""Shaders never show a negative irradiance channel as colour: shprt_irradiance clamps at 0.

A ringing light can make a shadowed vertex's sum_k L_k t_k negative in a channel; the
shipped decoders, the generator (every layout) and the viewer's float path clamp it.
"""

import os
import re

import pytest

from shprt_addon.core.codec import glsl_decoders as gd

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def irradiance_body(source):
    match = re.search(r"vec3 shprt_irradiance\(in vec3 L\[9\], in highp float t\[9\]\)\s*\{(.*?)\}", source, re.S)
    assert match, "no shprt_irradiance in the shader"
    return " ".join(match.group(1).split())


@pytest.mark.parametrize("method,variant,path", gd.shipped_shaders())
def test_shipped_decoders_clamp_irradiance_at_zero(method, variant, path):
    with open(path, encoding="utf-8") as f:
        body = irradiance_body(f.read())
    assert body.startswith("return max(") and body.endswith(", vec3(0.0));"), body
    for k in range(9):
        assert f"L[{k}] * t[{k}]" in body


def test_generated_auto_decoder_clamps_too():
    body = irradiance_body(gd.generate_decoder({"method": "auto32", "bits": [5, 4, 3, 3, 4, 4, 3, 3, 3],
                                                "quantizers": ["midrise"] * 9}, "float"))
    assert body.startswith("return max(") and body.endswith(", vec3(0.0));"), body


def test_viewer_clamps_the_float_irradiance():
    with open(os.path.join(REPO, "viewer", "shprt.js"), encoding="utf-8") as f:
        source = f.read()
    assert "vec3 e_float = max(shprt_sum(shprt_light, tf), vec3(0.0));" in source
