// The three.js side of the viewer: load a glb, give every mesh with shprt data a
// RawShaderMaterial built from the add-on's GLSL decoders (viewer/shprt.js), leave the
// others with their own material under plain lights, and collect notices for the page.
// viewer/main.js (the page) and tests/blender/web/probe.html (the tests' per-vertex
// read-back) share this module, so the tests check the shaders the viewer draws with.

import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import * as S from './shprt.js';

/** A glTF from a URL or an ArrayBuffer (a local file). */
export function loadGltf(source, path = '') {
  const loader = new GLTFLoader();
  if (source instanceof ArrayBuffer) {
    return new Promise((resolve, reject) => loader.parse(source, path, resolve, reject));
  }
  return loader.loadAsync(source);
}

/** The uniform objects every PRT material shares: the light (9 x vec3) and the mode. */
export function sharedUniforms() {
  return {
    shprt_light: { value: Array.from({ length: S.COEFFICIENTS }, () => new THREE.Vector3()) },
    shprt_mode: { value: S.MODES.decoded },
    shprt_probe_size: { value: new THREE.Vector2(1, 1) },
  };
}

/** Set the shared light uniform from 9 rows of [r, g, b]. */
export function setLight(shared, rows) {
  rows.forEach((row, k) => shared.shprt_light.value[k].set(row[0], row[1], row[2]));
}

/** Each mesh with its own light (extras.shprt_light): its uniform from light(own) (9 rows). */
export function setMeshLights(info, light) {
  for (const m of info.meshes) {
    if (m.lightUniform) light(m.ownLight).forEach((row, k) => m.lightUniform.value[k].set(row[0], row[1], row[2]));
  }
}

function plainAttribute(attribute) {
  // An interleaved accessor is copied out (clone() of an InterleavedBufferAttribute does that).
  return attribute.isInterleavedBufferAttribute ? attribute.clone() : attribute;
}

/**
 * Everything shprt-specific about a loaded glTF: {meshes, light, lightBands, notices, hasPrt}.
 * meshes: one entry per three.js Mesh: {object, name, extras, problem, originalMaterial,
 * geometry attributes found}. Nothing is drawn or compiled here; see buildMaterials.
 */
