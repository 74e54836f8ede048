// shprt's glTF data in the browser, without three.js: reading meshes[i].extras.shprt and
// scenes[0].extras.shprt_light, the GLSL decoders (the add-on's shipped files, or text
// generated here for codecs whose bits are chosen per mesh), the decoder's uniforms, the
// viewer's vertex and fragment shaders, and the rotation of 3-band SH light.
//
// The byte format is docs/INTERFACE.md's (glTF section); the decoders'
// interface is docs/FORMAT.md's "GLSL decoders" section. The generator below is a port of
// shprt_addon/core/codec/glsl_decoders.py: for the same layout it writes the same GLSL code
// (tests/blender/test_viewer_decode.py compares the two, the header comments aside).

export const FORMAT_VERSION = 1;
export const COEFFICIENTS = 9;
export const VARIANTS = ['float', 'int'];
export const METHOD_BITS = {
  M1: [8, 8, 8, 8, 8, 8, 8, 8, 8],
  M2: [8, 6, 6, 6, 6, 4, 4, 4, 4],
  M3: [8, 6, 6, 6, 6, 4, 4, 4, 4],
  M4: [5, 4, 4, 4, 3, 3, 3, 3, 3],
};
/** The add-on's shipped decoders, relative to this module (the repository's layout). */
export const SHADER_DIR = new URL('../shprt_addon/shaders/', import.meta.url);
/** glTF (x, y, z) = Blender (x, z, -y): a glTF vector is this matrix times a Blender one. */
export const GLTF_FROM_BLENDER = [[1, 0, 0], [0, 0, 1], [0, -1, 0]];
const UNIFORM_KINDS = ['midrise', 'midtread'];
const MAX_BYTES = 12;
const COMPONENTS = 'xyzw';

// ------------------------------------------------------------------ reading the extras

/** Why a mesh's extras.shprt cannot be used, or '' when it can. */
export function extrasProblem(extras) {
  if (extras === undefined || extras === null) return 'no extras.shprt';
  if (typeof extras !== 'object') return 'extras.shprt is not an object';
  if (extras.format !== FORMAT_VERSION) {
    return `extras.shprt.format is ${JSON.stringify(extras.format)}, but this viewer reads format ` +
      `${FORMAT_VERSION} only (a newer add-on wrote this file? update the viewer)`;
  }
  if (extras.frame !== undefined && extras.frame !== 'gltf') {
    return `extras.shprt.frame is ${JSON.stringify(extras.frame)}; this viewer reads 'gltf' only`;
  }
  if (extras.target === 'texels') {
    const problem = mapsProblem(extras);
    if (problem) return problem;
  }
  const bands = extras.bands;
  if (!Number.isInteger(bands) || bands < 1) return `extras.shprt.bands is ${JSON.stringify(bands)}`;
  if (extras.method !== 'float') {
    const k = Math.min(bands * bands, COEFFICIENTS);
    for (const key of ['bits', 'levels', 'scale', 'bias']) {
      if (!Array.isArray(extras[key]) || extras[key].length !== k) {
        return `extras.shprt.${key} should list ${k} entries for method ${extras.method}`;
      }
    }
    for (let i = 0; i < k; i++) {
      const b = extras.bits[i];
      if (!Number.isInteger(b) || b < 0 || b > 24) return `extras.shprt.bits[${i}] is ${JSON.stringify(b)}`;
      if (!Array.isArray(extras.levels[i]) || extras.levels[i].length !== 2 ** b) {
        return `extras.shprt.levels[${i}] should hold 2^${b} levels`;
      }
    }
    if (bands > 3) return `method ${extras.method} with ${bands} bands: packed codes hold at most 3 bands`;
  }
  return '';
}

/** Why a texel-baked mesh's extras.shprt.maps cannot be decoded, or '' (docs/FORMAT.md "Texel maps"). */
export function mapsProblem(extras) {
  const maps = extras.maps;
  if (!maps || typeof maps !== 'object') return "extras.shprt.target is 'texels' but extras.shprt.maps is missing";
  if (extras.method === 'float') return "texel maps hold codes: extras.shprt.method 'float' has no codec to decode them";
  if (!Number.isInteger(maps.texcoord) || maps.texcoord < 0 || maps.texcoord > 3) {
    return `extras.shprt.maps.texcoord is ${JSON.stringify(maps.texcoord)} (TEXCOORD_0..3 are read)`;
  }
  for (const key of ['width', 'height']) {
    if (!Number.isInteger(maps[key]) || maps[key] < 1) return `extras.shprt.maps.${key} is ${JSON.stringify(maps[key])}`;
  }
  if (!Array.isArray(maps.textures) || !maps.textures.length || !maps.textures.every(Number.isInteger)) {
    return 'extras.shprt.maps.textures should list texture indices';
  }
  if (Array.isArray(extras.bits) && maps.textures.length * 4 < byteCount(extras.bits)) {
    return `extras.shprt.maps.textures holds ${4 * maps.textures.length} bytes a texel; its codes need ${byteCount(extras.bits)}`;
  }
  return '';
}

/** The three.js attribute name of glTF's TEXCOORD_n (GLTFLoader's: uv, uv1, uv2, uv3). */
export function uvAttributeName(texcoord) { return texcoord === 0 ? 'uv' : `uv${texcoord}`; }

/**
 * An 8-bit RGBA PNG's exact bytes: {width, height, data: Uint8Array of width x height x 4, row 0
 * first (the PNG's top row)}. The maps are decoded here rather than through an <img> or
 * ImageBitmap, which may premultiply alpha or convert colours: the alpha byte is code, not
 * opacity. Non-interlaced, bit depth 8, colour type 6, any row filters; zlib through the
 * browser's DecompressionStream.
 */
export async function decodeRgbaPng(bytes) {
  bytes = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
  const signature = [137, 80, 78, 71, 13, 10, 26, 10];
  if (!signature.every((b, i) => bytes[i] === b)) throw new Error('not a PNG');
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  let at = 8, width = 0, height = 0;
  const idat = [];
  while (at + 8 <= bytes.length) {
    const length = view.getUint32(at), kind = String.fromCharCode(...bytes.subarray(at + 4, at + 8));
    const body = bytes.subarray(at + 8, at + 8 + length);
    if (kind === 'IHDR') {
      width = view.getUint32(at + 8); height = view.getUint32(at + 12);
      const [depth, colour, , , interlace] = body.subarray(8, 13);
      if (depth !== 8 || colour !== 6 || interlace !== 0) {
        throw new Error(`PNG of bit depth ${depth}, colour type ${colour}, interlace ${interlace}: maps are 8-bit RGBA`);
      }
    } else if (kind === 'IDAT') idat.push(body);
    at += 12 + length;
  }
  const stream = new Blob(idat).stream().pipeThrough(new DecompressionStream('deflate'));
  const raw = new Uint8Array(await new Response(stream).arrayBuffer());
  const stride = 4 * width;
  if (raw.length < height * (stride + 1)) throw new Error('PNG data is shorter than its size says');
  const data = new Uint8Array(height * stride);
  for (let y = 0; y < height; y++) {
    const filter = raw[y * (stride + 1)], line = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    const row = data.subarray(y * stride, (y + 1) * stride), up = y ? data.subarray((y - 1) * stride, y * stride) : null;
    for (let x = 0; x < stride; x++) {
      const a = x >= 4 ? row[x - 4] : 0, b = up ? up[x] : 0, c = up && x >= 4 ? up[x - 4] : 0;
      let predicted = 0;
      if (filter === 1) predicted = a;
      else if (filter === 2) predicted = b;
      else if (filter === 3) predicted = (a + b) >> 1;
      else if (filter === 4) {
        const pa = Math.abs(b - c), pb = Math.abs(a - c), pc = Math.abs(a + b - 2 * c);
        predicted = pa <= pb && pa <= pc ? a : (pb <= pc ? b : c);
      } else if (filter !== 0) throw new Error(`PNG row filter ${filter}`);
      row[x] = (line[x] + predicted) & 255;
    }
  }
  return { width, height, data };
}

