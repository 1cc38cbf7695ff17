// A CesiumJS terrain provider that streams a terrain layer's .tri tiles (see README.md).
//
// A layer (codec.tiles.terrain, `tri-tile DEM -o DIR --terrain`) is Cesium's layer.json
// plus our own "tri" key listing `{z}/{x}/{y}.tri` tiles: each a (T+1) x (T+1) grid of
// heights in metres, row 0 north, on Cesium's geographic tiling scheme (TMS y). Each tile
// is decoded by tri.js and handed to Cesium as the QuantizedMeshTerrainData that the
// layer's .terrain tile would have given: the same vertices and triangles, u/v/height
// quantized to 0..32767. Cesium is not imported: the caller passes its namespace
// (`options.Cesium`, or the page's global `Cesium`).
import { decodeMesh, readHeader } from './tri.js';

/** The largest quantized u, v and height (quantized-mesh's 15 bits). */
export const QUANTIZED_MAX = 32767;

/** Heightmap width that CesiumTerrainProvider estimates geometric error for: the same
 * estimate here makes both providers refine to the same tiles in the same view. */
const ESTIMATE_WIDTH = 65;

/**
 * The quantized-mesh form of a decoded tile mesh (tri.js `decodeMesh`; `step`, `offset`
 * of its header), as codec.tiles.terrain writes the tile's .terrain: vertex i at grid
 * column x, row y (row 0 north) becomes u = x * 32767 / (width - 1) and v = (height - 1 -
 * y) * 32767 / (height - 1), rounded half up. Its height offset + step * c (c: its coded
 * integer) stays exact: quantized height (c - cmin) * spread, spread = floor(32767 /
 * (cmax - cmin)), so minimumHeight .. maximumHeight span at most twice the tile's heights
 * (codec.tiles.terrain picks steps so that a tile spans at most 32767). Triangles come out counter-clockwise seen from above (u
 * east, v north), as Cesium draws front faces. Edge lists (west, east sorted south to
 * north; south, north west to east) are the vertices on each border, where Cesium hangs
 * its skirts.
 */
export function quantizeTile(mesh, { step, offset }) {
  const { width, height, points, values, coded, triangles } = mesh;
  if (mesh.channels !== 1) throw new Error(`a terrain tile has one channel of heights, not ${mesh.channels}`);
  if (width < 2 || height < 2) throw new Error(`a ${width}x${height} terrain tile has no triangles`);
  const count = points.length / 2;
  let lo = Infinity;
  let hi = -Infinity;
  for (let i = 0; i < count; i++) {
    if (!Number.isFinite(values[i])) throw new Error(`terrain tile vertex ${i} has height ${values[i]}`);
    if (coded[i] < lo) lo = coded[i];
    if (coded[i] > hi) hi = coded[i];
  }
  if (hi - lo > QUANTIZED_MAX) {
    throw new Error(`the tile's heights span ${hi - lo} steps of ${step}, over quantized-mesh's ${QUANTIZED_MAX}: not a tile of codec.tiles.terrain`);
  }
  const spread = Math.floor(QUANTIZED_MAX / Math.max(hi - lo, 1));
  const quantizedVertices = new Uint16Array(3 * count);
  for (let i = 0; i < count; i++) {
    // x * 32767 / (width - 1) rounded half up, in integers (as the writer rounds)
    quantizedVertices[i] = Math.floor((2 * points[2 * i] * QUANTIZED_MAX + width - 1) / (2 * (width - 1)));
    quantizedVertices[count + i] = Math.floor((2 * (height - 1 - points[2 * i + 1]) * QUANTIZED_MAX + height - 1) / (2 * (height - 1)));
    quantizedVertices[2 * count + i] = (coded[i] - lo) * spread;
  }
  const minimumHeight = offset + lo * step;
  const maximumHeight = minimumHeight + (QUANTIZED_MAX / spread) * step;
  const IndexArray = count >= 65536 ? Uint32Array : Uint16Array;  // Cesium's IndexDatatype rule
  const indices = new IndexArray(triangles.length);
  // tri.js turns its triangles counter-clockwise in image coordinates (y down): flipping
  // y to north up turns them clockwise, so two corners swap
  for (let k = 0; k < triangles.length; k += 3) {
    indices[k] = triangles[k];
    indices[k + 1] = triangles[k + 2];
    indices[k + 2] = triangles[k + 1];
  }
  const edge = (onEdge, key) => {
    const list = [];
    for (let i = 0; i < count; i++) if (onEdge(points[2 * i], points[2 * i + 1])) list.push(i);
    list.sort((a, b) => quantizedVertices[key + a] - quantizedVertices[key + b]);
    return IndexArray.from(list);
  };
  return {
    quantizedVertices, indices, minimumHeight, maximumHeight,
    westIndices: edge((x) => x === 0, count),
    southIndices: edge((x, y) => y === height - 1, 0),
    eastIndices: edge((x) => x === width - 1, count),
    northIndices: edge((x, y) => y === 0, 0),
  };
}