export function inspect(gltf, lightOverride = null) {
  const json = gltf.parser.json;
  const notices = [];
  const meshes = [];
  gltf.scene.updateMatrixWorld(true);
  gltf.scene.traverse(object => {
    if (!object.isMesh) return;
    const association = gltf.parser.associations.get(object) || {};
    const meshDef = json.meshes && json.meshes[association.meshes];
    const name = (meshDef && meshDef.name) || object.name || `mesh ${association.meshes}`;
    const extras = meshDef && meshDef.extras ? meshDef.extras.shprt : undefined;
    const geometry = object.geometry;
    let problem = S.extrasProblem(extras);
    const t = [0, 1, 2].filter(j => geometry.getAttribute(`_shprt_t${j}`));
    const q = [0, 1, 2].filter(j => geometry.getAttribute(`_shprt_q${j}`));
    const texels = !problem && extras.target === 'texels';
    if (texels) {
      const uvName = S.uvAttributeName(extras.maps.texcoord);
      if (!geometry.getAttribute(uvName)) problem = `its texel maps are on TEXCOORD_${extras.maps.texcoord}, which the primitive lacks`;
      else if (extras.bands > 3) notices.push(`mesh '${name}': ${extras.bands} bands; shaded with the first 3`);
    } else if (!problem) {
      const needT = Math.ceil(Math.min(extras.bands * extras.bands, S.COEFFICIENTS) / 3);
      if (t.length < needT) problem = `extras.shprt is there but the primitive lacks _SHPRT_T0.._SHPRT_T${needT - 1}`;
      if (!problem && extras.method !== 'float') {
        const needQ = Math.ceil(S.byteCount(extras.bits) / 4);
        if (q.length < needQ) problem = `method ${extras.method} needs _SHPRT_Q0.._SHPRT_Q${needQ - 1}; the primitive has ${q.length}`;
      }
      if (!problem && extras.bands > 3) notices.push(`mesh '${name}': ${extras.bands} bands; shaded with the first 3`);
    }
    // A mesh baked with its own light centre carries its own light (not with a ?light= override).
    const own = lightOverride ? { light: null, sources: [], notices: [] } : S.meshLight(meshDef);
    notices.push(...own.notices);
    // RGB transfer (bounces): _SHPRT_TR*/TG*/TB* as float, laid out as _SHPRT_T*; and its codes.
    const rgb = !problem && !texels && extras.rgb_transfer === true &&
      ['r', 'g', 'b'].every(c => t.every(j => geometry.getAttribute(`_shprt_t${c}${j}`)));
    if (!problem && !texels && extras.rgb_transfer === true && !rgb) {
      notices.push(`mesh '${name}': extras.shprt says RGB transfer but the primitive lacks _SHPRT_TR*/TG*/TB*; shaded grey`);
    }
    let rgbCodes = null;
    if (rgb && extras.rgb_codes && extras.rgb_codes.streams) {
      const missing = Object.entries(extras.rgb_codes.streams).flatMap(([stream, codec]) =>
        Array.from({ length: Math.ceil(Number(codec.bytes) / 4) }, (_, j) => `_shprt_q${stream.toLowerCase()}${j}`))
        .filter(n => !geometry.getAttribute(n));
      if (missing.length) notices.push(`mesh '${name}': its RGB codes lack ${missing.join(', ')}; decoded mode shows the float RGB transfer`);
      else rgbCodes = extras.rgb_codes;
    }
    meshes.push({ object, name, extras, problem, texels, t: t.length, q: q.length, color: !!geometry.getAttribute('color'),
      rgb, rgbCodes, originalMaterial: object.material, decoder: null, rgbDecoder: null, material: null,
      ownLight: own.light ? own : null,
      lightUniform: own.light ? { value: Array.from({ length: S.COEFFICIENTS }, () => new THREE.Vector3()) } : null });
  });
  const fromFile = S.sceneLight(json);
  let light = fromFile.light, lightBands = fromFile.bands;
  if (lightOverride) { light = lightOverride.light; lightBands = lightOverride.bands; }
  const usable = meshes.filter(m => !m.problem);
  const withData = meshes.filter(m => m.extras !== undefined);
  if (!withData.length) {
    notices.push('This file has no shprt PRT data (no meshes[i].extras.shprt): it is shown with plain lighting, ' +
      'without baked shadows. Export it from Blender with the shprt add-on (bake --gltf).');
  } else {
    for (const m of meshes.filter(m => m.extras !== undefined && m.problem)) {
      notices.push(`mesh '${m.name}' is shown with plain lighting: ${m.problem}`);
    }
  }
  if (usable.length && !light) {
    notices.push(`${fromFile.notice}: lit by a uniform white sky instead (its shading is the ambient occlusion)`);
    // Radiance 1 from every direction: L_0 = integral of Y_0 = sqrt(4 pi), E / pi = T_0 / 0.886227 = AO.
    light = S.lightRows([[1, 1, 1].map(c => c * Math.sqrt(4 * Math.PI))], 'default').light;
    lightBands = 1;
  } else if (usable.length && fromFile.notice && !lightOverride) {
    notices.push(fromFile.notice);
  }
  return { meshes, light, lightBands, notices, hasPrt: usable.length > 0, json, parser: gltf.parser };
}