/**
 * The light of a file: {light: 9 rows of [r, g, b] (glTF frame; zero rows beyond the stored
 * bands), bands, notice}. light is null when scenes[0].extras.shprt_light is missing or bad.
 */
export function sceneLight(json) {
  const scene = (json.scenes || [])[json.scene || 0] || (json.scenes || [])[0];
  const rows = scene && scene.extras && scene.extras.shprt_light;
  if (rows === undefined) return { light: null, bands: 0, notice: 'the file has no scenes[0].extras.shprt_light' };
  return lightRows(rows, 'scenes[0].extras.shprt_light');
}

/** Rows of [r, g, b] (bands**2 of them) as 9 rows, or {light: null, notice}. */
export function lightRows(rows, where) {
  const bands = Math.round(Math.sqrt(Array.isArray(rows) ? rows.length : 0));
  const ok = Array.isArray(rows) && bands >= 1 && bands * bands === rows.length &&
    rows.every(r => Array.isArray(r) && r.length === 3 && r.every(Number.isFinite));
  if (!ok) return { light: null, bands: 0, notice: `${where} is not bands^2 rows of [r, g, b]` };
  const light = [];
  for (let k = 0; k < COEFFICIENTS; k++) light.push(k < rows.length ? rows[k].map(Number) : [0, 0, 0]);
  const notice = bands > 3 ? `${where} has ${bands} bands; this viewer shades with the first 3` : '';
  return { light, bands, notice };
}

/**
 * The file's scene lights, scenes[0].extras.shprt_light_sources (glTF frame): {sources: a list of
 * {name, type, enabled, factor, light (9 rows)}, notices}. An entry that is not bands^2 rows of
 * [r, g, b] is left out, with a notice naming it.
 */
export function sceneLightSources(json) {
  const scene = (json.scenes || [])[json.scene || 0] || (json.scenes || [])[0];
  const list = scene && scene.extras && scene.extras.shprt_light_sources;
  const sources = [], notices = [];
  if (list === undefined) return { sources, notices };
  if (!Array.isArray(list)) return { sources, notices: ['scenes[0].extras.shprt_light_sources is not a list'] };
  list.forEach((entry, i) => {
    const name = entry && typeof entry.name === 'string' ? entry.name : `source ${i}`;
    const read = lightRows(entry && entry.coefficients, `light source '${name}'`);
    if (!read.light) { notices.push(read.notice); return; }
    const factor = Number.isFinite(entry.factor) ? entry.factor : 1;
    sources.push({ name, type: String(entry.type || ''), enabled: entry.enabled !== false, factor, light: read.light });
  });
  return { sources, notices };
}

/**
 * The light with the scene lights on or off as asked: the file's total (which holds each source
 * as the file had it: enabled x factor) minus those, plus on[i] x factor of each. 9 rows.
 */
export function lightWithSources(total, sources, on) {
  return total.map((row, k) => row.map((value, c) => sources.reduce(
    (sum, s, i) => sum + ((on[i] ? 1 : 0) - (s.enabled ? 1 : 0)) * s.factor * s.light[k][c], value)));
}

/**
 * A mesh's own light (meshes[i].extras.shprt_light and shprt_light_sources, glTF frame), written
 * when it was baked with `--light-centre object`: {light (9 rows) or null, sources, notices}.
 * null light: the mesh has none and is shaded with the scene's.
 */
export function meshLight(meshDef) {
  const extras = meshDef && meshDef.extras;
  const name = (meshDef && meshDef.name) || 'a mesh';
  if (!extras || extras.shprt_light === undefined) return { light: null, sources: [], notices: [] };
  const read = lightRows(extras.shprt_light, `mesh '${name}' extras.shprt_light`);
  if (!read.light) return { light: null, sources: [], notices: [`${read.notice}: shaded with the scene's light`] };
  const own = sceneLightSources({ scenes: [{ extras: { shprt_light_sources: extras.shprt_light_sources } }] });
  return { light: read.light, sources: own.sources, notices: own.notices };
}

/**
 * A mesh's own light with the scene's toggles (sceneSources[i] on or off as on[i]): its total minus
 * each own source as the file had it, plus on[i] x factor of the own source of the same name. 9 rows.
 */
export function meshLightWithSources(own, sceneSources, on) {
  const zero = own.light.map(() => [0, 0, 0]);
  const aligned = sceneSources.map(s => own.sources.find(o => o.name === s.name) ||
    { name: s.name, enabled: false, factor: 0, light: zero });
  return lightWithSources(own.light, aligned, on);
}

/**
 * A light file as `project-env --json` writes it ({frame, bands, coefficients}) in glTF's frame:
 * {light, bands, notice}. frame 'blender' (project-env's) is turned by the SH rotation of
 * glTF's Y-up axes, as the exporter does; 'gltf' is used as it is.
 */
export function lightFromJson(data) {
  if (!data || !Array.isArray(data.coefficients)) return { light: null, bands: 0, notice: 'the light file has no coefficients' };
  const read = lightRows(data.coefficients, 'the light file');
  if (!read.light) return read;
  const frame = data.frame || 'blender';
  if (frame === 'blender') read.light = rotateLight(read.light, GLTF_FROM_BLENDER);
  else if (frame !== 'gltf') return { light: null, bands: 0, notice: `the light file's frame ${JSON.stringify(frame)} is unknown` };
  return read;
}

// ------------------------------------------------------------------ SH basis and rotation

const C0 = 0.5 / Math.sqrt(Math.PI);
const C1 = Math.sqrt(3 / (4 * Math.PI));
const C2 = 0.5 * Math.sqrt(15 / Math.PI);
const C20 = 0.25 * Math.sqrt(5 / Math.PI);
const C22 = 0.25 * Math.sqrt(15 / Math.PI);

/** The 9 real SH of docs/INTERFACE.md (no Condon-Shortley phase) at a unit direction. */
export function shBasis9([x, y, z]) {
  return [C0, C1 * y, C1 * z, C1 * x, C2 * x * y, C2 * y * z, C20 * (3 * z * z - 1), C2 * x * z, C22 * (x * x - y * y)];
}

