"""GLSL decoders: they compile (glslangValidator) and their arithmetic reproduces unpack_fields.

No GPU here, so the decode logic is checked through the generator's own expression
trees: glsl_decoders prints each field's tree as GLSL and reference/glsl_decoders_reference.py
evaluates the same tree in numpy float32 (float variant) or uint32 (int variant), operation
for operation.
The shipped shaders are checked to be the generator's current output, so the
numpy check covers the text that ships.
"""

import functools
import os
import shutil
import subprocess

import numpy as np
import pytest

from conftest import REPO
from system_packages import ensure_system_tool
from shprt_addon.core.codec import glsl_decoders as gd
from shprt_addon.core.codec.bit_packing import field_offsets, pack_fields, unpack_fields
from shprt_addon.core.codec.compression import METHOD_BITS, design_codec
from shprt_addon.reference.glsl_decoders_reference import decode_numpy, evaluate

#: Bit layouts beyond the fixed methods: what 'auto' can give (0-bit fields, 12-bit
#: fields over three bytes), fewer bands, and the limits (12 bytes; a 24-bit float field).
EXTRA_LAYOUTS = {
    "auto-like-32": [0, 7, 12, 1, 3, 0, 5, 2, 2],
    "auto-like-48": [9, 11, 0, 3, 7, 5, 1, 8, 4],
    "auto-like-64": [12, 12, 12, 12, 1, 7, 0, 0, 8],
    "M2-2-bands": METHOD_BITS["M2"][:4],
    "M4-1-band": METHOD_BITS["M4"][:1],
    "twelve-bytes": [11, 11, 11, 11, 11, 11, 11, 11, 8],
    "float-limit": [24, 24, 24, 24],
}
LAYOUTS = {**{m: bits for m, bits in METHOD_BITS.items()}, **EXTRA_LAYOUTS}
RANDOM_VERTICES = 3000
#: float32 arithmetic decode vs the float64 level table: bias + step * p rounds twice
#: in float32 (and mid-rise's top level is stored as the range's high end, not
#: bias + step * top); a few float32 ulps of the operands' size.
ARITHMETIC_ULPS = 4
GLSL_VERSIONS = {"float": ("100", "300 es", "330 core"), "int": ("300 es", "330 core")}
APT_TIMEOUT = 600


def layout_of_bits(name, bits):
    return gd.DecoderLayout(name, tuple(bits), (False,) * len(bits), ("uniform",) * len(bits))


def random_codes(bits, n, seed):
    rng = np.random.default_rng(seed)
    codes = np.stack([rng.integers(0, 1 << b, n, dtype=np.int64) for b in bits], axis=1)
    # The extremes: all zero, all ones, and alternating all-ones fields.
    top = np.array([(1 << b) - 1 for b in bits], dtype=np.int64)
    alternate = top * (np.arange(len(bits)) % 2)
    return np.vstack([codes, np.zeros_like(top), top, alternate, top - alternate])


def attribute_bytes(packed, layout):
    """The bytes as the attributes hold them: b0.. then zeros up to 4 per attribute."""
    out = np.zeros((packed.shape[0], 4 * layout.attributes), dtype=np.uint8)
    out[:, :packed.shape[1]] = packed
    return out


def subtrees(tree):
    yield tree
    for child in tree[1:]:
        if isinstance(child, tuple):
            yield from subtrees(child)


# --- the decode logic, in numpy --------------------------------------------------------

def test_segments_cover_each_stream_bit_once():
    for name, bits in LAYOUTS.items():
        for k, (offset, width, segments) in enumerate(zip(field_offsets(bits), bits, gd.field_segments(bits))):
            covered = []
            for s in segments:
                assert 0 <= s.shift and s.shift + s.width <= 8, (name, k, s)
                first = 8 * s.byte + (7 - s.high_bit)          # stream bit of the segment's MSB
                covered += range(first, first + s.width)
                assert s.place == offset + width - (first + s.width), (name, k, s)
            assert covered == list(range(int(offset), int(offset) + width)), (name, k)