/** The bytes of glTF image i: its bufferView, or its uri (a data URI, or relative to the file). */
async function imageBytes(parser, index) {
  const image = parser.json.images[index];
  if (image.bufferView !== undefined) return new Uint8Array(await parser.getDependency('bufferView', image.bufferView));
  if (image.uri === undefined) throw new Error(`images[${index}] has neither bufferView nor uri`);
  const response = await fetch(new URL(image.uri, new URL(parser.options.path || '', window.location.href)));
  if (!response.ok) throw new Error(`images[${index}]: HTTP ${response.status}`);
  return new Uint8Array(await response.arrayBuffer());
}

/**
 * The code maps of a texel-baked mesh as RGBA8UI textures (exact bytes, NEAREST, no mipmaps),
 * one per extras.shprt.maps.textures entry. PNG row 0 (glTF's v = 0) is data row 0, so texel
 * (floor(u W), floor(v H)) is fetched at glTF texture coordinate (u, v).
 */
export async function loadCodeMaps(parser, extras, indices = extras.maps.textures) {
  const maps = extras.maps;
  const textures = [];
  for (const index of indices) {
    const source = (parser.json.textures || [])[index];
    if (!source || source.source === undefined) throw new Error(`textures[${index}] has no image`);
    const png = await S.decodeRgbaPng(await imageBytes(parser, source.source));
    if (png.width !== maps.width || png.height !== maps.height) {
      throw new Error(`textures[${index}] is ${png.width} x ${png.height}, extras.shprt.maps says ${maps.width} x ${maps.height}`);
    }
    const texture = new THREE.DataTexture(png.data, png.width, png.height, THREE.RGBAIntegerFormat, THREE.UnsignedByteType);
    texture.internalFormat = 'RGBA8UI';
    texture.minFilter = texture.magFilter = THREE.NearestFilter;
    texture.wrapS = texture.wrapT = THREE.ClampToEdgeWrapping;
    texture.generateMipmaps = false;
    texture.flipY = false;
    texture.unpackAlignment = 1;
    texture.needsUpdate = true;
    textures.push(texture);
  }
  return textures;
}

/**
 * (Re)build the material of every usable mesh for a decoder variant ('float' or 'int'):
 * fetches the shipped decoders (M1-M4) or generates them (auto), aliases the glTF attributes
 * to the shader's names and sets the per-mesh decoder uniforms. probe: the read-back shader.
 */
export async function buildMaterials(info, shared, { variant = 'float', probe = false, fetchText, levels = 'auto',
  maxVertexUniforms = 1024, maxFragmentUniforms = 1024 } = {}) {
  const notices = [];
  for (const m of info.meshes) {
    if (m.problem) continue;
    if (m.texels) {
      await buildTexelMaterial(m, info, shared, { variant, probe, fetchText, levels, maxFragmentUniforms, notices });
      continue;
    }
    const geometry = m.object.geometry;
    for (let j = 0; j < m.t; j++) geometry.setAttribute(`shprt_t${j}`, plainAttribute(geometry.getAttribute(`_shprt_t${j}`)));
    m.decoder = null;
    if (m.extras.method !== 'float') {
      try {
        m.decoder = await S.decoderFor(m.extras, variant, fetchText);
      } catch (error) {
        m.problem = `its codec cannot be decoded: ${error.message}`;
        notices.push(`mesh '${m.name}' is shown with plain lighting: ${m.problem}`);
        continue;
      }
      if (m.decoder.notice) notices.push(`mesh '${m.name}': ${m.decoder.notice}`);
      const attributes = S.layoutAttributes(m.decoder.layout);
      for (let j = 0; j < attributes; j++) {
        const source = plainAttribute(geometry.getAttribute(`_shprt_q${j}`));
        let bound = source;
        if (variant === 'int') {
          // glVertexAttribIPointer for uvec4 inputs: three.js does it for gpuType IntType.
          m.intQ = m.intQ || [];
          if (!m.intQ[j]) {
            m.intQ[j] = new THREE.BufferAttribute(source.array, source.itemSize, false);
            m.intQ[j].gpuType = THREE.IntType;
          }
          bound = m.intQ[j];
        }
        geometry.setAttribute(`shprt_q${j}`, bound);
      }
    }
    const uniforms = { ...shared, ...decoderUniforms(m, variant, levels, maxVertexUniforms, 'vertex', notices) };
    if (m.lightUniform) uniforms.shprt_light = m.lightUniform;        // the mesh's own light
    Object.assign(uniforms, rgbUniforms(m, geometry, variant, levels, maxVertexUniforms, notices));
    const material = new THREE.RawShaderMaterial({
      glslVersion: THREE.GLSL3,
      vertexShader: S.vertexShader({ decoder: m.decoder, variant, have: { t: m.t, color: m.color, rgb: m.rgb }, probe,
        rgbDecoder: m.rgbDecoder }),
      fragmentShader: S.fragmentShader({ probe }),
      uniforms,
      side: THREE.DoubleSide,
    });
    material.name = `shprt ${m.rgbDecoder ? `RGB ${m.rgbCodes.rgb_codec}` : m.decoder ? m.decoder.layout.name : m.rgb ? 'RGB float' : 'float'} (${variant})`;
    if (m.material) m.material.dispose();
    m.material = material;
    m.object.material = material;
  }
  return notices;
}