// The 12 vertices of an icosahedron, a spherical 5-design: the mean over them of any
// polynomial of degree <= 5 is its mean over the sphere. A product of two functions of
// bands 0..2 (degree <= 2 each, also after a rotation) has degree <= 4, so the 12-point
// sum below is the integral exactly: the least-squares fit of the rotated basis in closed
// form (the points make the normal equations diagonal).
const PHI = (1 + Math.sqrt(5)) / 2;
const DESIGN = (() => {
  const out = [];
  for (const a of [-1, 1]) for (const b of [-PHI, PHI]) out.push([0, a, b], [a, b, 0], [b, 0, a]);
  return out.map(v => { const n = Math.hypot(...v); return v.map(c => c / n); });
})();

export function matVec(m, v) { return m.map(row => row.reduce((s, c, j) => s + c * v[j], 0)); }
export function matMul(a, b) { return a.map(row => b[0].map((_, j) => row.reduce((s, c, k) => s + c * b[k][j], 0))); }
export function transpose(m) { return m[0].map((_, j) => m.map(row => row[j])); }

/**
 * The 9x9 matrix M (rows) that rotates 3-band SH coefficients by the 3x3 rotation R (rows):
 * if c are the coefficients of f, M c are those of g(w) = f(R^T w), the function turned by R
 * (shprt_addon.core.sh.rotation.sh_rotation_matrix's meaning). M_ij = integral of
 * Y_i(w) Y_j(R^T w) dw, summed exactly over the icosahedron's vertices.
 */
export function shRotationMatrix(R) {
  const Rt = transpose(R);
  const m = Array.from({ length: COEFFICIENTS }, () => new Array(COEFFICIENTS).fill(0));
  const weight = 4 * Math.PI / DESIGN.length;
  for (const w of DESIGN) {
    const y = shBasis9(w);
    const yr = shBasis9(matVec(Rt, w));
    for (let i = 0; i < COEFFICIENTS; i++) for (let j = 0; j < COEFFICIENTS; j++) m[i][j] += weight * y[i] * yr[j];
  }
  return m;
}

/** 9 rows of [r, g, b] light turned by R: rows' = M rows. */
export function rotateLight(light, R) {
  const m = shRotationMatrix(R);
  return m.map(row => [0, 1, 2].map(c => row.reduce((s, mij, j) => s + mij * light[j][c], 0)));
}

/** Rotation by `angle` radians about glTF's up axis (+Y), then the tilt about +X. */
export function lightRotation(azimuth, tilt = 0) {
  const ca = Math.cos(azimuth), sa = Math.sin(azimuth), ct = Math.cos(tilt), st = Math.sin(tilt);
  const ry = [[ca, 0, sa], [0, 1, 0], [-sa, 0, ca]];
  const rx = [[1, 0, 0], [0, ct, -st], [0, st, ct]];
  return matMul(ry, rx);
}

// ------------------------------------------------------------------ decoder layouts

/** Bytes of a vertex's codes: ceil(sum(bits) / 8). */
export function byteCount(bits) { return Math.ceil(bits.reduce((s, b) => s + b, 0) / 8); }

/**
 * A decoder layout {name, bits, table (per field: looked up in shprt_levels), kinds}, checked.
 */
export function makeLayout(name, bits, kinds) {
  const table = kinds.map(kind => !UNIFORM_KINDS.includes(kind));
  if (bits.length < 1 || bits.length > COEFFICIENTS) throw new Error(`a decoder has 1 to 9 fields, got ${bits.length}`);
  if (byteCount(bits) > MAX_BYTES) throw new Error(`${bits.reduce((s, b) => s + b, 0)} bits need more than the 12 bytes of _SHPRT_Q0..Q2`);
  return { name, bits: bits.slice(), table, kinds: kinds.slice() };
}

export function layoutBytes(layout) { return byteCount(layout.bits); }
export function layoutAttributes(layout) { return Math.ceil(layoutBytes(layout) / 4); }
export function levelOffsets(layout) {
  let at = 0;
  return layout.bits.map((b, k) => { const o = layout.table[k] ? at : null; if (layout.table[k]) at += 2 ** b; return o; });
}
export function levelCount(layout) { return layout.bits.reduce((s, b, k) => s + (layout.table[k] ? 2 ** b : 0), 0); }

/**
 * The layout of a mesh's extras: a field whose scale (step) is positive decodes
 * arithmetically (its quantizer kind, extras.quantizer, is uniform), any other by its level
 * table (Lloyd-Max: the exporter writes scale 0 for it).
 */
export function layoutFromExtras(extras) {
  const uniformKind = UNIFORM_KINDS.includes(extras.quantizer) ? extras.quantizer : 'midrise';
  const kinds = extras.bits.map((_, k) => (extras.scale[k] > 0 ? uniformKind : 'lloyd-max'));
  return makeLayout(String(extras.method), extras.bits.map(Number), kinds);
}

/** The layout a shipped decoder's text implements, read from its field and coefficient lines. */
export function parseShippedLayout(text, name) {
  const bits = [], kinds = [];
  for (const line of text.split('\n')) {
    let m = line.match(/^\s*p\[(\d+)\] = .*\/\/ (?:stream .*\((\d+) bits\)|0 bits: nothing stored)/);
    if (m) bits[Number(m[1])] = m[2] === undefined ? 0 : Number(m[2]);
    m = line.match(/^\s*t\[(\d+)\] = (shprt_bias|shprt_levels)/);
    if (m) kinds[Number(m[1])] = m[2] === 'shprt_bias' ? 'midrise' : 'lloyd-max';
  }
  const n = bits.filter(b => b !== undefined).length;
  if (n === 0 || kinds.slice(0, n).some(k => k === undefined)) throw new Error(`cannot read the fields of decoder ${name}`);
  return makeLayout(name, bits.slice(0, n), kinds.slice(0, n));
}

/**
 * Why a layout does not decode a mesh's extras right, or '' when it does: its bits must be the
 * extras' bits, and an arithmetic field's levels must be bias + scale * i.
 */
export function layoutMismatch(layout, extras) {
  if (layout.bits.length !== extras.bits.length || layout.bits.some((b, k) => b !== extras.bits[k])) {
    return `its bits ${layout.bits.join(',')} are not the file's ${extras.bits.join(',')}`;
  }
  for (let k = 0; k < layout.bits.length; k++) {
    if (layout.table[k]) continue;
    const levels = extras.levels[k];
    const span = Math.max(...levels.map(Math.abs), 1e-30);
    for (let i = 0; i < levels.length; i++) {
      if (Math.abs(extras.bias[k] + extras.scale[k] * i - levels[i]) > 1e-6 * span) {
        return `field ${k} decodes as bias + step * p, but the file's levels[${k}] are not uniform`;
      }
    }
  }
  return '';
}

