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
    if (!problem) {
      const needT = Math.ceil(Math.min(extras.bands * extras.bands, S.COEFFICIENTS) / 3);
      if (t.length < needT) problem = `extras.shprt is there but the primitive lacks _SHPRT_T0.._SHPRT_T${needT - 1}`;
      if (!problem && extras.method !== 'float') {
        const needQ = Math.ceil(S.byteCount(extras.bits) / 4);
        if (q.length < needQ) problem = `method ${extras.method} needs _SHPRT_Q0.._SHPRT_Q${needQ - 1}; the primitive has ${q.length}`;
      }
      if (!problem && extras.bands > 3) notices.push(`mesh '${name}': ${extras.bands} bands; shaded with the first 3`);
    }
    meshes.push({ object, name, extras, problem, t: t.length, q: q.length, color: !!geometry.getAttribute('color'),
      originalMaterial: object.material, decoder: null, material: null });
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
  return { meshes, light, lightBands, notices, hasPrt: usable.length > 0, json };
}

/**
 * (Re)build the material of every usable mesh for a decoder variant ('float' or 'int'):
 * fetches the shipped decoders (M1-M4) or generates them (auto), aliases the glTF attributes
 * to the shader's names and sets the per-mesh decoder uniforms. probe: the read-back shader.
 */
export async function buildMaterials(info, shared, { variant = 'float', probe = false, fetchText, levels = 'auto',
  maxVertexUniforms = 1024 } = {}) {
  const notices = [];
  for (const m of info.meshes) {
    if (m.problem) continue;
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
    const u = m.decoder ? m.decoder.uniforms : { shprt_bias: [], shprt_step: [], shprt_levels: [] };
    const uniforms = {
      ...shared,
      shprt_bias: { value: new Float32Array(u.shprt_bias.length ? u.shprt_bias : new Array(9).fill(0)) },
      shprt_step: { value: new Float32Array(u.shprt_step.length ? u.shprt_step : new Array(9).fill(0)) },
      shprt_levels: { value: new Float32Array(u.shprt_levels.length ? u.shprt_levels : [0]) },
    };
    m.levelTexture = false;
    const count = u.shprt_levels.length;
    const tooMany = count + S.OTHER_UNIFORM_VECTORS > maxVertexUniforms;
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
      notices.push(`mesh '${m.name}': its ${count} levels exceed this GPU's ${maxVertexUniforms} vertex uniform vectors`);
    }
    const material = new THREE.RawShaderMaterial({
      glslVersion: THREE.GLSL3,
      vertexShader: S.vertexShader({ decoder: m.decoder, variant, have: { t: m.t, color: m.color }, probe }),
      fragmentShader: S.fragmentShader({ probe }),
      uniforms,
      side: THREE.DoubleSide,
    });
    material.name = `shprt ${m.decoder ? m.decoder.layout.name : 'float'} (${variant})`;
    if (m.material) m.material.dispose();
    m.material = material;
    m.object.material = material;
  }
  return notices;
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
    return `${m.name}: ${m.extras.method}, ${S.layoutBytes(d.layout)} B/vertex, ` +
      (d.source === 'shipped' ? `shipped ${d.file}` : 'decoder generated from the extras') +
      (m.levelTexture ? ', levels in a texture' : '');
  });
}