/** Tile ranges [level, startX, startY, endX, endY] of layer.json's `available`, with y
 * counted from the north as Cesium's tiling scheme counts it (layer.json's are TMS). */
export function availableRanges(available) {
  if (!Array.isArray(available)) throw new Error('layer.json has no "available" list of tile ranges per level');
  const out = [];
  available.forEach((ranges, level) => {
    const rows = 1 << level;  // the geographic scheme's tiles in y at this level
    for (const r of ranges) {
      for (const key of ['startX', 'startY', 'endX', 'endY']) {
        if (!Number.isInteger(r[key])) throw new Error(`layer.json: available[${level}] has a range without an integer ${key}`);
      }
      out.push([level, r.startX, rows - 1 - r.endY, r.endX, rows - 1 - r.startY]);
    }
  });
  return out;
}

/** The URL of tile (level, x, y) (y from the north) from a `{z}/{x}/{y}.tri` template. */
export function tileUrl(template, level, x, y, version = '') {
  const tmsY = (1 << level) - 1 - y;
  return template.replaceAll('{z}', level).replaceAll('{x}', x).replaceAll('{y}', tmsY)
    .replaceAll('{version}', version);
}

/** Check the parts of layer.json this provider reads; returns its .tri tile templates. */
function triTemplates(layer) {
  if (layer.projection !== undefined && layer.projection !== 'EPSG:4326') {
    throw new Error(`layer.json: projection ${layer.projection}: the .tri provider reads EPSG:4326 layers only`);
  }
  if (layer.scheme !== undefined && layer.scheme !== 'tms') {
    throw new Error(`layer.json: scheme ${layer.scheme}: the .tri provider reads TMS layers only`);
  }
  const tiles = layer.tri && layer.tri.tiles;
  if (!Array.isArray(tiles) || tiles.length === 0 || !tiles.every((t) => typeof t === 'string')) {
    throw new Error('layer.json has no "tri": {"tiles": [...]} key: not a .tri terrain layer (write it with tri-tile --terrain)');
  }
  return tiles;
}

/** Unit normals of the vertices (area-weighted face normals in Earth-fixed x, y, z),
 * oct-encoded as Cesium's octvertexnormals extension is: two bytes a vertex. */
function octNormals(Cesium, positions, indices) {
  const { Cartesian2, Cartesian3, AttributeCompression } = Cesium;
  const sums = positions.map(() => new Cartesian3());
  const ab = new Cartesian3();
  const ac = new Cartesian3();
  const face = new Cartesian3();
  for (let k = 0; k < indices.length; k += 3) {
    const [a, b, c] = [indices[k], indices[k + 1], indices[k + 2]];
    Cartesian3.subtract(positions[b], positions[a], ab);
    Cartesian3.subtract(positions[c], positions[a], ac);
    Cartesian3.cross(ab, ac, face);
    for (const i of [a, b, c]) Cartesian3.add(sums[i], face, sums[i]);
  }
  const out = new Uint8Array(2 * positions.length);
  const oct = new Cartesian2();
  sums.forEach((sum, i) => {
    // a vertex of no triangle (or of flat ones only) points up, as the ellipsoid's normal
    const normal = Cartesian3.magnitudeSquared(sum) > 0 ? Cartesian3.normalize(sum, sum) : Cartesian3.normalize(positions[i], sum);
    AttributeCompression.octEncode(normal, oct);
    out[2 * i] = oct.x;
    out[2 * i + 1] = oct.y;
  });
  return out;
}

/** A horizon occlusion point for a tile too wide to have one (a quarter of the globe and
 * more: the level 0 and 1 tiles): 1000 radii out over the tile's centre, hidden by the
 * ellipsoid only from right behind it, where the tile is out of sight anyway. */
function farPoint(Cesium, ellipsoid, centre) {
  const scaled = ellipsoid.transformPositionToScaledSpace(centre, new Cesium.Cartesian3());
  return Cesium.Cartesian3.multiplyByScalar(Cesium.Cartesian3.normalize(scaled, scaled), 1000, scaled);
}

/**
 * Terrain from a layer's .tri tiles. Make one with `TriTerrainProvider.fromUrl`; Cesium
 * calls the rest (the TerrainProvider interface).
 */
export class TriTerrainProvider {
  /**
   * @param {object} options `Cesium` (namespace), `resource` (Cesium.Resource of the
   *   layer's directory), `layer` (parsed layer.json), and optional `ellipsoid`,
   *   `credit`, `requestVertexNormals` (compute normals, for lighting).
   */
  constructor({ Cesium, resource, layer, ellipsoid, credit, requestVertexNormals = false }) {
    this._Cesium = Cesium;
    this._resource = resource;
    this._templates = triTemplates(layer);
    this._version = layer.version === undefined ? '' : String(layer.version);
    this._tilingScheme = new Cesium.GeographicTilingScheme({
      numberOfLevelZeroTilesX: 2, numberOfLevelZeroTilesY: 1, ellipsoid: ellipsoid ?? Cesium.Ellipsoid.default,
    });
    const ranges = availableRanges(layer.available);
    this._availability = new Cesium.TileAvailability(this._tilingScheme, layer.available.length);
    for (const [level, x0, y0, x1, y1] of ranges) this._availability.addAvailableTileRange(level, x0, y0, x1, y1);
    this._levelZeroMaximumGeometricError = Cesium.TerrainProvider.getEstimatedLevelZeroGeometricErrorForAHeightmap(
      this._tilingScheme.ellipsoid, ESTIMATE_WIDTH, this._tilingScheme.getNumberOfXTilesAtLevel(0));
    this._errorEvent = new Cesium.Event();
    this._credit = typeof credit === 'string' ? new Cesium.Credit(credit) : credit;
    this._requestVertexNormals = requestVertexNormals;
    this._occluder = new Cesium.EllipsoidalOccluder(this._tilingScheme.ellipsoid);
  }

