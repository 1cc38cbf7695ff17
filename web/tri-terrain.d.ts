// Types of tri-terrain.js, the CesiumJS terrain provider of .tri terrain layers (see README.md).
import type { Mesh } from './tri.js';

/** The largest quantized u, v and height: 32767. */
export const QUANTIZED_MAX: number;

type IndexArray = Uint16Array | Uint32Array;

/** What QuantizedMeshTerrainData takes of a tile, from its decoded mesh. */
export interface QuantizedTile {
  /** u (west 0 .. east 32767), v (south 0 .. north 32767), height (min 0 .. max 32767),
   * each for every vertex, one after the other. */
  quantizedVertices: Uint16Array;
  /** Three vertex indices a triangle, counter-clockwise seen from above. */
  indices: IndexArray;
  /** The heights quantized 0 and 32767 stand for (they may span up to twice the tile's). */
  minimumHeight: number;
  maximumHeight: number;
  /** The vertices on each border: west and east south to north, south and north west to east. */
  westIndices: IndexArray;
  southIndices: IndexArray;
  eastIndices: IndexArray;
  northIndices: IndexArray;
}

/** The quantized-mesh form of one tile's mesh (one channel of heights in metres), as its
 * .terrain holds it: heights `offset + step * coded` (`readHeader`'s step and offset),
 * exact; a tile spanning over 32767 steps is refused. */
export function quantizeTile(mesh: Mesh, header: { step: number; offset: number }): QuantizedTile;

/** layer.json's `available` as [level, startX, startY, endX, endY] with y counted from the
 * north (Cesium's tiling scheme), not from the south (TMS). */
export function availableRanges(available: { startX: number; startY: number; endX: number; endY: number }[][]): number[][];

/** The URL of tile (level, x, y), y from the north, from a `{z}/{x}/{y}.tri` template (TMS y). */
export function tileUrl(template: string, level: number, x: number, y: number, version?: string): string;

export interface TriTerrainOptions {
  /** The Cesium namespace (`import * as Cesium from 'cesium'`); default: the page's global `Cesium`. */
  Cesium?: any;
  /** Default: Cesium's default ellipsoid (WGS84). */
  ellipsoid?: any;
  credit?: string | any;
  /** Compute vertex normals (for lighting): `hasVertexNormals` is then true. */
  requestVertexNormals?: boolean;
}

/** A Cesium TerrainProvider over a layer's .tri tiles. */
export class TriTerrainProvider {
  constructor(options: TriTerrainOptions & { Cesium: any; resource: any; layer: object });
  /** Read `url`/layer.json; `url` is the layer's directory (string or Cesium.Resource). */
  static fromUrl(url: string | any | Promise<string | any>, options?: TriTerrainOptions): Promise<TriTerrainProvider>;
  readonly errorEvent: any;
  readonly credit: any;
  /** Cesium.GeographicTilingScheme, two root tiles. */
  readonly tilingScheme: any;
  /** Cesium.TileAvailability from layer.json's `available`. */
  readonly availability: any;
  readonly hasWaterMask: false;
  readonly hasVertexNormals: boolean;
  getLevelMaximumGeometricError(level: number): number;
  getTileDataAvailable(x: number, y: number, level: number): boolean;
  loadTileDataAvailability(x: number, y: number, level: number): undefined;
  /** A promise of the tile's Cesium.QuantizedMeshTerrainData, or undefined when Cesium's
   * request scheduler asks to try later. */
  requestTileGeometry(x: number, y: number, level: number, request?: any): Promise<any> | undefined;
  /** The Cesium.QuantizedMeshTerrainData of a tile's .tri bytes. */
  terrainData(bytes: Uint8Array, x: number, y: number, level: number): any;
}
