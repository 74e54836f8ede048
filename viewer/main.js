// The viewer page: load ?file= (a glb exported by the shprt add-on), shade its baked meshes
// with PRT (E = sum_k L_k t_k, colour = E / pi * 0.8), rotate the light by SH rotation,
// switch between the decoded packed codes and the float transfer, turn the file's scene lights
// (scenes[0].extras.shprt_light_sources) on and off, orbit the camera.
//
// URL parameters: file=URL (the glb), light=URL (a light JSON as project-env --json writes it,
// replacing the file's light), mode=decoded|float|difference|ao, variant=float|int,
// azimuth=DEG, tilt=DEG (light rotation), camera=file|frame, ui=0 (hide the panel),
// transparent=1 (no page background: a screenshot's alpha is the meshes' coverage),
// levels=auto|uniform|texture (level tables as a uniform array, or in a texture when they do
// not fit this GPU's vertex uniforms: 'auto').
// The page sets <html data-state="loading|ready|error"> and window.shprtViewer for tests.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import * as S from './shprt.js';
import * as P from './prt-three.js';

const params = new URLSearchParams(location.search);
const $ = id => document.getElementById(id);
const canvas = $('view');
const root = document.documentElement;
root.dataset.state = 'loading';
if (params.get('ui') === '0') document.body.classList.add('noui');
if (params.get('transparent') === '1') document.body.classList.add('transparent');   // screenshots: alpha = coverage

const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, alpha: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setClearColor(0x000000, 0);
const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(40, 1, 0.05, 1000);
const controls = new OrbitControls(camera, canvas);
const shared = P.sharedUniforms();
const state = { info: null, gltf: null, variant: 'float', baseLight: null, sources: [], sourceOn: [], notices: [],
  fileCamera: null, error: '' };
window.shprtViewer = { state, renderer, scene, camera, S, P };

function render() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * renderer.getPixelRatio()) || canvas.height !== Math.round(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
  }
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
  renderer.render(scene, camera);
}
let pending = false;
function requestRender() {
  if (pending) return;
  pending = true;
  requestAnimationFrame(() => { pending = false; render(); });
}
controls.addEventListener('change', requestRender);
window.addEventListener('resize', requestRender);

function showNotices() {
  const box = $('notice');
  const lines = state.error ? [state.error] : state.notices;
  box.hidden = lines.length === 0;
  box.classList.toggle('error', !!state.error);
  box.textContent = lines.join('\n');
}

function fail(message) {
  state.error = message;
  showNotices();
  root.dataset.state = 'error';
}

function applyLight() {
  if (!state.baseLight) return;
  const azimuth = THREE.MathUtils.degToRad(Number($('azimuth').value));
  const tilt = THREE.MathUtils.degToRad(Number($('tilt').value));
  $('azimuth-value').textContent = $('azimuth').value;
  $('tilt-value').textContent = $('tilt').value;
  const rotation = S.lightRotation(azimuth, tilt);
  const light = state.sources.length ? S.lightWithSources(state.baseLight, state.sources, state.sourceOn) : state.baseLight;
  P.setLight(shared, S.rotateLight(light, rotation));
  // Meshes baked with their own light centre: their own light, the same toggles and rotation.
  P.setMeshLights(state.info, own => S.rotateLight(S.meshLightWithSources(own, state.sources, state.sourceOn), rotation));
  requestRender();
}

// One checkbox per scene light of the file (scenes[0].extras.shprt_light_sources): turning one
// off takes it out of the light (the file's total minus it), as the add-on's panel toggle does.
function buildSourceToggles() {
  const box = $('sources');
  box.innerHTML = '';
  box.hidden = state.sources.length === 0;
  state.sources.forEach((source, i) => {
    const label = document.createElement('label');
    const input = document.createElement('input');
    input.type = 'checkbox';
    input.checked = state.sourceOn[i];
    input.addEventListener('change', () => { state.sourceOn[i] = input.checked; applyLight(); });
    label.append(input, ` ${source.name} (${source.type.toLowerCase()}${source.factor !== 1 ? `, x${source.factor}` : ''})`);
    box.appendChild(label);
  });
}

function frameAll() {
  const box = new THREE.Box3().setFromObject(scene);
  if (box.isEmpty()) return;
  const centre = box.getCenter(new THREE.Vector3());
  const radius = box.getSize(new THREE.Vector3()).length() / 2;
  const distance = 0.8 * radius / Math.sin(THREE.MathUtils.degToRad(camera.fov) / 2);
  camera.position.copy(centre).add(new THREE.Vector3(0.6, 0.35, 1).normalize().multiplyScalar(distance));
  camera.near = distance / 100; camera.far = distance * 10;
  controls.target.copy(centre);
  controls.update();
  requestRender();
}

