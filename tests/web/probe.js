// window.shprtProbe(url, {variant, mode, width, levels}) -> per PRT mesh: E / pi of every vertex, read
// back from a float render target (EXT_color_buffer_float), as base64 of a Float32Array (RGBA).
import * as THREE from 'three';
import * as S from '/viewer/shprt.js';
import * as P from '/viewer/prt-three.js';

const renderer = new THREE.WebGLRenderer({ canvas: document.getElementById('gl'), antialias: false });

function base64(floats) {
  const bytes = new Uint8Array(floats.buffer, floats.byteOffset, floats.byteLength);
  let text = '';
  for (let i = 0; i < bytes.length; i += 0x8000) text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(text);
}

// A texel-mapped mesh is drawn in UV space instead (the probe variant of its vertex shader) into a
// (TEXEL_OVERSAMPLING W) x (TEXEL_OVERSAMPLING H) float target: pixel (i, j) is the fragment at
// glTF UV ((i + 0.5) / (2 W), (j + 0.5) / (2 H)), a quarter texel from the texel's edges, and holds
// E / pi there (alpha 1; 0 where no triangle covers the pixel centre). light: 9 rows replacing the file's.
const TEXEL_OVERSAMPLING = 2;

function readBack(scene, width, height, shared) {
  const target = new THREE.WebGLRenderTarget(width, height, { type: THREE.FloatType, format: THREE.RGBAFormat,
    depthBuffer: false, minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter });
  shared.shprt_probe_size.value.set(width, height);
  renderer.setRenderTarget(target);
  renderer.setClearColor(0x000000, 0);
  renderer.clear();
  renderer.render(scene, new THREE.Camera());
  const pixels = new Float32Array(width * height * 4);
  renderer.readRenderTargetPixels(target, 0, 0, width, height, pixels);
  renderer.setRenderTarget(null);
  target.dispose();
  return pixels;
}

window.shprtProbe = async (url, { variant = 'float', mode = 'decoded', width = 1024, levels = 'auto', light = null } = {}) => {
  const gl = renderer.getContext();
  if (!(gl instanceof WebGL2RenderingContext)) throw new Error('no WebGL2');
  if (!gl.getExtension('EXT_color_buffer_float')) throw new Error('no EXT_color_buffer_float');
  const gltf = await P.loadGltf(url);
  const info = P.inspect(gltf);
  const shared = P.sharedUniforms();
  P.setLight(shared, light || info.light);
  if (!light) P.setMeshLights(info, own => own.light);       // meshes with their own light (extras.shprt_light)
  shared.shprt_mode.value = S.MODES[mode];
  const notices = [...info.notices, ...await P.buildMaterials(info, shared, { variant, probe: true, levels,
    maxVertexUniforms: renderer.capabilities.maxVertexUniforms,
    maxFragmentUniforms: renderer.capabilities.maxFragmentUniforms })];
  const meshes = [];
  for (const m of info.meshes) {
    if (m.problem) { meshes.push({ name: m.name, problem: m.problem }); continue; }
    if (m.texels) {
      const mesh = new THREE.Mesh(m.object.geometry, m.material);
      mesh.frustumCulled = false;
      const scene = new THREE.Scene();
      scene.add(mesh);
      const w = TEXEL_OVERSAMPLING * m.extras.maps.width, h = TEXEL_OVERSAMPLING * m.extras.maps.height;
      const association = gltf.parser.associations.get(m.object) || {};
      meshes.push({ name: m.name, mesh: association.meshes, primitive: association.primitives, texels: true,
        width: w, height: h, method: m.extras.method, source: m.decoder.source, file: m.decoder.file,
        decoder: m.decoder.text, levelTexture: !!m.levelTexture, rgba: base64(readBack(scene, w, h, shared)) });
      continue;
    }
    const source = m.object.geometry;
    const count = source.getAttribute('position').count;
    const geometry = new THREE.BufferGeometry();            // no index: gl_VertexID = 0 .. count - 1
    for (const [name, attribute] of Object.entries(source.attributes)) geometry.setAttribute(name, attribute);
    const points = new THREE.Points(geometry, m.material);
    points.frustumCulled = false;
    const scene = new THREE.Scene();
    scene.add(points);
    const pixels = readBack(scene, width, Math.ceil(count / width), shared);
    const association = gltf.parser.associations.get(m.object) || {};
    const d = m.decoder;
    meshes.push({ name: m.name, mesh: association.meshes, primitive: association.primitives, count,
      method: m.extras.method, source: d ? d.source : 'float', file: d ? d.file : null,
      decoder: d ? d.text : null, levelTexture: !!m.levelTexture, rgbLevelTexture: !!m.rgbLevelTexture,
      rgbDecoder: m.rgbDecoder ? m.rgbDecoder.text : null, rgba: base64(pixels.subarray(0, count * 4)) });
  }
  return { meshes, notices, renderer: gl.getParameter(gl.VERSION) };
};
document.title = 'probe ready';