/** {shprt_bias, shprt_step, shprt_levels} (plain arrays) for a layout and a mesh's extras. */
export function uniformValues(layout, extras) {
  const bias = new Array(COEFFICIENTS).fill(0), step = new Array(COEFFICIENTS).fill(0), levels = [];
  layout.bits.forEach((_, k) => {
    if (layout.table[k]) levels.push(...extras.levels[k].map(Number));
    else { bias[k] = Number(extras.bias[k]); step[k] = Number(extras.scale[k]); }
  });
  return { shprt_bias: bias, shprt_step: step, shprt_levels: levels };
}

// ------------------------------------------------------------------ the generator (port of glsl_decoders.py)

/** Per field, its pieces that lie in one byte: {byte, shift, width, place}, most significant first. */
export function fieldSegments(bits) {
  const out = [];
  let offset = 0;
  for (const width of bits) {
    const start = offset, end = offset + width, pieces = [];
    let position = start;
    while (position < end) {
      const byte = Math.floor(position / 8);
      const stop = Math.min(end, 8 * (byte + 1));
      pieces.push({ byte, shift: 8 * (byte + 1) - stop, width: stop - position, place: end - stop });
      position = stop;
    }
    out.push(pieces);
    offset = end;
  }
  return out;
}

function floatSegment(s) {
  const b = ['byte', s.byte], r = s.shift, n = s.width, l = s.place;
  let term;
  if (r === 0 && n === 8) term = b;
  else if (r + n === 8) term = ['floor', ['mul', b, 2 ** -r]];
  else if (r === 0) return ['mul', ['fract', ['mul', b, 2 ** -n]], 2 ** (n + l)];
  else term = ['floor', ['mul', ['fract', ['mul', b, 2 ** -(r + n)]], 2 ** n]];
  return l ? ['mul', term, 2 ** l] : term;
}

function intSegment(s) {
  let term = ['byte', s.byte];
  const r = s.shift, n = s.width, l = s.place;
  if (r) term = ['shr', term, r];
  if (r + n < 8) term = ['and', term, 2 ** n - 1];
  return l ? ['shl', term, l] : term;
}

/** The expression tree of one field from its segments (nested arrays [op, ...]). */
export function fieldExpression(segments, variant) {
  if (!segments.length) return ['zero'];
  const [make, join] = variant === 'float' ? [floatSegment, 'add'] : [intSegment, 'or'];
  let tree = make(segments[0]);
  for (const s of segments.slice(1)) tree = [join, tree, make(s)];
  return tree;
}

function floatLiteral(value) {
  // Python's repr of these powers of two (2^-8 .. 2^24): integers get '.0'.
  const text = String(value);
  if (/e/i.test(text)) throw new Error(`${value} has no short exact decimal form`);
  return Number.isInteger(value) ? `${text}.0` : text;
}

/** GLSL text of an expression tree; byte j is component j % 4 of `${attribute}${j / 4}` (q0..; qR0.. for RGB streams). */
export function toGlsl(tree, variant, attribute = 'q') {
  const op = tree[0];
  if (op === 'byte') return `${attribute}${Math.floor(tree[1] / 4)}.${COMPONENTS[tree[1] % 4]}`;
  if (op === 'zero') return variant === 'float' ? '0.0' : '0u';
  if (op === 'mul') return `${toGlsl(tree[1], variant, attribute)} * ${floatLiteral(tree[2])}`;
  if (op === 'floor' || op === 'fract') return `${op}(${toGlsl(tree[1], variant, attribute)})`;
  if (op === 'add') return `${toGlsl(tree[1], variant, attribute)} + ${toGlsl(tree[2], variant, attribute)}`;
  const operand = node => { const t = toGlsl(node, variant, attribute); return node[0] === 'byte' ? t : `(${t})`; };
  if (op === 'shr' || op === 'shl') return `${operand(tree[1])} ${op === 'shr' ? '>>' : '<<'} ${tree[2]}u`;
  if (op === 'and') return `${operand(tree[1])} & 0x${tree[2].toString(16).toUpperCase()}u`;
  if (op === 'or') {
    const left = tree[1][0] === 'or' ? toGlsl(tree[1], variant, attribute) : operand(tree[1]);
    return `${left} | ${operand(tree[2])}`;
  }
  throw new Error(`unknown expression node ${op}`);
}

function align(lines) {
  const width = Math.max(...lines.map(([code]) => code.length));
  return lines.map(([code, comment]) => (comment ? `${code.padEnd(width)}  ${comment}` : code));
}

const bitSpan = (first, last) => (first === last ? `bit ${first}` : `bits ${first}..${last}`);
const segmentComment = s => {
  const high = s.shift + s.width - 1, low = s.shift;
  return high === low ? `b${s.byte}[${high}]` : `b${s.byte}[${high}..${low}]`;
};