function useFileCamera() {
  const source = state.fileCamera;
  if (!source) return frameAll();
  source.updateMatrixWorld(true);
  camera.fov = source.fov;
  camera.near = source.near; camera.far = source.far;
  source.matrixWorld.decompose(camera.position, camera.quaternion, new THREE.Vector3());
  // Orbit about the point on the view axis nearest the scene's centre.
  const forward = new THREE.Vector3(0, 0, -1).applyQuaternion(camera.quaternion);
  const centre = new THREE.Box3().setFromObject(state.gltf.scene).getCenter(new THREE.Vector3());
  const along = Math.max(centre.clone().sub(camera.position).dot(forward), camera.near * 10);
  controls.target.copy(camera.position).addScaledVector(forward, along);
  const exact = camera.quaternion.clone();
  controls.update();                                    // looks at the target: the same view, up to roll
  camera.quaternion.copy(exact);                        // keep the file camera's orientation exactly
  requestRender();
}

async function rebuild() {
  if (!state.info) return;
  const notices = await P.buildMaterials(state.info, shared, { variant: state.variant,
    levels: params.get('levels') || 'auto', maxVertexUniforms: renderer.capabilities.maxVertexUniforms,
    maxFragmentUniforms: renderer.capabilities.maxFragmentUniforms });
  state.notices = [...state.info.notices, ...notices];
  $('meshes').innerHTML = '';
  for (const line of P.describe(state.info)) {
    const item = document.createElement('li');
    item.textContent = line;
    $('meshes').appendChild(item);
  }
  showNotices();
  requestRender();
}

async function readLightOverride(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`light file ${url}: HTTP ${response.status}`);
  const read = S.lightFromJson(await response.json());
  if (!read.light) throw new Error(`light file ${url}: ${read.notice}`);
  return read;
}

async function open(source, label) {
  root.dataset.state = 'loading';
  state.error = '';
  if (state.gltf) scene.remove(state.gltf.scene);
  scene.clear();
  let gltf;
  try {
    gltf = await P.loadGltf(source);
  } catch (error) {
    return fail(`Could not load ${label}: ${error && error.message ? error.message : error}`);
  }
  state.gltf = gltf;
  let override = null;
  if (params.get('light')) {
    try { override = await readLightOverride(params.get('light')); } catch (error) { return fail(error.message); }
  }
  const info = P.inspect(gltf, override);
  state.info = info;
  state.baseLight = info.light;
  const lights = override || !info.json ? { sources: [], notices: [] } : S.sceneLightSources(info.json);
  state.sources = lights.sources;
  state.sourceOn = lights.sources.map(s => s.enabled);
  info.notices.push(...lights.notices);
  buildSourceToggles();
  scene.add(gltf.scene);
  if (info.meshes.some(m => m.problem)) scene.add(P.plainLights());
  state.fileCamera = null;
  gltf.scene.traverse(o => { if (!state.fileCamera && o.isPerspectiveCamera) state.fileCamera = o; });
  $('file-camera').disabled = !state.fileCamera;
  $('mode').querySelector('option[value=decoded]').disabled = !info.meshes.some(m => !m.problem && m.extras.method !== 'float');
  try {
    await rebuild();
  } catch (error) {
    return fail(`Could not build the shaders: ${error.message}`);
  }
  applyLight();
  if (params.get('camera') !== 'frame' && state.fileCamera) useFileCamera(); else frameAll();
  render();
  // Compile errors show up as GL errors on the console; an empty scene is still 'ready'.
  root.dataset.state = 'ready';
}

// ---- UI
const modeSelect = $('mode');
modeSelect.value = params.get('mode') && S.MODES[params.get('mode')] !== undefined ? params.get('mode') : 'decoded';
shared.shprt_mode.value = S.MODES[modeSelect.value];
modeSelect.addEventListener('change', () => { shared.shprt_mode.value = S.MODES[modeSelect.value]; requestRender(); });
const variantSelect = $('variant');
variantSelect.value = state.variant = params.get('variant') === 'int' ? 'int' : 'float';
variantSelect.addEventListener('change', async () => {
  state.variant = variantSelect.value;
  root.dataset.state = 'loading';
  await rebuild();
  render();
  root.dataset.state = state.error ? 'error' : 'ready';
});
for (const id of ['azimuth', 'tilt']) {
  if (params.get(id) !== null) $(id).value = params.get(id);
  $(id).addEventListener('input', applyLight);
}
$('reset-light').addEventListener('click', () => { $('azimuth').value = 0; $('tilt').value = 0; applyLight(); });
$('file-camera').addEventListener('click', useFileCamera);
$('frame').addEventListener('click', frameAll);
$('title').addEventListener('click', () => $('panel').classList.toggle('collapsed'));
$('load').addEventListener('click', () => {
  const url = $('file').value.trim();
  if (!url) return;
  params.set('file', url);
  history.replaceState(null, '', `?${params}`);
  open(url, url);
});
$('local').addEventListener('change', async () => {
  const file = $('local').files[0];
  if (file) open(await file.arrayBuffer(), file.name);
});

const initial = params.get('file');
if (initial) {
  $('file').value = initial;
  open(initial, initial);
} else {
  state.notices = ['Open a .glb exported by the shprt add-on: ?file=../out/viewer/sample_M2.glb in the address, ' +
    'or type a URL above (serve the repository root: python -m http.server 8000, run in the repository folder).'];
  showNotices();
  render();
  root.dataset.state = 'ready';
}
