// A CesiumJS globe (the real cesium package, WebGL through SwiftShader) over a synthetic
// georeferenced DEM's terrain layer (testing/terrain_layer.py, codec.tiles.terrain):
// through CesiumTerrainProvider (the .terrain tiles, gzip) and TriTerrainProvider (the
// .tri tiles) the globe requests tiles and draws them; sampleTerrainMostDetailed at
// random DEM samples (seeded) gives heights within the layer's bound of the DEM.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, rmSync, statSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { openGlobe, writeLayer } from '../testing/globe.mjs';

const PROVIDERS = { 'quantized-mesh': '.terrain', tri: '.tri' };
let dir;
let layer;
let globe;
const drawn = {};  // provider: the z/x/y of the tiles its globe requested

before(async () => {
  dir = mkdtempSync(path.join(os.tmpdir(), 'tri-globe-'));
  layer = writeLayer(path.join(dir, 'layer'), ['--normals']);  // 25 tiles, levels 0..10
  globe = await openGlobe(path.join(dir, 'layer'), { width: 480, height: 360 });
});

after(async () => {
  if (globe) await globe.close();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

for (const [kind, ext] of Object.entries(PROVIDERS)) {
  test(`a globe over the layer through the ${kind} provider requests its ${ext} tiles and draws them`, async () => {
    assert.ok(await globe.page.evaluate(() => window.globe.webgl()), 'no WebGL in this chromium');
    const first = globe.requests.length;
    const shown = await globe.page.evaluate(([k, b]) => window.globe.show('/layer/', k, b, { pitch: -60 }),
      [kind, layer.bounds]);
    const asked = globe.requests.slice(first).filter(([rel]) => rel.startsWith('/layer/'));
    const tiles = asked.filter(([rel]) => rel.endsWith(ext));
    const other = ext === '.tri' ? '.terrain' : '.tri';
    assert.ok(shown.tilesLoaded, `tiles still loading after 30 s: ${JSON.stringify(shown)}`);
    assert.deepEqual(shown.errors, []);
    assert.ok(tiles.length >= 3, `${tiles.length} ${ext} tiles requested`);
    assert.deepEqual(asked.filter(([, status]) => status !== 200), []);
    assert.equal(asked.filter(([rel]) => rel.endsWith(other)).length, 0);
    const { std } = await globe.page.evaluate(() => window.globe.pixels());
    assert.ok(std > 2, `the globe is drawn flat (luma spread ${std})`);  // lit relief, not one colour
    drawn[kind] = tiles.map(([rel]) => rel.slice('/layer/'.length, -ext.length)).sort();
    const deepest = Math.max(...drawn[kind].map((name) => Number(name.split('/')[0])));
    const bytes = drawn[kind].reduce((sum, name) => sum + statSync(path.join(dir, 'layer', name + ext)).size, 0);
    console.log(`# ${kind}: ${tiles.length} ${ext} tiles (${bytes} bytes) down to level ${deepest}, ${shown.ms} ms to load, luma spread ${std.toFixed(1)}`);
    assert.ok(deepest >= layer.maxZoom - 3, `the globe went down to level ${deepest} only`);
  });
}

test('both providers make the globe request the same tiles', () => {
  assert.deepEqual(drawn.tri, drawn['quantized-mesh']);
});

test('sampleTerrainMostDetailed: heights at DEM samples within the bound, through both providers', async () => {
  const lonLats = layer.samples.map(([lon, lat]) => [lon, lat]);
  const got = {};
  for (const kind of Object.keys(PROVIDERS)) {
    got[kind] = await globe.page.evaluate(([k, p]) => window.globe.sample('/layer/', k, p), [kind, lonLats]);
  }
  // the samples are the finest tiles' grid points; codec.tiles.terrain holds the mesh as
  // Cesium draws it (linear between vertices, not rounded to the .tri's step; vertices at
  // u, v rounded to 1/32767 of the tile) within maxError of them: no allowance here
  const bound = layer.maxError;
  for (const kind of Object.keys(PROVIDERS)) {
    const errors = got[kind].map((h, i) => Math.abs(h - layer.samples[i][2]));
    const worst = Math.max(...errors);
    console.log(`# ${kind}: worst of ${errors.length} samples ${worst.toFixed(3)} m (bound ${bound.toFixed(3)} m)`);
    assert.ok(worst <= bound, `${kind}: ${worst} m > ${bound} m`);
  }
  const apart = Math.max(...got.tri.map((h, i) => Math.abs(h - got['quantized-mesh'][i])));
  console.log(`# the providers' heights at most ${apart.toExponential(2)} m apart`);
  assert.ok(apart <= 0.01, `the .tri and .terrain tiles give heights ${apart} m apart`);
});