@pytest.mark.parametrize("variant", gd.VARIANTS)
@pytest.mark.parametrize("name", list(LAYOUTS))
def test_field_arithmetic_reproduces_unpack_fields(name, variant):
    """Each field's tree, evaluated as the GLSL computes it, equals unpack_fields exactly."""
    bits = LAYOUTS[name]
    layout = layout_of_bits(name, bits)
    codes = random_codes(bits, RANDOM_VERTICES, seed=len(name))
    packed = pack_fields(codes, bits)
    expected = unpack_fields(packed, bits)
    assert np.array_equal(expected, codes)
    q = attribute_bytes(packed, layout)
    for k, segments in enumerate(gd.field_segments(bits)):
        value = evaluate(gd.field_expression(segments, variant), q, variant)
        assert value.dtype == (np.float32 if variant == "float" else np.uint32)
        assert np.array_equal(value.astype(np.int64), expected[:, k].astype(np.int64)), (name, k)


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_float_intermediates_stay_exact(name):
    """Every multiplier is a power of two and every intermediate below 2^24 with its
    fraction a multiple of 2^-8: no float32 rounding anywhere, on any GPU with IEEE floats."""
    bits = LAYOUTS[name]
    layout = layout_of_bits(name, bits)
    q = attribute_bytes(pack_fields(random_codes(bits, 500, seed=3), bits), layout)
    for segments in gd.field_segments(bits):
        for node in subtrees(gd.field_expression(segments, "float")):
            if node[0] == "mul":
                assert np.log2(node[2]) == round(np.log2(node[2]))
            value = evaluate(node, q, "float").astype(np.float64)
            assert np.all(np.abs(value) < 2 ** 24)
            assert np.all(value * 256 == np.round(value * 256))


def test_the_float_variant_refuses_fields_it_cannot_hold_exactly():
    with pytest.raises(ValueError, match="at most 24 bits"):
        gd.generate_decoder({"method": "x", "bits": [25], "quantizers": ["midrise"]}, "float")
    with pytest.raises(ValueError, match="12 bytes"):
        layout_of_bits("x", [12] * 9)


@functools.lru_cache(maxsize=None)
def synthetic_transfer(method):
    """Transfer-like columns of varied shapes. For 'auto', five varied columns and four
    constant ones, so that the allocation gives 0-bit fields, Lloyd-Max at 32 bits and
    mid-rise and mid-tread fields of 9 to 12 bits (over 8 bits Lloyd-Max is not tried)
    at 48 and 64; the fixed methods get one constant column (a zero step)."""
    rng = np.random.default_rng(7)
    n = 2000
    if method == "auto":
        columns = [rng.uniform(0.2, 1.0, n), rng.normal(0, 0.3, n), np.full(n, 0.05), rng.uniform(-0.5, 0.5, n),
                   np.full(n, -0.02), rng.laplace(0, 0.1, n), np.zeros(n), rng.uniform(-0.2, 0.2, n),
                   np.full(n, 0.01)]
    else:
        columns = [rng.uniform(0.2, 1.0, n), rng.normal(0, 0.3, n), rng.uniform(-0.5, 0.5, n),
                   rng.laplace(0, 0.1, n), np.full(n, 0.05), rng.uniform(-0.1, 0.3, n) ** 3,
                   rng.normal(0, 0.05, n), rng.uniform(-0.2, 0.2, n), rng.exponential(0.05, n)]
    return np.stack(columns, axis=1)


CODECS = [("M1", "midrise", 48), ("M2", "midrise", 48), ("M2", "midtread", 48), ("M3", "midrise", 48),
          ("M3", "midtread", 48), ("M4", "midrise", 48), ("auto", "midrise", 32), ("auto", "midrise", 48),
          ("auto", "midrise", 64)]