/** GLSL text of the decoder of a layout (see glsl_decoders.generate_decoder; same code lines). */
export function generateDecoder(layout, variant, { suffix = '', attribute = 'q', count = null } = {}) {
  if (!VARIANTS.includes(variant)) throw new Error(`variant must be float or int, got ${variant}`);
  const limit = variant === 'float' ? 24 : 32;
  if (Math.max(...layout.bits) > limit) throw new Error(`the ${variant} variant extracts fields of at most ${limit} bits`);
  const segments = fieldSegments(layout.bits);
  const offsets = [];
  layout.bits.reduce((at, b) => { offsets.push(at); return at + b; }, 0);
  // suffix: an RGB stream's functions and uniforms (shprt_decode_R, shprt_bias_R, ...), without the
  // header, the include guard and shprt_irradiance (generateRgbDecoder wraps the streams).
  const part = suffix !== '';
  const a = count === null ? layoutAttributes(layout) : count, n = layout.bits.length, bytes = layoutBytes(layout);
  const [scalar, vector] = variant === 'float' ? ['float', 'vec4'] : ['uint', 'uvec4'];
  const params = Array.from({ length: a }, (_, j) => `in highp ${vector} ${attribute}${j}`).join(', ');
  const args = Array.from({ length: a }, (_, j) => `${attribute}${j}`).join(', ');
  const lo = levelOffsets(layout), levels = levelCount(layout), arithmetic = !layout.table.every(Boolean);

  const header = [
    `// shprt PRT transfer decoder for method ${layout.name}, ${variant} variant,`,
    '// generated in the browser by viewer/shprt.js (a port of shprt_addon/core/codec/glsl_decoders.py:',
    '// the same code for the same layout; docs/FORMAT.md, section "GLSL decoders").',
    `// Fields: ${layout.bits.map((b, k) => `p${k} ${b} bits ${UNIFORM_KINDS.includes(layout.kinds[k]) ? 'uniform' : layout.kinds[k]}`).join(', ')};`,
    `// ${bytes} bytes in ${a === 1 ? "_SHPRT_Q0" : `_SHPRT_Q0.._SHPRT_Q${a - 1}`}.`,
  ];
  if (levels) header.push(`// shprt_levels offsets: ${lo.map((o, k) => (o === null ? null : `p${k} at ${o}`)).filter(Boolean).join(', ')}.`);
  if (n < COEFFICIENTS) header.push(`// Coefficients ${n}..${COEFFICIENTS - 1} are not stored (fewer bands): they decode to 0.`);

  let body = part ? [''] : ['', '#ifndef SHPRT_DECODER', '#define SHPRT_DECODER 1', `#define SHPRT_VARIANT_${variant.toUpperCase()} 1`,
    `#define SHPRT_ATTRIBUTES ${a}`, `#define SHPRT_BYTES ${bytes}`, ''];
  if (arithmetic) body.push(`uniform highp float shprt_bias${suffix}[9];`, `uniform highp float shprt_step${suffix}[9];`);
  if (levels) body.push(`#define SHPRT_LEVEL_COUNT${suffix} ${levels}`, `uniform highp float shprt_levels${suffix}[SHPRT_LEVEL_COUNT${suffix}];`);
  body.push('', `// The codes p_k of one vertex (${variant === 'float' ? 'integer-valued floats' : 'uints'} 0 .. 2^bits - 1).`,
    `void shprt_fields${suffix}(${params}, out highp ${scalar} p[9])`, '{');
  let lines = [];
  for (let k = 0; k < n; k++) {
    const bits = layout.bits[k];
    const where = bits === 0 ? '0 bits: nothing stored, code 0'
      : `stream ${bitSpan(offsets[k], offsets[k] + bits - 1)} (${bits} bits) = ` + segments[k].map(segmentComment).join(' : ');
    lines.push([`    p[${k}] = ${toGlsl(fieldExpression(segments[k], variant), variant, attribute)};`, `// ${where}`]);
  }
  for (let k = n; k < COEFFICIENTS; k++) lines.push([`    p[${k}] = ${variant === 'float' ? '0.0' : '0u'};`, '// not stored']);
  body = body.concat(align(lines), ['}', '',
    '// The transfer coefficients t_k = levels[k][p_k] (docs/INTERFACE.md), layout as SHPRT_T0..T2:',
    '// (t0, t1, t2), (t3, t4, t5), (t6, t7, t8).',
    `void shprt_decode${suffix}(${params}, out highp float t[9])`, '{',
    `    highp ${scalar} p[9];`, `    shprt_fields${suffix}(${args}, p);`]);
  lines = [];
  for (let k = 0; k < COEFFICIENTS; k++) {
    const asFloat = variant === 'float' ? `p[${k}]` : `float(p[${k}])`;
    if (k >= n) lines.push([`    t[${k}] = 0.0;`, '// not stored']);
    else if (lo[k] === null) lines.push([`    t[${k}] = shprt_bias${suffix}[${k}] + shprt_step${suffix}[${k}] * ${asFloat};`, '// uniform: level p = bias + step * p']);
    else lines.push([`    t[${k}] = shprt_levels${suffix}[${lo[k]} + int(p[${k}])];`, `// ${layout.kinds[k]}: table levels[${k}] at ${lo[k]}`]);
  }
  if (part) return body.concat(align(lines), ['}', '']).join('\n');
  body = body.concat(align(lines), ['}', '',
    '// Irradiance E = sum_k L_k t_k for light coefficients L (docs/INTERFACE.md; E / pi is',
    "// Cycles' diffuse direct bake), clamped at 0 per channel: a ringing light can make",
    "// a shadowed point's sum negative, and a negative channel is no colour.",
    'vec3 shprt_irradiance(in vec3 L[9], in highp float t[9])', '{',
    '    return max(L[0] * t[0] + L[1] * t[1] + L[2] * t[2]',
    '             + L[3] * t[3] + L[4] * t[4] + L[5] * t[5]',
    '             + L[6] * t[6] + L[7] * t[7] + L[8] * t[8], vec3(0.0));', '}', '',
    '#endif // SHPRT_DECODER', '']);
  return header.concat(body).join('\n');
}

// ------------------------------------------------------------------ choosing a decoder

const shippedCache = new Map();

/** The text of a shipped decoder (fetched once), e.g. shprt_M2_float.glsl. */
export function fetchShipped(method, variant, fetchText = defaultFetchText) {
  const url = new URL(`shprt_${method}_${variant}.glsl`, SHADER_DIR).href;
  if (!shippedCache.has(url)) shippedCache.set(url, fetchText(url));
  return shippedCache.get(url);
}

async function defaultFetchText(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  return response.text();
}

/**
 * The decoder of a mesh: {source: 'shipped' | 'generated', file, text, layout, uniforms, notice}.
 * A fixed method (M1-M4) uses the add-on's shipped file when it decodes the mesh's extras
 * (same bits; uniform fields whose levels are bias + step * i); anything else (auto codecs,
 * fewer bands, a shipped file that cannot be fetched) gets text generated from the extras.
 */
export async function decoderFor(extras, variant, fetchText) {
  let notice = '';
  if (METHOD_BITS[extras.method]) {
    const file = `shprt_${extras.method}_${variant}.glsl`;
    try {
      const text = await fetchShipped(extras.method, variant, fetchText);
      const layout = parseShippedLayout(text, extras.method);
      const mismatch = layoutMismatch(layout, extras);
      if (!mismatch) return { source: 'shipped', file, text, layout, uniforms: uniformValues(layout, extras), notice };
      // Fewer bands keep the method's first fields (compression.py): the shipped files decode all
      // 9, so such a mesh gets a generated decoder, as expected; anything else is worth a notice.
      const prefix = extras.bits.length < layout.bits.length && extras.bits.every((b, k) => b === layout.bits[k]);
      if (!prefix || layoutMismatch({ ...layout, bits: layout.bits.slice(0, extras.bits.length),
        table: layout.table.slice(0, extras.bits.length) }, extras)) {
        notice = `the shipped ${file} does not fit this mesh (${mismatch}); using a generated decoder`;
      }
    } catch (error) {
      notice = `could not load the shipped decoder ${file} from ${SHADER_DIR.href} (${error.message}); ` +
        'using a generated one: serve the repository root (see viewer/README)';
    }
  }
  const layout = layoutFromExtras(extras);
  const mismatch = layoutMismatch(layout, extras);
  if (mismatch) throw new Error(mismatch);
  return { source: 'generated', file: null, text: generateDecoder(layout, variant), layout,
    uniforms: uniformValues(layout, extras), notice };
}

// ------------------------------------------------------------------ RGB codes (interreflections)

/**
 * The decoder of a mesh's RGB codes (extras.shprt.rgb_codes, docs/INTERFACE.md "RGB codes"), generated
 * as shprt_addon/core/codec/glsl_decoders.py's generate_rgb_decoder does: each stream (R, G, B, or M
 * for 48+565) decoded by its own codec's functions (shprt_decode_R, uniforms shprt_bias_R ...), 48+565's
 * colour fields (5, 6, 5 bits after the mean's) as mid-rise scales, shprt_decode_rgb and
 * shprt_irradiance_rgb. Returns {text, streams: [{stream, layout, attributes}], uniforms, levels}.
 */
