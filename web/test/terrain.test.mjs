// The .tri terrain provider without a browser: a tile's quantization (u, v, height),
// its triangles' winding and edge lists, layer.json's availability (TMS y to Cesium's y),
// tile URLs, and the provider with the real cesium package (its Node build): tiles
// fetched from a local layer, QuantizedMeshTerrainData heights at the vertices, child
// masks, and sampleTerrainMostDetailed. On a layer of codec.tiles.terrain
// (testing/terrain_layer.py): every tile through TriTerrainProvider is the mesh
// CesiumTerrainProvider reads from its .terrain, and neighbours agree on their edges.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, mkdirSync, readFileSync, readdirSync, rmSync, writeFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import os from 'node:os';
import path from 'node:path';
import { ROOT } from '../testing/python.mjs';
import { startServer } from '../serve.mjs';
import { writeLayer } from '../testing/globe.mjs';
import { decodeMesh, readHeader } from '../tri.js';
import { QUANTIZED_MAX, TriTerrainProvider, availableRanges, quantizeTile, tileUrl } from '../tri-terrain.js';

const Cesium = createRequire(path.join(ROOT, 'web', 'package.json'))('cesium');
const DEM = readFileSync(path.join(ROOT, 'tests/data/conformance/f32-dem.tri'));  // 48x48 float32 heights

/** Signed area of triangle k in u/v (positive: counter-clockwise, u east, v north). */
function area(tile, k) {
  const n = tile.quantizedVertices.length / 3;
  const [a, b, c] = [0, 1, 2].map((i) => tile.indices[3 * k + i]);
  const u = (i) => tile.quantizedVertices[i];
  const v = (i) => tile.quantizedVertices[n + i];
  return (u(b) - u(a)) * (v(c) - v(a)) - (v(b) - v(a)) * (u(c) - u(a));
}

/** The height of vertex i that Cesium dequantizes. */
function heightOf(tile, i) {
  const n = tile.quantizedVertices.length / 3;
  return tile.minimumHeight + ((tile.maximumHeight - tile.minimumHeight) * tile.quantizedVertices[2 * n + i]) / QUANTIZED_MAX;
}

test('a 3x3 tile: u, v from the grid (row 0 north), heights exact on the file\'s lattice, counter-clockwise triangles', () => {
  // two triangles of the north-west cell, as tri.js orients them (counter-clockwise, y down)
  const mesh = {
    width: 3, height: 3, channels: 1,
    points: Int32Array.from([0, 0, 2, 0, 0, 2, 1, 1]),
    values: Float32Array.from([100, 300, 200, 250]), coded: Int32Array.from([0, 4, 2, 3]),
    triangles: Uint32Array.from([0, 3, 2, 0, 1, 3]),
  };
  const tile = quantizeTile(mesh, { step: 50, offset: 100 });
  // 4 coded steps of 50 m, spread over 15 bits: 8191 quantized steps each
  assert.deepEqual([...tile.quantizedVertices], [0, 32767, 0, 16384, 32767, 32767, 0, 16384, 0, 32764, 16382, 24573]);
  assert.equal(tile.minimumHeight, 100);
  assert.equal(tile.maximumHeight, 100 + (32767 / 8191) * 50);
  [100, 300, 200, 250].forEach((h, i) => assert.ok(Math.abs(heightOf(tile, i) - h) < 1e-9, `vertex ${i}`));
  assert.ok(tile.indices instanceof Uint16Array);
  assert.ok(area(tile, 0) > 0 && area(tile, 1) > 0);
  assert.deepEqual([...tile.westIndices], [2, 0]);  // south to north
  assert.deepEqual([...tile.southIndices], [2]);
  assert.deepEqual([...tile.eastIndices], [1]);
  assert.deepEqual([...tile.northIndices], [0, 1]);  // west to east
});

const square = (coded) => ({ width: 2, height: 2, channels: 1, points: Int32Array.from([0, 0, 1, 0, 0, 1, 1, 1]),
  values: Float32Array.from(coded), coded: Int32Array.from(coded), triangles: Uint32Array.from([0, 3, 2, 0, 1, 3]) });