@functools.lru_cache(maxsize=None)
def codec(method, kind, budget, coefficients=9):
    return design_codec(synthetic_transfer(method)[:, :coefficients], method, kind, budget)


def test_the_auto_codecs_exercise_every_kind_and_width():
    auto = [codec(m, k, b) for m, k, b in CODECS if m == "auto"]
    assert {q.kind for c in auto for q in c.quantizers} == {"midrise", "midtread", "lloyd-max"}
    assert 0 in auto[0].bits and max(auto[-1].bits) == 12


@pytest.mark.parametrize("decode", gd.DECODES)
@pytest.mark.parametrize("variant", gd.VARIANTS)
@pytest.mark.parametrize("method, kind, budget", CODECS)
def test_decoding_reproduces_the_codec(method, kind, budget, variant, decode):
    """The shader's whole decode (fields, then table lookup or bias + step * p, in float32)
    equals Codec.decode: exactly for lookups, within a few float32 ulps arithmetically."""
    c = codec(method, kind, budget)
    packed = c.encode(synthetic_transfer(method))
    layout = gd.codec_layout(c, decode)
    uniforms = gd.uniform_values(c, decode)
    got = decode_numpy(c, attribute_bytes(packed, layout), uniforms, variant, decode)
    expected = c.decode(packed)
    codes = unpack_fields(packed, c.bits)
    for k, q in enumerate(c.quantizers):
        if layout.table[k]:
            assert np.array_equal(got[:, k], expected[:, k].astype(np.float32)), k
        else:
            size = abs(q.bias) + abs(q.step) * codes[:, k]
            ulp = np.spacing(np.float32(max(float(np.max(size)), np.finfo(np.float32).tiny)))
            assert np.max(np.abs(got[:, k] - expected[:, k])) <= ARITHMETIC_ULPS * ulp, k


def test_fewer_bands_decode_their_coefficients_and_zero_the_rest():
    c = codec("M2", "midrise", 48, coefficients=4)
    packed = c.encode(synthetic_transfer("M2")[:, :4])
    layout = gd.codec_layout(c)
    assert (layout.bytes, layout.attributes) == (4, 1)
    got = decode_numpy(c, attribute_bytes(packed, layout), gd.uniform_values(c), "int")
    assert np.allclose(got[:, :4], c.decode(packed), rtol=0, atol=1e-6)
    assert np.all(got[:, 4:] == 0)


def test_uniform_values_follow_the_layout():
    m3 = codec("M3", "midrise", 48)
    values = gd.uniform_values(m3)
    assert len(values["shprt_bias"]) == len(values["shprt_step"]) == 9
    assert values["shprt_levels"] == [v for k in (5, 6, 7, 8) for v in m3.levels[k].tolist()]
    assert "shprt_levels" not in gd.uniform_values(codec("M2", "midrise", 48))
    table = gd.uniform_values(codec("M1", "midrise", 48), "table")
    assert set(table) == {"shprt_levels"} and len(table["shprt_levels"]) == 9 * 256
    # The metadata dict works as the Codec does.
    assert gd.uniform_values(m3.as_metadata()) == values


def test_metadata_without_quantizer_kinds_is_decoded_by_table():
    """glTF's extras.shprt must have bits and levels (docs/INTERFACE.md); kinds and bias/step are optional."""
    m2 = codec("M2", "midrise", 48)
    extras = {"method": "M2", "bits": m2.bits, "levels": [q.levels.tolist() for q in m2.quantizers]}
    layout = gd.codec_layout(extras)
    assert all(layout.table) and not layout.arithmetic
    assert set(gd.uniform_values(extras)) == {"shprt_levels"}
    packed = m2.encode(synthetic_transfer("M2"))
    got = decode_numpy(extras, attribute_bytes(packed, layout), gd.uniform_values(extras), "int")
    assert np.array_equal(got, m2.decode(packed).astype(np.float32))
    assert "shprt_bias" not in gd.decoder_source(extras, "float")