export function rgbDecoderFor(rgbCodes, variant) {
  if (!rgbCodes || typeof rgbCodes.streams !== 'object') throw new Error('extras.shprt.rgb_codes has no streams');
  const [, vector] = variant === 'float' ? ['float', 'vec4'] : ['uint', 'uvec4'];
  const streams = [], uniforms = {};
  let text = [`// shprt RGB transfer decoder (${rgbCodes.rgb_codec}), ${variant} variant, generated in the browser by`,
    '// viewer/shprt.js (as shprt_addon/core/codec/glsl_decoders.py generate_rgb_decoder).', '',
    '#ifndef SHPRT_RGB_DECODER', '#define SHPRT_RGB_DECODER 1'].join('\n');
  let levels = 0;
  for (const [stream, codec] of Object.entries(rgbCodes.streams)) {
    const kinds = codec.quantizers.map(kind => (UNIFORM_KINDS.includes(kind) ? kind : 'lloyd-max'));
    const layout = makeLayout(`${rgbCodes.rgb_codec} ${stream}`, codec.bits.map(Number), kinds);
    const attributes = Math.ceil(Number(codec.bytes) / 4);
    streams.push({ stream, layout, attributes });
    text += '\n' + generateDecoder(layout, variant, { suffix: `_${stream}`, attribute: `q${stream}`, count: attributes });
    const bias = new Array(COEFFICIENTS).fill(0), step = new Array(COEFFICIENTS).fill(0), table = [];
    layout.bits.forEach((_, k) => {
      if (layout.table[k]) table.push(...codec.levels[k].map(Number));
      else { bias[k] = Number(codec.bias[k]); step[k] = Number(codec.step[k]); }
    });
    uniforms[`shprt_bias_${stream}`] = bias;
    uniforms[`shprt_step_${stream}`] = step;
    if (table.length) uniforms[`shprt_levels_${stream}`] = table;
    levels += table.length;
  }
  const colour = rgbCodes.colour;
  if (colour) {
    const bits = rgbCodes.streams.M.stream_bits.map(Number);
    const pieces = fieldSegments(bits).slice(bits.length - 3);
    const count = streams[0].attributes;
    const params = Array.from({ length: count }, (_, j) => `in highp ${vector} qM${j}`).join(', ');
    const lines = pieces.map((segments, c) => {
      const code = toGlsl(fieldExpression(segments, variant), variant, 'qM');
      return `    s.${'rgb'[c]} = shprt_colour_bias[${c}] + shprt_colour_step[${c}] * ${variant === 'float' ? `(${code})` : `float(${code})`};`;
    });
    text += ['', 'uniform highp float shprt_colour_bias[3];', 'uniform highp float shprt_colour_step[3];',
      `vec3 shprt_colour_M(${params})`, '{', '    highp vec3 s;', ...lines, '    return s;', '}'].join('\n');
    uniforms.shprt_colour_bias = colour.bias.map(Number);
    uniforms.shprt_colour_step = colour.step.map(Number);
  }
  const params = streams.map(({ stream, attributes }) =>
    Array.from({ length: attributes }, (_, j) => `in highp ${vector} q${stream}${j}`).join(', ')).join(', ');
  const argsOf = ({ stream, attributes }) => Array.from({ length: attributes }, (_, j) => `q${stream}${j}`).join(', ');
  const body = ['', `void shprt_decode_rgb(${params}, out highp float tr[9], out highp float tg[9], out highp float tb[9])`, '{'];
  if (colour) {
    body.push('    highp float t[9];', `    shprt_decode_M(${argsOf(streams[0])}, t);`,
      `    highp vec3 s = shprt_colour_M(${argsOf(streams[0])});`,
      '    for (int k = 0; k < 9; k++) { tr[k] = t[k] * s.r; tg[k] = t[k] * s.g; tb[k] = t[k] * s.b; }');
  } else {
    const outs = { R: 'tr', G: 'tg', B: 'tb' };
    for (const s of streams) body.push(`    shprt_decode_${s.stream}(${argsOf(s)}, ${outs[s.stream]});`);
  }
  body.push('}', '', '// E_c = sum_k L_k,c t_k,c, clamped at 0 per channel',
    'vec3 shprt_irradiance_rgb(in vec3 L[9], in highp float tr[9], in highp float tg[9], in highp float tb[9])', '{',
    '    highp vec3 e = vec3(0.0);', '    for (int k = 0; k < 9; k++) e += L[k] * vec3(tr[k], tg[k], tb[k]);',
    '    return max(e, vec3(0.0));', '}', '', '#endif // SHPRT_RGB_DECODER', '');
  text += body.join('\n');
  return { text, streams, uniforms, levels };
}

/**
 * An RGB decoder's text with every stream's level table read from one R32F texture instead of the
 * uniform arrays shprt_levels_X (as levelsInTexture does for the direct codes): the tables are
 * concatenated in stream order, stream X's at offsets[X]; 'shprt_levels_X[O + int(p[k])]' becomes
 * shprt_rgb_level(offsets[X] + O + int(p[k])), a texelFetch of the same float32 values.
 * Returns {text, data (the concatenated tables)}.
 */
export function rgbLevelsInTexture(decoder) {
  let text = decoder.text, at = 0;
  const data = [];
  for (const { stream } of decoder.streams) {
    const table = decoder.uniforms[`shprt_levels_${stream}`];
    if (!table) continue;
    const declaration = `uniform highp float shprt_levels_${stream}[SHPRT_LEVEL_COUNT_${stream}];`;
    if (!text.includes(declaration)) throw new Error(`the RGB decoder has no shprt_levels_${stream} table`);
    const offset = at;
    text = text.replace(declaration, '').replace(new RegExp(`shprt_levels_${stream}\\[(\\d+) \\+ int\\(p\\[(\\d+)\\]\\)\\]`, 'g'),
      (_, o, k) => `shprt_rgb_level(${offset + Number(o)} + int(p[${k}]))`);
    data.push(...table);
    at += table.length;
  }
  const lookup = [
    '// The RGB codes\' level tables in an R32F texture (viewer/shprt.js rgbLevelsInTexture): level i at',
    `// texel (i % ${LEVEL_TEXTURE_WIDTH}, i / ${LEVEL_TEXTURE_WIDTH}).`,
    'uniform highp sampler2D shprt_rgb_levels_texture;',
    'highp float shprt_rgb_level(in int i)', '{',
    `    return texelFetch(shprt_rgb_levels_texture, ivec2(i % ${LEVEL_TEXTURE_WIDTH}, i / ${LEVEL_TEXTURE_WIDTH}), 0).r;`, '}', ''].join('\n');
  text = text.replace('#define SHPRT_RGB_DECODER 1', `#define SHPRT_RGB_DECODER 1\n${lookup}`);
  return { text, data };
}

// ------------------------------------------------------------------ level tables in a texture

/** Width of the R32F texture that holds a decoder's level table when it is too big for uniforms. */
export const LEVEL_TEXTURE_WIDTH = 1024;
/** Uniform vectors the viewer's vertex shader needs besides shprt_levels (matrices, light, bias, step...). */
export const OTHER_UNIFORM_VECTORS = 4 + 4 + 9 + 1 + 1 + 9 + 9;