  /** Read `url`/layer.json (url: the layer's directory, a string or Cesium.Resource). */
  static async fromUrl(url, options = {}) {
    const Cesium = options.Cesium ?? globalThis.Cesium;
    if (!Cesium || !Cesium.QuantizedMeshTerrainData) {
      throw new Error('TriTerrainProvider needs Cesium: pass options.Cesium (import * as Cesium from "cesium")');
    }
    const resource = Cesium.Resource.createIfNeeded(await url);
    resource.appendForwardSlash();
    const json = resource.getDerivedResource({ url: 'layer.json' });
    let layer;
    try {
      layer = await json.fetchJson();
    } catch (error) {  // Cesium rejects with a RequestErrorEvent: say what failed
      throw new Error(`${json.url}: ${error.statusCode ? `HTTP ${error.statusCode}` : error.message ?? error}`);
    }
    if (!layer) throw new Error(`${json.url}: empty`);
    return new TriTerrainProvider({ ...options, Cesium, resource, layer });
  }

  get errorEvent() { return this._errorEvent; }
  get credit() { return this._credit; }
  get tilingScheme() { return this._tilingScheme; }
  get availability() { return this._availability; }
  get hasWaterMask() { return false; }
  get hasVertexNormals() { return this._requestVertexNormals; }

  getLevelMaximumGeometricError(level) {
    return this._levelZeroMaximumGeometricError / (1 << level);
  }

  getTileDataAvailable(x, y, level) {
    return this._availability.isTileAvailable(level, x, y);
  }

  /** Availability is all in layer.json: nothing to load. */
  loadTileDataAvailability() {
    return undefined;
  }

  /** The tile's terrain data, or undefined when Cesium's request scheduler says later. */
  requestTileGeometry(x, y, level, request) {
    const template = this._templates[(x + y + level) % this._templates.length];
    const promise = this._resource.getDerivedResource({
      url: tileUrl(template, level, x, y, this._version), request,
    }).fetchArrayBuffer();
    if (!promise) return undefined;
    return promise.then((buffer) => this.terrainData(new Uint8Array(buffer), x, y, level));
  }

  /** A Cesium.QuantizedMeshTerrainData of the .tri bytes of tile (x, y, level). */
  terrainData(bytes, x, y, level) {
    const C = this._Cesium;
    const tile = quantizeTile(decodeMesh(bytes, { strict: true }), readHeader(bytes));
    const ellipsoid = this._tilingScheme.ellipsoid;
    const rectangle = this._tilingScheme.tileXYToRectangle(x, y, level);
    const count = tile.quantizedVertices.length / 3;
    const heightScale = (tile.maximumHeight - tile.minimumHeight) / QUANTIZED_MAX;
    const positions = new Array(count);
    for (let i = 0; i < count; i++) {
      positions[i] = C.Cartesian3.fromRadians(
        rectangle.west + (tile.quantizedVertices[i] / QUANTIZED_MAX) * rectangle.width,
        rectangle.south + (tile.quantizedVertices[count + i] / QUANTIZED_MAX) * rectangle.height,
        tile.minimumHeight + tile.quantizedVertices[2 * count + i] * heightScale, ellipsoid);
    }
    const boundingSphere = C.BoundingSphere.fromPoints(positions);
    const horizonOcclusionPoint = this._occluder.computeHorizonCullingPointPossiblyUnderEllipsoid(
      boundingSphere.center, positions, tile.minimumHeight) ?? farPoint(C, ellipsoid, boundingSphere.center);
    const skirtHeight = this.getLevelMaximumGeometricError(level) * 5;  // as CesiumTerrainProvider
    return new C.QuantizedMeshTerrainData({
      ...tile,
      boundingSphere,
      orientedBoundingBox: C.OrientedBoundingBox.fromRectangle(rectangle, tile.minimumHeight, tile.maximumHeight, ellipsoid),
      horizonOcclusionPoint,
      encodedNormals: this._requestVertexNormals ? octNormals(C, positions, tile.indices) : undefined,
      westSkirtHeight: skirtHeight, southSkirtHeight: skirtHeight,
      eastSkirtHeight: skirtHeight, northSkirtHeight: skirtHeight,
      childTileMask: this._availability.computeChildMaskForTile(level, x, y),
    });
  }
}