# --- the shipped text ---------------------------------------------------------------------

@pytest.mark.parametrize("method, variant, path", gd.shipped_shaders(),
                         ids=[f"{m}-{v}" for m, v, _ in gd.shipped_shaders()])
def test_shipped_shaders_are_the_generators_output(method, variant, path):
    """So the numpy checks above cover the shipped text; `python -m shprt_addon.core.codec.glsl_decoders` rewrites them."""
    with open(path, encoding="utf-8") as f:
        assert f.read() == gd.generate_decoder(method, variant), f"{path} is stale"
    assert gd.decoder_source(method, variant) == gd.generate_decoder(method, variant)


@pytest.mark.parametrize("kind", ["midrise", "midtread"])
def test_a_fixed_methods_codec_gives_the_shipped_shader(kind):
    for method in METHOD_BITS:
        for variant in gd.VARIANTS:
            assert gd.decoder_source(codec(method, kind, 48), variant) == gd.decoder_source(method, variant)


def test_shipped_shaders_cite_every_fields_stream_bits():
    for method, variant, path in gd.shipped_shaders():
        with open(path, encoding="utf-8") as f:
            text = f.read()
        for k, (offset, bits) in enumerate(zip(field_offsets(METHOD_BITS[method]), METHOD_BITS[method])):
            assert f"p[{k}] = " in text and f"stream bits {offset}..{offset + bits - 1} ({bits} bits)" in text


def test_auto_needs_its_codec():
    with pytest.raises(ValueError, match="auto"):
        gd.decoder_source("auto")
    with pytest.raises(ValueError, match="variant"):
        gd.decoder_source("M2", "double")