/**
 * The RGB transfer's attributes (shprt_tr0.., and the RGB codes' shprt_qR0.. or shprt_qM0..) and the
 * RGB decoder's uniforms of a mesh baked with bounces; sets m.rgbDecoder (null: float RGB only, or
 * none). The level tables go into one R32F texture when they would not fit the vertex stage's
 * uniform vectors, or when levels is 'texture' (S.rgbLevelsInTexture); m.rgbLevelTexture says so.
 */
function rgbUniforms(m, geometry, variant, levels, maxUniforms, notices) {
  m.rgbDecoder = null;
  if (!m.rgb) return {};
  for (const c of ['r', 'g', 'b']) {
    for (let j = 0; j < m.t; j++) geometry.setAttribute(`shprt_t${c}${j}`, plainAttribute(geometry.getAttribute(`_shprt_t${c}${j}`)));
  }
  if (!m.rgbCodes) return {};
  let decoder;
  try {
    decoder = S.rgbDecoderFor(m.rgbCodes, variant);
  } catch (error) {
    notices.push(`mesh '${m.name}': its RGB codes cannot be decoded (${error.message}); decoded mode shows the float RGB transfer`);
    return {};
  }
  m.rgbLevelTexture = false;
  let texture = null;
  const tooMany = decoder.levels + 3 * 18 + 6 + S.OTHER_UNIFORM_VECTORS > maxUniforms;
  if (decoder.levels && (levels === 'texture' || (levels === 'auto' && tooMany))) {
    const moved = S.rgbLevelsInTexture(decoder);
    const width = Math.min(moved.data.length, S.LEVEL_TEXTURE_WIDTH), height = Math.ceil(moved.data.length / S.LEVEL_TEXTURE_WIDTH);
    const data = new Float32Array(width * height);
    data.set(moved.data);
    texture = new THREE.DataTexture(data, width, height, THREE.RedFormat, THREE.FloatType);
    texture.minFilter = texture.magFilter = THREE.NearestFilter;
    texture.generateMipmaps = false;
    texture.needsUpdate = true;
    const uniforms = Object.fromEntries(Object.entries(decoder.uniforms).filter(([name]) => !name.startsWith('shprt_levels_')));
    decoder = { ...decoder, text: moved.text, uniforms };
    m.rgbLevelTexture = true;
  } else if (tooMany) {
    notices.push(`mesh '${m.name}': its RGB codes' ${decoder.levels} levels exceed this GPU's ${maxUniforms} vertex ` +
      'uniform vectors; decoded mode shows the float RGB transfer');
    return {};
  }
  m.rgbInt = m.rgbInt || {};
  for (const { stream, attributes } of decoder.streams) {
    for (let j = 0; j < attributes; j++) {
      const name = `shprt_q${stream}${j}`;
      const source = plainAttribute(geometry.getAttribute(`_shprt_q${stream.toLowerCase()}${j}`));
      let bound = source;
      if (variant === 'int') {
        if (!m.rgbInt[name]) {
          m.rgbInt[name] = new THREE.BufferAttribute(source.array, source.itemSize, false);
          m.rgbInt[name].gpuType = THREE.IntType;
        }
        bound = m.rgbInt[name];
      }
      geometry.setAttribute(name, bound);
    }
  }
  m.rgbDecoder = decoder;
  const uniforms = Object.fromEntries(Object.entries(decoder.uniforms).map(([name, values]) => [name, { value: new Float32Array(values) }]));
  if (texture) uniforms.shprt_rgb_levels_texture = { value: texture };
  return uniforms;
}