/**
 * A decoder's text with its level table read from a texture instead of the uniform array
 * shprt_levels (each array element takes one uniform vector on most GPUs: an auto codec's
 * tables, up to a few thousand levels, exceed WebGL's guaranteed 256 and many GPUs' 1024).
 * The lookups 'shprt_levels[OFFSET + int(p[k])]' become shprt_level(OFFSET + int(p[k])), a
 * texelFetch of the same float32 values: the decode is unchanged.
 */
export function levelsInTexture(text) {
  const declaration = 'uniform highp float shprt_levels[SHPRT_LEVEL_COUNT];';
  if (!text.includes(declaration)) throw new Error('the decoder has no shprt_levels table');
  return text.replace(declaration, [
    '// shprt_levels in an R32F texture (viewer/shprt.js levelsInTexture): level i at texel',
    `// (i % ${LEVEL_TEXTURE_WIDTH}, i / ${LEVEL_TEXTURE_WIDTH}).`,
    'uniform highp sampler2D shprt_levels_texture;',
    'highp float shprt_level(in int i)',
    '{',
    `    return texelFetch(shprt_levels_texture, ivec2(i % ${LEVEL_TEXTURE_WIDTH}, i / ${LEVEL_TEXTURE_WIDTH}), 0).r;`,
    '}',
  ].join('\n')).replace(/shprt_levels\[(\d+) \+ int\(p\[(\d+)\]\)\]/g, 'shprt_level($1 + int(p[$2]))');
}

// ------------------------------------------------------------------ the viewer's shaders

export const MODES = { decoded: 0, float: 1, difference: 2, ao: 3 };
export const DIFFERENCE_GAIN = 10.0;
export const ALBEDO = 0.8;

/**
 * Vertex shader (GLSL ES 3.00 without its #version line, which three.js adds) of a PRT mesh.
 * have: {t: number of _SHPRT_T attributes, color: COLOR_0 present}; decoder: decoderFor's result
 * or null (float transfer only). probe: write E / pi of vertex gl_VertexID to pixel
 * (gl_VertexID % width, gl_VertexID / width) of a float target instead of drawing the mesh.
 */
export function vertexShader({ decoder, variant, have, probe = false, rgbDecoder = null, maxAttributes = 16 }) {
  // RGB transfer (have.rgb: _SHPRT_TR*/TG*/TB* float; rgbDecoder: the RGB codes' decoder) shades each
  // channel with its own transfer, E_c = sum_k L_k,c T_k,c; the direct (grey) codes are then not used,
  // and with RGB codes the direct float transfer neither (WebGL2 guarantees 16 vertex attributes:
  // position, 9 RGB float, up to 6 codes): the AO mode then shows COLOR_0 if it still fits, else
  // the channels' mean T_0 / 0.886227 (the total's, bounces included).
  if (rgbDecoder) decoder = null;
  const rgbCodeInputs = rgbDecoder ? rgbDecoder.streams.reduce((n, s) => n + s.attributes, 0) : 0;
  const directT = rgbDecoder ? 0 : have.t;
  const useColor = have.color && 1 + directT + (have.rgb ? 3 * have.t : 0) + rgbCodeInputs + 1 <= maxAttributes;
  have = { ...have, color: useColor };
  const q = decoder ? layoutAttributes(decoder.layout) : 0;
  const qType = variant === 'int' ? 'uvec4' : 'vec4';
  const out = ['precision highp float;', 'precision highp int;', ''];
  if (decoder) out.push('// ---- decoder: ' + (decoder.file ? `shprt_addon/shaders/${decoder.file}` : 'generated from the extras'),
    decoder.text, '// ---- end of decoder', '');
  if (rgbDecoder) out.push('// ---- RGB decoder', rgbDecoder.text, '// ---- end of RGB decoder', '');
  out.push('in vec3 position;');
  for (let j = 0; j < directT; j++) out.push(`in vec3 shprt_t${j};`);
  for (let j = 0; j < q; j++) out.push(`in ${qType} shprt_q${j};`);
  if (have.rgb) for (const c of ['r', 'g', 'b']) for (let j = 0; j < have.t; j++) out.push(`in vec3 shprt_t${c}${j};`);
  const rgbInputs = [];
  for (const { stream, attributes } of rgbDecoder ? rgbDecoder.streams : []) {
    for (let j = 0; j < attributes; j++) { out.push(`in ${qType} shprt_q${stream}${j};`); rgbInputs.push(`shprt_q${stream}${j}`); }
  }
  if (have.color) out.push('in vec4 color;');
  out.push('uniform mat4 modelViewMatrix;', 'uniform mat4 projectionMatrix;', 'uniform vec3 shprt_light[9];',
    'uniform int shprt_mode;', 'uniform vec2 shprt_probe_size;');
  out.push(probe ? 'flat out vec3 v_radiance;' : 'out vec3 v_radiance;', '',
    '// sum_k L_k t_k without the decoder (float transfer only)',
    'vec3 shprt_sum(in vec3 L[9], in highp float t[9])', '{', '    vec3 e = vec3(0.0);',
    '    for (int k = 0; k < 9; k++) e += L[k] * t[k];', '    return e;', '}', '',
    'void main()', '{', '    highp float tf[9];');
  for (let k = 0; k < COEFFICIENTS; k++) {
    const j = Math.floor(k / 3);
    const c = COMPONENTS[k % 3];
    const value = j >= have.t ? '0.0' : directT ? `shprt_t${j}.${c}` : `(shprt_tr${j}.${c} + shprt_tg${j}.${c} + shprt_tb${j}.${c}) / 3.0`;
    out.push(`    tf[${k}] = ${value};`);
  }
  out.push('    vec3 e_float = max(shprt_sum(shprt_light, tf), vec3(0.0));   // as shprt_irradiance: no negative colour');
  if (have.rgb) {
    out.push('    // RGB transfer: each channel its own coefficients', '    vec3 e_rgb = vec3(0.0);');
    for (let k = 0; k < COEFFICIENTS; k++) {
      const j = Math.floor(k / 3), comp = COMPONENTS[k % 3];
      if (j < have.t) out.push(`    e_rgb += shprt_light[${k}] * vec3(shprt_tr${j}.${comp}, shprt_tg${j}.${comp}, shprt_tb${j}.${comp});`);
    }
    out.push('    e_float = max(e_rgb, vec3(0.0));');
  }
  if (rgbDecoder) {
    out.push('    highp float tdr[9];', '    highp float tdg[9];', '    highp float tdb[9];',
      `    shprt_decode_rgb(${rgbInputs.join(', ')}, tdr, tdg, tdb);`,
      '    vec3 e_decoded = shprt_irradiance_rgb(shprt_light, tdr, tdg, tdb);');
  } else if (have.rgb) {
    out.push('    vec3 e_decoded = e_float;   // RGB transfer without RGB codes: the float is what there is');
  } else if (decoder) {
    out.push('    highp float td[9];',
      `    shprt_decode(${Array.from({ length: q }, (_, j) => `shprt_q${j}`).join(', ')}, td);`,
      '    vec3 e_decoded = shprt_irradiance(shprt_light, td);');
  } else out.push('    vec3 e_decoded = e_float;');
  const pi = '3.14159265358979';
  out.push(`    vec3 shaded = (shprt_mode == 1 ? e_float : e_decoded) / ${pi};`,
    `    if (shprt_mode == 2) shaded = abs(e_decoded - e_float) / ${pi} * ${DIFFERENCE_GAIN.toFixed(1)};`,
    `    if (shprt_mode == 3) shaded = ${have.color ? 'color.rgb' : 'tf[0] / 0.886227 * vec3(1.0)'};`);
  if (probe) {
    out.push('    // E / pi (not times the albedo) of this vertex, to one pixel of the float target',
      '    v_radiance = shaded;',
      '    float w = shprt_probe_size.x;',
      '    vec2 pixel = vec2(mod(float(gl_VertexID), w), floor(float(gl_VertexID) / w)) + 0.5;',
      '    gl_Position = vec4(pixel / shprt_probe_size * 2.0 - 1.0, 0.0, 1.0);',
      '    gl_PointSize = 1.0;');
  } else {
    out.push(`    v_radiance = shprt_mode == 3 ? shaded : shaded * ${ALBEDO.toFixed(1)};   // E / pi times the grey albedo`,
      '    gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);');
  }
  out.push('}', '');
  return out.join('\n');
}