def test_the_staged_extension_ships_the_shaders(tmp_path):
    import importlib.util
    spec = importlib.util.spec_from_file_location("stage_extension", os.path.join(REPO, "tools", "stage_extension.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    staged = module.stage(str(tmp_path / "extension"))
    for _, _, path in gd.shipped_shaders():
        assert os.path.exists(os.path.join(staged, "shaders", os.path.basename(path)))


# --- compiling with glslangValidator --------------------------------------------------

@pytest.fixture(scope="session")
def glslang():
    """glslangValidator's path; apt-get installs Debian's glslang-tools when it is missing
    and we are root (SHPRT_NO_APT=1 forbids that); otherwise the tests skip, saying why."""
    return ensure_system_tool("glslangValidator", lambda: shutil.which("glslangValidator"), "glslang-tools",
                              APT_TIMEOUT)


def vertex_shader(decoder, layout, variant, version):
    """A minimal vertex shader around the decoder: attributes in, irradiance out."""
    es1 = version == "100"
    vector = "vec4" if variant == "float" else "uvec4"
    lines = [f"#version {version}", decoder]
    for j in range(layout.attributes):
        if es1:
            lines.append(f"attribute vec4 a_shprt_q{j};")
        elif version.endswith("core"):
            lines.append(f"layout(location = {j + 1}) in {vector} a_shprt_q{j};")
        else:
            lines.append(f"in {vector} a_shprt_q{j};")
    lines += ["attribute vec3 a_position;" if es1 else "in vec3 a_position;",
              "uniform vec3 u_light[9];",
              "varying vec3 v_irradiance;" if es1 else "out vec3 v_irradiance;",
              "void main()", "{", "    float t[9];",
              f"    shprt_decode({', '.join(f'a_shprt_q{j}' for j in range(layout.attributes))}, t);",
              "    v_irradiance = shprt_irradiance(u_light, t);",
              "    gl_Position = vec4(a_position, 1.0);", "}", ""]
    return "\n".join(lines)


def compile_cases():
    cases = [(m, v, "arithmetic", ver) for m in METHOD_BITS for v in gd.VARIANTS for ver in GLSL_VERSIONS[v]]
    cases += [(m, v, "table", ver) for m in METHOD_BITS for v in gd.VARIANTS for ver in GLSL_VERSIONS[v][:1]]
    cases += [(f"auto{b}", v, d, ver) for b in (32, 48, 64) for v in gd.VARIANTS for d in gd.DECODES
              for ver in GLSL_VERSIONS[v]]
    cases += [("M2-2-bands", v, "arithmetic", ver) for v in gd.VARIANTS for ver in GLSL_VERSIONS[v]]
    return cases


def case_source(name, variant, decode):
    if name in METHOD_BITS:
        return name, gd.decoder_source(name, variant, decode)
    if name == "M2-2-bands":
        c = codec("M2", "midrise", 48, coefficients=4)
    else:
        c = codec("auto", "midrise", int(name[4:]))
    return c, gd.decoder_source(c, variant, decode)


@pytest.mark.parametrize("name, variant, decode, version", compile_cases(),
                         ids=["-".join(c).replace(" ", "") for c in compile_cases()])
def test_decoder_compiles(glslang, tmp_path, name, variant, decode, version):
    source, text = case_source(name, variant, decode)
    layout = gd.method_layout(source, decode) if isinstance(source, str) else gd.codec_layout(source, decode)
    path = tmp_path / "decoder.vert"
    path.write_text(vertex_shader(text, layout, variant, version))
    result = subprocess.run([glslang, str(path)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize("variant", gd.VARIANTS)
def test_the_compile_check_catches_errors(glslang, tmp_path, variant):
    """Not vacuous: the integer variant fails under GLSL ES 1.00, and a typo fails everywhere."""
    text = gd.decoder_source("M2", variant)
    layout = gd.method_layout("M2")
    path = tmp_path / "broken.vert"
    broken = vertex_shader(text, layout, variant, "100") if variant == "int" else \
        vertex_shader(text.replace("= floor(", "= flor(", 1), layout, variant, "330 core")
    path.write_text(broken)
    result = subprocess.run([glslang, str(path)], capture_output=True, text=True, timeout=60)
    assert result.returncode != 0


# --- RGB codes (interreflections): the RGB codecs' decoders ---------------------------------

from shprt_addon.core.codec.compression import RGB_CODECS, CompressionSettings  # noqa: E402
from shprt_addon.core.codec.rgb_codecs import design_rgb_codec  # noqa: E402
from shprt_addon.reference.glsl_decoders_reference import decode_rgb_numpy  # noqa: E402

RGB_METHODS = [("M2", 48), ("M3", 48), ("M4", 48), ("auto", 48), ("auto", 32)]


@functools.lru_cache(maxsize=None)
def rgb_codec(name, method, budget):
    base = synthetic_transfer("M2")
    tint = 1.0 + 0.4 * np.random.default_rng(11).uniform(size=(base.shape[0], 1, 3))
    t = base[:, :, None] * tint
    return design_rgb_codec(t, name, CompressionSettings(method, budget=budget)), t


def stream_bytes(codes, codec):
    """Each stream's bytes as its attributes hold them (zeros up to 4 per attribute)."""
    out = {}
    for stream, packed in codes.items():
        padded = np.zeros((packed.shape[0], 4 * -(-codec.stream_bytes(stream) // 4)), dtype=np.uint8)
        padded[:, :packed.shape[1]] = packed
        out[stream] = padded
    return out


@pytest.mark.parametrize("decode", gd.DECODES)
@pytest.mark.parametrize("variant", gd.VARIANTS)
@pytest.mark.parametrize("method, budget", RGB_METHODS)
@pytest.mark.parametrize("name", RGB_CODECS)
def test_rgb_decoding_reproduces_the_rgb_codec(name, method, budget, variant, decode):
    """The RGB shader's decode in float32 equals RGBCodec.decode: within a few float32 ulps of the
    values' size (two roundings more for 48+565's product with its colour)."""
    c, t = rgb_codec(name, method, budget)
    codes = c.encode(t)
    got = decode_rgb_numpy(c, stream_bytes(codes, c), gd.rgb_uniform_values(c, decode), variant, decode)
    expected = c.decode(codes)
    # The operands' size: the largest level of any field (bias + step * p), times the largest colour scale.
    size = max(np.abs(levels).max() for codec in c.codecs.values() for levels in codec.levels)
    if c.colour is not None:
        size *= max(np.abs(q.levels).max() for q in c.colour)
    ulp = np.spacing(np.float32(size))
    assert got.shape == expected.shape
    assert np.max(np.abs(got - expected)) <= 4 * ARITHMETIC_ULPS * ulp


def test_a_wrong_channel_is_caught_by_the_rgb_check():
    """Not vacuous: the R and B streams swapped decode to another answer."""
    c, t = rgb_codec("3x48", "M2", 48)
    codes = c.encode(t)
    swapped = dict(codes, R=codes["B"], B=codes["R"])
    got = decode_rgb_numpy(c, stream_bytes(swapped, c), gd.rgb_uniform_values(c), "float")
    assert np.max(np.abs(got - c.decode(codes))) > 1e-3


def test_rgb_uniforms_name_their_stream():
    c, _ = rgb_codec("3x32", "M4", 48)
    assert set(gd.rgb_uniform_values(c)) == {f"shprt_{u}_{s}" for u in ("bias", "step") for s in "RGB"}
    c, _ = rgb_codec("48+565", "M3", 48)
    assert set(gd.rgb_uniform_values(c)) == {"shprt_bias_M", "shprt_step_M", "shprt_levels_M",
                                             "shprt_colour_bias", "shprt_colour_step"}
    assert gd.rgb_uniform_values(c.as_metadata()) == gd.rgb_uniform_values(c)


def rgb_vertex_shader(decoder, codec, variant, version):
    """A minimal vertex shader around an RGB decoder: every stream's attributes in, irradiance out."""
    es1 = version == "100"
    vector = "vec4" if variant == "float" else "uvec4"
    lines, names, location = [f"#version {version}", decoder], [], 1
    for stream in codec.codecs:
        for j in range(-(-codec.stream_bytes(stream) // 4)):
            name = f"a_shprt_q{stream}{j}"
            names.append(name)
            if es1:
                lines.append(f"attribute vec4 {name};")
            elif version.endswith("core"):
                lines.append(f"layout(location = {location}) in {vector} {name};")
            else:
                lines.append(f"in {vector} {name};")
            location += 1
    lines += ["attribute vec3 a_position;" if es1 else "in vec3 a_position;", "uniform vec3 u_light[9];",
              "varying vec3 v_irradiance;" if es1 else "out vec3 v_irradiance;",
              "void main()", "{", "    float tr[9];", "    float tg[9];", "    float tb[9];",
              f"    shprt_decode_rgb({', '.join(names)}, tr, tg, tb);",
              "    v_irradiance = shprt_irradiance_rgb(u_light, tr, tg, tb);",
              "    gl_Position = vec4(a_position, 1.0);", "}", ""]
    return "\n".join(lines)


RGB_COMPILE_CASES = [(n, m, b, v, d, ver) for n in RGB_CODECS for m, b in (("M3", 48), ("auto", 32))
                     for v in gd.VARIANTS for d in gd.DECODES for ver in GLSL_VERSIONS[v]]


@pytest.mark.parametrize("name, method, budget, variant, decode, version", RGB_COMPILE_CASES,
                         ids=["-".join(map(str, c)).replace(" ", "") for c in RGB_COMPILE_CASES])
def test_rgb_decoder_compiles(glslang, tmp_path, name, method, budget, variant, decode, version):
    c, _ = rgb_codec(name, method, budget)
    path = tmp_path / "rgb.vert"
    path.write_text(rgb_vertex_shader(gd.generate_rgb_decoder(c, variant, decode), c, variant, version))
    result = subprocess.run([glslang, str(path)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
