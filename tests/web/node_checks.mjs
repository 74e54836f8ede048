// node node_checks.mjs REQUEST.json: viewer/shprt.js's pure functions (no browser, no three.js)
// on the tests' inputs, one JSON answer on stdout (tests/core/test_viewer_js.py).
// REQUEST: {rotations: [3x3...], lights: [{light, rotation}], layouts: [{name, bits, kinds, variant}],
//           rgb_decoders: [{codes: extras.shprt.rgb_codes, variant}],
//           shipped: {NAME: text}, extras: [extras...], light_files: [{...}],
//           light_sources: [{json: a glTF json, on: [bool per source]}],
//           mesh_lights: [{json, mesh: index, on: [bool per scene source]}]}
import { readFileSync } from 'node:fs';
import * as S from '../../viewer/shprt.js';

const request = JSON.parse(readFileSync(process.argv[2], 'utf8'));
const out = {};
out.rotations = (request.rotations || []).map(r => S.shRotationMatrix(r));
out.lights = (request.lights || []).map(({ light, rotation }) => S.rotateLight(light, rotation));
out.light_rotations = (request.light_rotations || []).map(([azimuth, tilt]) => S.lightRotation(azimuth, tilt));
out.layouts = (request.layouts || []).map(({ name, bits, kinds, variant }) => {
  try { return S.generateDecoder(S.makeLayout(name, bits, kinds), variant); } catch (error) { return { error: error.message }; }
});
out.shipped = Object.fromEntries(Object.entries(request.shipped || {}).map(([name, text]) => {
  const layout = S.parseShippedLayout(text, name);
  return [name, { bits: layout.bits, table: layout.table }];
}));
out.extras = (request.extras || []).map(e => S.extrasProblem(e));
out.extras_layouts = (request.extras_layouts || []).map(e => {
  const layout = S.layoutFromExtras(e);
  return { bits: layout.bits, table: layout.table, mismatch: S.layoutMismatch(layout, e), uniforms: S.uniformValues(layout, e) };
});
out.rgb_decoders = (request.rgb_decoders || []).map(({ codes, variant }) => {
  try { const d = S.rgbDecoderFor(codes, variant); return { text: d.text, uniforms: d.uniforms }; } catch (error) { return { error: error.message }; }
});
out.light_files = (request.light_files || []).map(d => S.lightFromJson(d));
out.light_sources = (request.light_sources || []).map(({ json, on }) => {
  const read = S.sceneLightSources(json);
  const total = S.sceneLight(json).light;
  return { ...read, light: total && on ? S.lightWithSources(total, read.sources, on) : null };
});
out.mesh_lights = (request.mesh_lights || []).map(({ json, mesh, on }) => {
  const own = S.meshLight(json.meshes[mesh]);
  const scene = S.sceneLightSources(json);
  return { ...own, toggled: own.light ? S.meshLightWithSources(own, scene.sources, on) : null };
});
process.stdout.write(JSON.stringify(out));