/**
 * A mesh's decoder uniforms (bias, step, and the level table in uniforms, or in an R32F texture
 * when it would not fit the stage's maxUniforms vectors or levels is 'texture'); sets
 * m.levelTexture, and swaps m.decoder for the texture-reading text then. No decoder (float
 * transfer): placeholders.
 */
function decoderUniforms(m, variant, levels, maxUniforms, stage, notices) {
  const u = m.decoder ? m.decoder.uniforms : { shprt_bias: [], shprt_step: [], shprt_levels: [] };
  const uniforms = {
    shprt_bias: { value: new Float32Array(u.shprt_bias.length ? u.shprt_bias : new Array(9).fill(0)) },
    shprt_step: { value: new Float32Array(u.shprt_step.length ? u.shprt_step : new Array(9).fill(0)) },
    shprt_levels: { value: new Float32Array(u.shprt_levels.length ? u.shprt_levels : [0]) },
  };
  m.levelTexture = false;
  const count = u.shprt_levels.length;
  const tooMany = count + S.OTHER_UNIFORM_VECTORS > maxUniforms;
  if (count && (levels === 'texture' || (levels === 'auto' && tooMany))) {
    if (m.decoder.source === 'shipped') {
      // Never edit a shipped file: a generated decoder of the same layout reads the texture.
      m.decoder = { ...m.decoder, source: 'generated', file: null, text: S.generateDecoder(m.decoder.layout, variant) };
    }
    m.decoder = { ...m.decoder, text: S.levelsInTexture(m.decoder.text) };
    const width = Math.min(count, S.LEVEL_TEXTURE_WIDTH), height = Math.ceil(count / S.LEVEL_TEXTURE_WIDTH);
    const data = new Float32Array(width * height);
    data.set(u.shprt_levels);
    const texture = new THREE.DataTexture(data, width, height, THREE.RedFormat, THREE.FloatType);
    texture.minFilter = texture.magFilter = THREE.NearestFilter;
    texture.generateMipmaps = false;
    texture.needsUpdate = true;
    uniforms.shprt_levels_texture = { value: texture };
    delete uniforms.shprt_levels;
    m.levelTexture = true;
  } else if (tooMany) {
    notices.push(`mesh '${m.name}': its ${count} levels exceed this GPU's ${maxUniforms} ${stage} uniform vectors`);
  }
  return uniforms;
}

/**
 * The material of a texel-mapped mesh: its code maps fetched per fragment (S.texelFragmentShader)
 * and decoded with the same decoder text as vertex codes. A map that cannot be read leaves the
 * mesh with its own material and a notice.
 */