/** Fragment shader: linear radiance, clamped and sRGB-encoded for the canvas; raw for a probe. */
export function fragmentShader({ probe = false } = {}) {
  if (probe) {
    return ['precision highp float;', 'flat in vec3 v_radiance;', 'out highp vec4 fragColor;',
      'void main() { fragColor = vec4(v_radiance, 1.0); }', ''].join('\n');
  }
  return ['precision highp float;', 'in vec3 v_radiance;', 'out highp vec4 fragColor;',
    '// the sRGB transfer function (what Blender\'s "Standard" view applies)',
    'vec3 srgb(vec3 c)', '{', '    c = clamp(c, 0.0, 1.0);',
    '    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));', '}',
    'void main() { fragColor = vec4(srgb(v_radiance), 1.0); }', ''].join('\n');
}

/**
 * Vertex shader of a texel-mapped mesh: passes the UV map (TEXCOORD_n, three.js name uvName) on
 * to the fragment stage, which decodes. probe: the mesh drawn in UV space instead (glTF (u, v)
 * to clip (2u - 1, 2v - 1)), so that pixel (i, j) of a W x H target samples u = (i + 0.5) / W,
 * v = (j + 0.5) / H.
 */
export function texelVertexShader({ uvName = 'uv', probe = false } = {}) {
  return ['precision highp float;', 'precision highp int;', '', 'in vec3 position;', `in vec2 ${uvName};`,
    'uniform mat4 modelViewMatrix;', 'uniform mat4 projectionMatrix;', 'out vec2 v_uv;', '',
    'void main()', '{', `    v_uv = ${uvName};`,
    probe ? `    gl_Position = vec4(${uvName} * 2.0 - 1.0, 0.0, 1.0);`
      : '    gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);', '}', ''].join('\n');
}

/**
 * Fragment shader of a texel-mapped mesh: the same decoder text as the vertex path (its
 * shprt_fields / shprt_decode, unchanged), fed with texel codes instead of vertex attributes.
 * Each map j is an RGBA8UI texture (usampler2D shprt_map_j, NEAREST) of bytes 4j .. 4j + 3; the
 * texel at the fragment's UV is fetched (texelFetch: no filtering, codes do not filter) and
 * its bytes go to the decoder as q_j (vec4 of 0..255, or uvec4 for the int variant).
 * Modes: decoded and float both show the decode (the file has no float transfer for texels),
 * difference is 0, ao is t_0 / 0.886227. probe: raw E / pi (not times the albedo, no sRGB).
 */
export function texelFragmentShader({ decoder, variant, probe = false, rgbDecoder = null }) {
  const q = layoutAttributes(decoder.layout);
  const qType = variant === 'int' ? 'uvec4' : 'vec4';
  const out = ['precision highp float;', 'precision highp int;', 'precision highp usampler2D;', '',
    '// ---- decoder: ' + (decoder.file ? `shprt_addon/shaders/${decoder.file}` : 'generated from the extras'),
    decoder.text, '// ---- end of decoder', ''];
  // A bake with bounces: its RGB codes (extras.shprt.rgb_codes) in their own maps, one set per stream.
  if (rgbDecoder) out.push('// ---- RGB decoder', rgbDecoder.text, '// ---- end of RGB decoder', '');
  for (let j = 0; j < q; j++) out.push(`uniform highp usampler2D shprt_map${j};`);
  if (rgbDecoder) {
    for (const { stream, attributes } of rgbDecoder.streams) {
      for (let j = 0; j < attributes; j++) out.push(`uniform highp usampler2D shprt_rgb_map_${stream}${j};`);
    }
  }
  out.push('uniform vec3 shprt_light[9];', 'uniform int shprt_mode;', 'in vec2 v_uv;', 'out highp vec4 fragColor;', '',
    '// the sRGB transfer function (what Blender\'s "Standard" view applies)',
    'vec3 srgb(vec3 c)', '{', '    c = clamp(c, 0.0, 1.0);',
    '    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));', '}', '',
    'void main()', '{',
    '    // glTF texture coordinates: u right, v down from row 0 (the PNG\'s top row, data row 0 here)',
    '    ivec2 size = textureSize(shprt_map0, 0);',
    '    ivec2 texel = clamp(ivec2(floor(v_uv * vec2(size))), ivec2(0), size - 1);');
  for (let j = 0; j < q; j++) out.push(`    ${qType} q${j} = ${qType}(texelFetch(shprt_map${j}, texel, 0));`);
  const pi = '3.14159265358979';
  out.push('    highp float t[9];', `    shprt_decode(${Array.from({ length: q }, (_, j) => `q${j}`).join(', ')}, t);`,
    `    vec3 shaded = shprt_irradiance(shprt_light, t) / ${pi};`);
  if (rgbDecoder) {
    const args = [];
    for (const { stream, attributes } of rgbDecoder.streams) {
      for (let j = 0; j < attributes; j++) {
        out.push(`    ${qType} q${stream}${j} = ${qType}(texelFetch(shprt_rgb_map_${stream}${j}, texel, 0));`);
        args.push(`q${stream}${j}`);
      }
    }
    out.push('    // each colour channel its own total transfer (direct + bounces): E_c = sum_k L_k,c t_k,c',
      '    highp float tr[9], tg[9], tb[9];', `    shprt_decode_rgb(${args.join(', ')}, tr, tg, tb);`,
      `    shaded = shprt_irradiance_rgb(shprt_light, tr, tg, tb) / ${pi};`);
  }
  out.push('    if (shprt_mode == 2) shaded = vec3(0.0);',
    '    if (shprt_mode == 3) shaded = t[0] / 0.886227 * vec3(1.0);',
    probe ? '    fragColor = vec4(shaded, 1.0);'
      : `    fragColor = vec4(srgb(shprt_mode == 3 ? shaded : shaded * ${ALBEDO.toFixed(1)}), 1.0);`, '}', '');
  return out.join('\n');
}