test('heights spanning 32767 steps fill the 15 bits exactly; more are refused', () => {
  const full = quantizeTile(square([5, 32772, 16388, 7]), { step: 0.5, offset: 100 });
  assert.deepEqual([0, 1, 2, 3].map((i) => heightOf(full, i)), [102.5, 16486, 8294, 103.5]);
  assert.deepEqual([...full.quantizedVertices.subarray(8)], [0, 32767, 16383, 2]);
  assert.throws(() => quantizeTile(square([5, 32773, 16388, 7]), { step: 0.5, offset: 100 }),
    /span 32768 steps of 0.5, over quantized-mesh's 32767: not a tile of codec.tiles.terrain/);
});

test('a flat tile quantizes every height to 0; bad tiles are refused with a message', () => {
  const flat = square([7, 7, 7, 7]);
  const tile = quantizeTile(flat, { step: 1, offset: 0 });
  assert.deepEqual([...tile.quantizedVertices.subarray(8)], [0, 0, 0, 0]);
  assert.equal(tile.minimumHeight, 7);
  const lattice = { step: 1, offset: 0 };
  assert.throws(() => quantizeTile({ ...flat, channels: 3 }, lattice), /one channel of heights, not 3/);
  assert.throws(() => quantizeTile({ ...flat, values: Float32Array.from([7, NaN, 7, 7]) }, lattice), /vertex 1 has height NaN/);
  assert.throws(() => quantizeTile({ ...flat, width: 1 }, lattice), /1x2 terrain tile has no triangles/);
});

test('a decoded DEM tile: every height exact (to float32), triangles counter-clockwise, edges complete', () => {
  const mesh = decodeMesh(DEM);
  const tile = quantizeTile(mesh, readHeader(DEM));
  const n = mesh.points.length / 2;
  for (let i = 0; i < n; i++) {
    const [x, y] = [mesh.points[2 * i], mesh.points[2 * i + 1]];
    assert.ok(Math.abs(tile.quantizedVertices[i] - (x * QUANTIZED_MAX) / 47) <= 0.5);
    assert.ok(Math.abs(tile.quantizedVertices[n + i] - ((47 - y) * QUANTIZED_MAX) / 47) <= 0.5);
    assert.equal(Math.fround(heightOf(tile, i)), mesh.values[i], `vertex ${i}`);
  }
  for (let k = 0; k < tile.indices.length / 3; k++) assert.ok(area(tile, k) > 0, `triangle ${k}`);
  const border = (pred) => [...Array(n).keys()].filter((i) => pred(mesh.points[2 * i], mesh.points[2 * i + 1])).sort((a, b) => a - b);
  const sorted = (a) => [...a].sort((p, q) => p - q);
  assert.deepEqual(sorted(tile.westIndices), border((x) => x === 0));
  assert.deepEqual(sorted(tile.eastIndices), border((x) => x === 47));
  assert.deepEqual(sorted(tile.northIndices), border((x, y) => y === 0));
  assert.deepEqual(sorted(tile.southIndices), border((x, y) => y === 47));
  for (const key of ['westIndices', 'eastIndices']) {  // south to north: v rising
    const v = [...tile[key]].map((i) => tile.quantizedVertices[n + i]);
    assert.deepEqual(v, [...v].sort((a, b) => a - b));
  }
  assert.ok(tile.westIndices.length >= 2 && tile.northIndices.length >= 2);  // the corners at least
});

test('availability: layer.json TMS ranges become ranges with y from the north; tile URLs go back to TMS', () => {
  const available = [[{ startX: 0, startY: 0, endX: 1, endY: 0 }], [{ startX: 2, startY: 1, endX: 3, endY: 1 }],
    [{ startX: 4, startY: 0, endX: 5, endY: 2 }]];
  assert.deepEqual(availableRanges(available), [[0, 0, 0, 1, 0], [1, 2, 0, 3, 0], [2, 4, 1, 5, 3]]);
  assert.equal(tileUrl('{z}/{x}/{y}.tri', 2, 4, 1), '2/4/2.tri');
  assert.equal(tileUrl('{z}/{x}/{y}.tri?v={version}', 0, 1, 0, '1.0.0'), '0/1/0.tri?v=1.0.0');
  assert.throws(() => availableRanges(undefined), /no "available" list/);
  assert.throws(() => availableRanges([[{ startX: 0, startY: 0, endX: 1 }]]), /available\[0\] has a range without an integer endY/);
});

// A layer of three levels whose every tile is the same 48x48 DEM: the roots, and level 1
// tile (2, 0) (TMS y 1) and level 2 tile (4, 0) (TMS y 3): the north-west of the east root.
const LAYER = {
  tilejson: '2.1.0', format: 'quantized-mesh-1.0', version: '1.0.0', scheme: 'tms', projection: 'EPSG:4326',
  tiles: ['{z}/{x}/{y}.terrain?v={version}'], minzoom: 0, maxzoom: 2,
  available: [[{ startX: 0, startY: 0, endX: 1, endY: 0 }], [{ startX: 2, startY: 1, endX: 2, endY: 1 }],
    [{ startX: 4, startY: 3, endX: 4, endY: 3 }]],
  tri: { tiles: ['{z}/{x}/{y}.tri'], samples: 48 },
};
const TILES = ['0/0/0', '0/1/0', '1/2/1', '2/4/3'];
let dir;
let server;
const requests = [];

before(async () => {
  dir = mkdtempSync(path.join(os.tmpdir(), 'tri-terrain-'));
  for (const name of TILES) {
    mkdirSync(path.join(dir, path.dirname(name)), { recursive: true });
    writeFileSync(path.join(dir, `${name}.tri`), DEM);
  }
  writeFileSync(path.join(dir, 'layer.json'), JSON.stringify(LAYER));
  server = await startServer({ root: dir, onRequest: (rel, status) => requests.push(`${rel} ${status}`) });
});

after(async () => {
  if (server) await server.close();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

test('the provider with Cesium: layer.json, availability, child masks, the tiles it fetches', async () => {
  const provider = await TriTerrainProvider.fromUrl(server.url, { Cesium, credit: 'test DEM' });
  assert.ok(provider.tilingScheme instanceof Cesium.GeographicTilingScheme);
  assert.equal(provider.tilingScheme.getNumberOfXTilesAtLevel(0), 2);
  assert.equal(provider.credit.html, 'test DEM');
  assert.equal(provider.hasWaterMask, false);
  assert.equal(provider.hasVertexNormals, false);
  assert.equal(provider.getTileDataAvailable(2, 0, 1), true);
  assert.equal(provider.getTileDataAvailable(3, 0, 1), false);
  assert.equal(provider.getTileDataAvailable(4, 0, 2), true);
  assert.equal(provider.loadTileDataAvailability(4, 0, 2), undefined);
  assert.equal(provider.getLevelMaximumGeometricError(1), provider.getLevelMaximumGeometricError(0) / 2);
  const quantized = await Cesium.CesiumTerrainProvider.fromUrl(server.url);
  assert.equal(provider.getLevelMaximumGeometricError(3), quantized.getLevelMaximumGeometricError(3));
  requests.length = 0;
  const root = await provider.requestTileGeometry(1, 0, 0);
  assert.ok(root instanceof Cesium.QuantizedMeshTerrainData);
  assert.equal(root.childTileMask, 4);  // north-west child only (bit 2)
  const leaf = await provider.requestTileGeometry(4, 0, 2);
  assert.equal(leaf.childTileMask, 0);
  assert.deepEqual(requests, ['/0/1/0.tri 200', '/2/4/3.tri 200']);
});

test('heights Cesium interpolates at the vertices are the decoded heights', async () => {
  const provider = await TriTerrainProvider.fromUrl(server.url, { Cesium, requestVertexNormals: true });
  assert.equal(provider.hasVertexNormals, true);
  const data = await provider.requestTileGeometry(4, 0, 2);
  const mesh = decodeMesh(DEM);
  const rect = provider.tilingScheme.tileXYToRectangle(4, 0, 2);
  let worst = 0;
  for (let i = 0; i < mesh.points.length / 2; i++) {
    // at the vertex's quantized u, v: where Cesium put it
    const u = Math.round((mesh.points[2 * i] * QUANTIZED_MAX) / 47) / QUANTIZED_MAX;
    const v = Math.round(((47 - mesh.points[2 * i + 1]) * QUANTIZED_MAX) / 47) / QUANTIZED_MAX;
    const h = data.interpolateHeight(rect, rect.west + u * rect.width, rect.south + v * rect.height);
    worst = Math.max(worst, Math.abs(h - mesh.values[i]));
  }
  assert.ok(worst <= 1e-4, `${worst} m`);  // float32 heights near 1000 m: 6e-5 m apart
  assert.equal(data._encodedNormals.length, 2 * mesh.points.length / 2);
});

test('sampleTerrainMostDetailed reads the finest tile over a point, the root elsewhere', async () => {
  const provider = await TriTerrainProvider.fromUrl(server.url, { Cesium });
  // level 2 tile (4, 0) spans lon 0..45, lat 45..90, root tile (1, 0) lon 0..180, lat -90..90:
  // the same DEM a quarter of the way from their south-west corners
  const points = [Cesium.Cartographic.fromDegrees(11.25, 56.25), Cesium.Cartographic.fromDegrees(45, -45)];
  requests.length = 0;
  await Cesium.sampleTerrainMostDetailed(provider, points, true);
  assert.deepEqual(requests.sort(), ['/0/1/0.tri 200', '/2/4/3.tri 200']);
  assert.ok(Math.abs(points[0].height - points[1].height) < 1e-6 * Math.abs(points[0].height) + 1e-3);
});

test('fromUrl refuses a layer without .tri tiles, another projection, no Cesium', async () => {
  const refuse = async (layer, pattern) => {
    writeFileSync(path.join(dir, 'layer.json'), JSON.stringify(layer));
    await assert.rejects(TriTerrainProvider.fromUrl(server.url, { Cesium }), pattern);
  };
  try {
    await refuse({ ...LAYER, tri: undefined }, /no "tri": \{"tiles": \[\.\.\.\]\} key/);
    await refuse({ ...LAYER, projection: 'EPSG:3857' }, /projection EPSG:3857: the .tri provider reads EPSG:4326 layers only/);
    await refuse({ ...LAYER, available: undefined }, /no "available" list/);
  } finally {
    writeFileSync(path.join(dir, 'layer.json'), JSON.stringify(LAYER));
  }
  await assert.rejects(TriTerrainProvider.fromUrl(server.url, {}), /needs Cesium: pass options.Cesium/);
  await assert.rejects(TriTerrainProvider.fromUrl(`${server.url}/elsewhere`, { Cesium }), /\/elsewhere\/layer.json: HTTP 404/);
});

/** A tile's vertices by their u, v ("u,v": quantized height), its triangles (as u, v
 * triples from the smallest corner on, sorted), its four edges (sorted u, v keys). */
function meshOf(data) {
  const q = data._quantizedVertices;
  const n = q.length / 3;
  const key = (i) => `${q[i]},${q[n + i]}`;
  const heights = new Map([...Array(n).keys()].map((i) => [key(i), q[2 * n + i]]));
  const triangles = [];
  for (let k = 0; k < data._indices.length; k += 3) {
    const corners = [0, 1, 2].map((c) => key(data._indices[k + c]));
    const r = corners.indexOf([...corners].sort()[0]);
    triangles.push([...corners.slice(r), ...corners.slice(0, r)].join(' '));
  }
  const edges = ['_westIndices', '_southIndices', '_eastIndices', '_northIndices'].map((e) => [...data[e]].map(key).sort());
  return { heights, triangles: triangles.sort(), edges };
}

test('a codec.tiles.terrain layer: each .tri tile is its .terrain mesh; neighbours share edge heights', async (t) => {
  const home = mkdtempSync(path.join(os.tmpdir(), 'tri-terrain-layer-'));
  t.after(() => rmSync(home, { recursive: true, force: true }));
  const layerDir = path.join(home, 'layer');
  const { maxZoom } = writeLayer(layerDir, ['--samples', '0']);
  const layerServer = await startServer({ root: layerDir });
  t.after(() => layerServer.close());
  const tri = await TriTerrainProvider.fromUrl(layerServer.url, { Cesium });
  const quantized = await Cesium.CesiumTerrainProvider.fromUrl(layerServer.url);
  const tiles = new Map();  // "z/x/y" (y from the north) -> terrain data
  let compared = 0;
  for (const z of readdirSync(layerDir).filter((d) => /^\d+$/.test(d)).map(Number)) {
    for (const x of readdirSync(path.join(layerDir, String(z))).map(Number)) {
      for (const name of readdirSync(path.join(layerDir, String(z), String(x))).filter((f) => f.endsWith('.tri'))) {
        const y = (1 << z) - 1 - Number(name.split('.')[0]);
        const [ours, theirs] = [await tri.requestTileGeometry(x, y, z), await quantized.requestTileGeometry(x, y, z)];
        const [a, b] = [meshOf(ours), meshOf(theirs)];
        assert.deepEqual(a.heights, b.heights, `${z}/${x}/${y}: vertices or heights`);
        assert.deepEqual(a.triangles, b.triangles, `${z}/${x}/${y}: triangles`);
        assert.deepEqual(a.edges, b.edges, `${z}/${x}/${y}: edges`);
        assert.equal(Math.fround(ours._minimumHeight), theirs._minimumHeight);
        assert.equal(Math.fround(ours._maximumHeight), theirs._maximumHeight);
        // the children that exist: south-west, south-east, north-west, north-east (Cesium's own
        // provider reports none under level maxzoom - 1: its availability stops at maxzoom)
        const children = [[0, 1], [1, 1], [0, 0], [1, 0]].map(([dx, dy], bit) => (tri.getTileDataAvailable(2 * x + dx, 2 * y + dy, z + 1) ? 1 << bit : 0));
        assert.equal(ours.childTileMask, children.reduce((m, b) => m | b, 0), `${z}/${x}/${y}: child mask`);
        if (z < maxZoom - 1) assert.equal(ours.childTileMask, theirs.childTileMask);
        tiles.set(`${z}/${x}/${y}`, ours);
        compared++;
      }
    }
  }
  assert.ok(compared >= 20, `${compared} tiles`);
  // shared edges: the east edge of (x, y) and the west edge of (x + 1, y); the south edge of
  // (x, y) and the north edge of (x, y + 1) (y from the north): the same heights, in metres
  let shared = 0;
  const edge = (data, which) => {
    const q = data._quantizedVertices;
    const n = q.length / 3;
    const along = which === '_westIndices' || which === '_eastIndices' ? n : 0;  // v, or u
    return new Map([...data[which]].map((i) => [q[along + i], heightOf({ ...data, quantizedVertices: q,
      minimumHeight: data._minimumHeight, maximumHeight: data._maximumHeight }, i)]));
  };
  for (const [name, data] of tiles) {
    const [z, x, y] = name.split('/').map(Number);
    for (const [other, mine, theirs] of [[`${z}/${x + 1}/${y}`, '_eastIndices', '_westIndices'], [`${z}/${x}/${y + 1}`, '_southIndices', '_northIndices']]) {
      if (!tiles.has(other)) continue;
      const [a, b] = [edge(data, mine), edge(tiles.get(other), theirs)];
      assert.deepEqual([...a.keys()].sort(), [...b.keys()].sort(), `${name} / ${other}: edge vertices`);
      for (const [at, h] of a) assert.ok(Math.abs(h - b.get(at)) < 1e-6, `${name} / ${other} at ${at}: ${h} m, ${b.get(at)} m`);
      shared++;
    }
  }
  assert.ok(shared >= 10, `${shared} shared edges`);
  console.log(`# ${compared} tiles, ${shared} shared edges`);
});