async function buildTexelMaterial(m, info, shared, { variant, probe, fetchText, levels, maxFragmentUniforms, notices }) {
  try {
    m.decoder = await S.decoderFor(m.extras, variant, fetchText);
    if (!m.maps) m.maps = await loadCodeMaps(info.parser, m.extras);
    // A bake with bounces: its RGB codes' maps, decoded by the same RGB decoder as vertex RGB codes.
    m.rgbDecoder = null;
    const rgbTextures = m.extras.maps.rgb_textures;
    if (m.extras.rgb_codes && rgbTextures && typeof rgbTextures === 'object') {
      m.rgbDecoder = S.rgbDecoderFor(m.extras.rgb_codes, variant);
      if (!m.rgbMaps) {
        const loaded = {};
        for (const { stream, attributes } of m.rgbDecoder.streams) {
          const indices = rgbTextures[stream];
          if (!Array.isArray(indices) || indices.length < attributes) {
            throw new Error(`extras.shprt.maps.rgb_textures.${stream} should list ${attributes} texture indices`);
          }
          loaded[stream] = await loadCodeMaps(info.parser, m.extras, indices);
        }
        m.rgbMaps = loaded;
      }
    }
  } catch (error) {
    m.problem = `its texel maps cannot be decoded: ${error.message}`;
    notices.push(`mesh '${m.name}' is shown with plain lighting: ${m.problem}`);
    return;
  }
  if (m.decoder.notice) notices.push(`mesh '${m.name}': ${m.decoder.notice}`);
  const uniforms = { ...shared, ...decoderUniforms(m, variant, levels, maxFragmentUniforms, 'fragment', notices) };
  if (m.lightUniform) uniforms.shprt_light = m.lightUniform;
  m.maps.forEach((texture, j) => { uniforms[`shprt_map${j}`] = { value: texture }; });
  if (m.rgbDecoder) {
    for (const [name, values] of Object.entries(m.rgbDecoder.uniforms)) uniforms[name] = { value: new Float32Array(values) };
    for (const [stream, textures] of Object.entries(m.rgbMaps)) {
      textures.forEach((texture, j) => { uniforms[`shprt_rgb_map_${stream}${j}`] = { value: texture }; });
    }
  }
  const material = new THREE.RawShaderMaterial({
    glslVersion: THREE.GLSL3,
    vertexShader: S.texelVertexShader({ uvName: S.uvAttributeName(m.extras.maps.texcoord), probe }),
    fragmentShader: S.texelFragmentShader({ decoder: m.decoder, variant, probe, rgbDecoder: m.rgbDecoder }),
    uniforms,
    side: THREE.DoubleSide,
  });
  material.name = `shprt texels ${m.decoder.layout.name} (${variant})`;
  if (m.material) m.material.dispose();
  m.material = material;
  m.object.material = material;
}

/** Meshes without usable data keep their glTF material; these lights give them plain shading. */
export function plainLights() {
  const group = new THREE.Group();
  group.name = 'shprt plain lights';
  group.add(new THREE.HemisphereLight(0xffffff, 0x444444, 1.5));
  const sun = new THREE.DirectionalLight(0xffffff, 1.5);
  sun.position.set(3, 6, 4);
  group.add(sun);
  return group;
}

/** One-line description of each mesh for the page: method, bytes, decoder source. */
export function describe(info) {
  return info.meshes.map(m => {
    if (m.problem) return `${m.name}: plain lighting`;
    if (!m.decoder) return `${m.name}: float transfer (${m.extras.bands} bands)`;
    const d = m.decoder;
    if (m.texels) {
      return `${m.name}: ${m.extras.method} texel maps ${m.extras.maps.width} x ${m.extras.maps.height}, ` +
        `${S.layoutBytes(d.layout)} B/texel, decoded per fragment` + (m.levelTexture ? ', levels in a texture' : '') +
        (m.rgbDecoder ? `, RGB ${m.extras.rgb_codes.rgb_codec} texel maps` : '');
    }
    return `${m.name}: ${m.extras.method}, ${S.layoutBytes(d.layout)} B/vertex, ` +
      (d.source === 'shipped' ? `shipped ${d.file}` : 'decoder generated from the extras') +
      (m.levelTexture ? ', levels in a texture' : '');
  });
}
