#!/usr/bin/env python3
"""Terrain layers for CesiumJS at equal maximum error: bytes, true error and speed.

Four pipelines code the very same per-tile height grids of one layer (Cesium's geographic
tiling, (T+1)^2 heights a tile, level z held to e * 2**(Z - z)):

(a) ``.tri``: the layer's own ``z/x/y.tri`` files (`codec.tiles.terrain`);
(b) ``.terrain``: the quantized-mesh files the same writer makes of the same meshes;
(c) pydelatin + quantized-mesh-encoder, gzip: ``Delatin(heights, max_error=e_z)`` on
    every tile, ``rescale_positions`` and ``quantized_mesh_encoder.encode``, as their
    READMEs show (the pipeline people use today); its tiles do not share edge vertices;
(d) Cesium's heightmap-1.0: 65 x 65 uint16 little-endian (h + 1000) * 5, a child mask and
    a one-byte water mask, gzip; its error is fixed by its resolution, so its layer is cut
    at the coarsest finest level L that meets the bound (and its error at Z is shown).

Every error is measured on what was written, decoded (`codec.decode` for .tri,
quantized-mesh-tile for .terrain, Cesium's own triangle rule for heightmaps) against the
height grids; cracks are the largest height difference two neighbours of one level draw
on their shared edge. Speed: tiles a second, serially and on a 2-worker Dask LocalCluster
(the same bytes checked). Writes docs/bench_terrain.md and docs/terrain-bytes.png (and
docs/terrain-globe.png through T2's screenshot script, when it exists).

    nice .venv/bin/python tools/bench_terrain.py            # jacksboro + a 2049^2 DEM
    nice .venv/bin/python tools/bench_terrain.py --quick    # jacksboro, < 3 minutes
"""
import argparse
import datetime
import gzip
import io
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import matplotlib.cbook
import matplotlib.pyplot as plt
import matplotlib.ticker
import numba
import numpy as np

import bench_common as bc
from bench_common import codec

BOUNDS = (1.0, 2.0, 5.0)  # metres, at the layer's finest level
QUICK_BOUNDS = [2.0]
HEIGHTMAP_SIDE = 65  # Cesium's heightmap-1.0 tiles: 65 x 65 heights, shared edges
HEIGHTMAP_SCALE, HEIGHTMAP_OFFSET = 5.0, 1000.0  # stored (h + 1000) * 5 as uint16
QM_MAX = 32767  # quantized-mesh u, v and heights run 0..32767 over the tile
ARCSEC = 1.0 / 3600.0
GZIP_LEVEL = 9
DASK_WORKERS = 2
SESSIONS = 3  # sessions sharing the machine when the docs were measured (said beside times)
AS_USED = "(c) pydelatin + qm-encoder, max_error = bound"
PEER = "(c*) pydelatin + qm-encoder held to the bound"  # the ratios' and targets' reference
CRACK_TOLERANCE = 1e-3  # metres: float32 header rounding, not a crack


# ------------------------------------------------------------------------------ DEMs

@dataclass
class Dem:
    """A DEM in EPSG:4326: ``heights`` (row 0 north) and the affine of its pixel corners
    in rasterio's order, ``(dlon, 0, west, 0, -dlat, north)`` (a `codec.metadata.Georef`
    transform)."""
    name: str
    heights: np.ndarray
    transform: tuple
    about: str

    @property
    def bounds(self):
        """[west, south, east, north]: the outer pixel edges (GDAL's extent, degrees)."""
        dlon, _, west, _, mdlat, north = self.transform
        h, w = self.heights.shape
        return [west, north + mdlat * h, west + dlon * w, north]

    @property
    def georef(self):
        from codec.metadata import MODEL_GEOGRAPHIC, Georef
        return Georef(tuple(self.transform), epsg=4326, model=MODEL_GEOGRAPHIC)


def metres(degrees, latitude=None):
    """A spacing in degrees as metres on a 6371 km sphere (of longitude at ``latitude``)."""
    out = degrees * np.pi / 180 * 6371e3
    return out if latitude is None else out * np.cos(np.radians(latitude))


def jacksboro_dem():
    """matplotlib's jacksboro_fault_dem.npz with its own georeferencing: 3 arc-second
    (SRTM-3) samples near Jacksboro, Tennessee. Its 'ymin' is the north edge."""
    npz = matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz")
    heights = npz["elevation"].astype(np.float32)
    dx, dy = float(npz["dx"]), float(npz["dy"])
    transform = (dx, 0.0, float(npz["xmin"]), 0.0, -dy, float(npz["ymin"]))
    return Dem("jacksboro", heights, transform,
               f"matplotlib's jacksboro_fault_dem.npz, {heights.shape[1]}x{heights.shape[0]} "
               f"int16 m, {dx * 3600:.0f}\" samples ({metres(dx, 36.6):.0f} m x "
               f"{metres(dy):.0f} m; its own georeferencing: lon {transform[2]:.3f}.., lat "
               f"..{transform[5]:.3f})")


def smooth_noise(size, spacing, rng):
    """Value noise in [-1, 1]: a random lattice every ``spacing`` samples, smoothstep
    interpolated (no creases at the lattice lines, as bilinear noise has)."""
    n = size // spacing + 2
    lattice = rng.uniform(-1.0, 1.0, (n, n))
    i, f = np.divmod(np.arange(size), spacing)
    t = f / spacing
    t = t * t * (3 - 2 * t)
    rows = lattice[i] * (1 - t)[:, None] + lattice[i + 1] * t[:, None]
    return rows[:, i] * (1 - t)[None] + rows[:, i + 1] * t[None]


RIDGED_ZOOM = 13  # the ridged DEM's samples are level 13's at T = 64: 1.236"


def ridged_dem(size=2049, seed=7, spacing_deg=180.0 / (2 ** RIDGED_ZOOM * 64)):
    """A ridged multifractal (Musgrave's: each octave's ridges weighted by the one
    before, persistence 0.6) of ``size``^2 samples ``spacing_deg`` apart (by default level 13's at T = 64,
    so that the layer's grids are its samples, not a resampling), about 2400 m of relief,
    rough detail down to 2-sample spacing; placed in the Alps, straddling tile edges."""
    rng = np.random.default_rng(seed)
    z = np.zeros((size, size))
    weight = np.ones((size, size))
    spacing, amp = 256, 1.0  # ridges ~7 km apart; median slope 23 degrees
    while spacing >= 2:
        signal = (1.0 - np.abs(smooth_noise(size, spacing, rng))) ** 2 * weight
        z += amp * signal
        weight = np.clip(2.0 * signal, 0.0, 1.0)
        spacing, amp = spacing // 2, amp * 0.6
    z = 400.0 + 2400.0 * (z - z.min()) / (z.max() - z.min())
    west, north = 7.03125 - 0.31, 45.703125 + 0.27
    return Dem(f"ridged-{size}", z.astype(np.float32),
               (spacing_deg, 0.0, west, 0.0, -spacing_deg, north),
               f"synthetic ridged multifractal, {size}x{size} float32, "
               f"{spacing_deg / ARCSEC:.3f}\" samples ({metres(spacing_deg, 45.5):.0f} m x "
               f"{metres(spacing_deg):.0f} m), 400..2800 m, lon {west:.3f}.., lat ..{north:.3f}")


# ------------------------------------------------------------------- the layer's grids

def tile_rect(z, x, y):
    """(west, south, east, north) of Cesium's geographic tile (z, x, y), TMS y."""
    step = 180.0 / 2 ** z
    return (-180.0 + x * step, -90.0 + y * step, -180.0 + (x + 1) * step, -90.0 + (y + 1) * step)


def tiles_meeting(bounds, z):
    """Tiles (x, y) of level z that meet ``bounds`` (level 0: both roots)."""
    if z == 0:
        return [(0, 0), (1, 0)]
    step = 180.0 / 2 ** z
    west, south, east, north = bounds
    xs = range(int((west + 180) // step), min(2 ** (z + 1) - 1, int((east + 180) // step)) + 1)
    ys = range(int((south + 90) // step), min(2 ** z - 1, int((north + 90) // step)) + 1)
    return [(x, y) for x in xs for y in ys]


@dataclass
class LayerGrids:
    """The heights every pipeline codes: ``grids[(z, x, y)]``, (T+1)^2, row 0 north."""
    tile: int
    max_zoom: int
    bounds: list
    grids: dict
    source: str

    def max_error(self, bound, z):
        return bound * 2.0 ** (self.max_zoom - z)

    def level(self, z):
        return sorted(k for k in self.grids if k[0] == z)


# ---------------------------------------------------------------------------- peers

def gz(data):
    return gzip.compress(data, compresslevel=GZIP_LEVEL, mtime=0)


def first_use_order(positions, triangles):
    """Vertices renumbered in the order the triangles first use them, which
    quantized-mesh's high-water-mark index code assumes (quantized-mesh-encoder does
    not reorder; out of order, the codes wrap modulo 2**16 and gzip badly)."""
    flat = triangles.ravel()
    _, first = np.unique(flat, return_index=True)
    order = flat[np.sort(first)]
    renumber = np.empty(len(positions), np.int64)
    renumber[order] = np.arange(len(order))
    return positions[order], renumber[triangles]


def delatin_mesh(grid, rect, max_error, reorder):
    """pydelatin's mesh of one tile grid as quantized-mesh-encoder's input, the way its
    README pairs them (``rescale_positions`` to the tile): float32 positions, triangles,
    the vertices in first-use order when ``reorder``."""
    import pydelatin
    from pydelatin.util import rescale_positions
    tin = pydelatin.Delatin(np.asarray(grid, np.float64), max_error=max_error)
    # Delatin's y counts rows up from the last (south): x, y scale straight to lon, lat
    positions, triangles = rescale_positions(tin.vertices, rect), tin.triangles
    if reorder:
        positions, triangles = first_use_order(positions, triangles)
    return positions, triangles.astype(np.uint32)


def qm_encode(positions, triangles, rect):
    import quantized_mesh_encoder
    out = io.BytesIO()
    with np.errstate(divide="ignore", invalid="ignore"):  # its occlusion point of a flat tile
        quantized_mesh_encoder.encode(out, positions, triangles, bounds=rect)
    return gz(out.getvalue())


def delatin_tile(grid, rect, max_error, reorder):
    """(c): pydelatin + quantized-mesh-encoder as people use them, gzip."""
    return qm_encode(*delatin_mesh(grid, rect, max_error, reorder), rect)


def written_error(grid, positions, triangles, rect):
    """The error of the tile quantized-mesh-encoder writes of ``positions``: its own u, v,
    h quantization (``np.interp`` then truncation to int16) drawn linearly."""
    west, south, east, north = rect
    tile = grid.shape[0] - 1
    u = np.interp(positions[:, 0], (west, east), (0, QM_MAX)).astype(np.int16)
    v = np.interp(positions[:, 1], (south, north), (0, QM_MAX)).astype(np.int16)
    lo, hi = float(positions[:, 2].min()), float(positions[:, 2].max())
    h = np.interp(positions[:, 2], (lo, hi), (0, QM_MAX)).astype(np.int16)
    drawn = draw_triangles(u / QM_MAX * tile, tile - v / QM_MAX * tile,
                           lo + h / QM_MAX * (hi - lo), triangles, tile + 1)
    return float(np.nanmax(np.abs(drawn - grid)))


TIGHTEN_ROUNDS = 8


def delatin_bounded_level(grids, rects, max_error):
    """(c*) one level held to the bound: one pydelatin ``max_error`` for the whole level
    (so that neighbours still pick the same edge vertices), tightened until every tile as
    written (quantized-mesh's u, v, h rounding included) is within the level's bound."""
    target = max_error
    for _ in range(TIGHTEN_ROUNDS):
        meshes = [delatin_mesh(g, r, target, True) for g, r in zip(grids, rects)]
        err = max(written_error(g, *m, r) for g, m, r in zip(grids, meshes, rects))
        if err <= max_error:
            break
        target -= (err - max_error) + 0.01 * max_error
    return [qm_encode(*m, r) for m, r in zip(meshes, rects)]


def heightmap_samples(layer, z, x, y):
    """The 65 x 65 heights of heightmap tile (z, x, y) taken from the layer's grids:
    its own level's grid decimated when z <= Z, else a block of its level-Z ancestor's.
    Needs T / 64 a power of two (every heightmap sample is then a grid sample)."""
    t, side = layer.tile, HEIGHTMAP_SIDE - 1
    k = z - layer.max_zoom
    if k <= 0:
        return layer.grids[(z, x, y)][::t // side, ::t // side]
    grid = layer.grids[(layer.max_zoom, x >> k, y >> k)]
    span = t >> k  # grid samples a heightmap tile spans
    col = x - ((x >> k) << k)
    row = (1 << k) - 1 - (y - ((y >> k) << k))  # blocks counted from the north
    return grid[row * span:(row + 1) * span + 1:span // side,
                col * span:(col + 1) * span + 1:span // side]


def heightmap_tile(heights, child_mask):
    """(d): heightmap-1.0 bytes: uint16 LE (h + 1000) * 5, child mask, 1-byte water
    mask (all land), gzip."""
    coded = np.clip(np.rint((np.asarray(heights, np.float64) + HEIGHTMAP_OFFSET)
                            * HEIGHTMAP_SCALE), 0, 65535).astype("<u2")
    return gz(coded.tobytes() + bytes([child_mask, 0]))


def layer_tiles(layer, z):
    """{(x, y)} of level z: the layer's own, or past Z the tiles meeting its bounds."""
    if z <= layer.max_zoom:
        return {k[1:] for k in layer.level(z)}
    k = z - layer.max_zoom
    return {(x, y) for x, y in tiles_meeting(layer.bounds, z)
            if (layer.max_zoom, x >> k, y >> k) in layer.grids}


def heightmap_layer(layer, finest, client=None):
    """A heightmap layer with levels 0..``finest``: ``{(z, x, y): bytes}``, and the CPU
    and wall seconds of its tiles' encoding (one task a tile on ``client``)."""
    levels = [layer_tiles(layer, z) for z in range(finest + 1)]
    keys, args = [], []
    for z, tiles in enumerate(levels):
        below = levels[z + 1] if z < finest else set()
        for x, y in sorted(tiles):
            mask = sum(bit for bit, (dx, dy) in zip((1, 2, 4, 8), ((0, 0), (1, 0), (0, 1), (1, 1)))
                       if (2 * x + dx, 2 * y + dy) in below)
            keys.append((z, x, y))
            args.append((heightmap_samples(layer, z, x, y), mask))
    files, cpu, wall = encode_all(heightmap_tile, args, client)
    return dict(zip(keys, files)), cpu, wall


def heightmap_heights(data):
    """Decoded heights (65 x 65, row 0 north) of a heightmap-1.0 tile."""
    raw = gzip.decompress(data)
    coded = np.frombuffer(raw[:2 * HEIGHTMAP_SIDE ** 2], "<u2").astype(np.float64)
    return (coded / HEIGHTMAP_SCALE - HEIGHTMAP_OFFSET).reshape(HEIGHTMAP_SIDE, HEIGHTMAP_SIDE)


def cesium_heightmap_height(heights, fx, fy):
    """Cesium's HeightmapTerrainData.interpolateHeight at fractional sample positions
    ``fx`` (from the west) and ``fy`` (from the south): the quad's two triangles split
    south-west to north-east, as its tessellator draws them."""
    n = heights.shape[0]
    wi = np.minimum(fx.astype(int), n - 2)
    si = np.minimum(fy.astype(int), n - 2)
    dx, dy = fx - wi, fy - si
    south, north = n - 1 - si, n - 2 - si  # rows from the north
    sw, se = heights[south, wi], heights[south, wi + 1]
    nw, ne = heights[north, wi], heights[north, wi + 1]
    return np.where(dy < dx, sw + dx * (se - sw) + dy * (ne - se),
                    sw + dx * (ne - nw) + dy * (nw - sw))


def heightmap_surface(layer, tiles, finest, z, x, y):
    """What a heightmap layer cut at level ``finest`` shows at the grid points of
    layer tile (z, x, y) (NaN where it has no tile)."""
    t, side = layer.tile, HEIGHTMAP_SIDE - 1
    out = np.full((t + 1, t + 1), np.nan)
    k = finest - z
    i = np.arange(t + 1)
    if k <= 0:  # one heightmap tile holds this tile: positions in its samples
        m = 1 << -k
        ox, oy = x - ((x >> -k) << -k), y - ((y >> -k) << -k)
        fx = (ox * t + i) * side / (t * m)
        fy = (oy * t + (t - i)) * side / (t * m)
        heights = heightmap_heights(tiles[(finest, x >> -k, y >> -k)])
        return cesium_heightmap_height(heights, fx[None, :], fy[:, None])
    m = 1 << k
    span = t // m
    for c in range(m):
        for r in range(m):  # r: heightmap block from the south
            key = (finest, x * m + c, y * m + r)
            if key not in tiles:
                continue
            cols = np.arange(c * span, (c + 1) * span + 1)
            rows = np.arange(t - (r + 1) * span, t - r * span + 1)  # from the north
            fx = (cols - c * span) * side / span
            fy = (t - rows - r * span) * side / span
            out[np.ix_(rows, cols)] = cesium_heightmap_height(
                heightmap_heights(tiles[key]), fx[None, :], fy[:, None])
    return out


# ------------------------------------------------------------------- decoded surfaces

@numba.njit(cache=True)
def _draw_triangles(x, y, h, faces, size):  # pragma: no cover (numba)
    out = np.full((size, size), np.nan)
    for t in range(faces.shape[0]):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        area = (x[b] - x[a]) * (y[c] - y[a]) - (x[c] - x[a]) * (y[b] - y[a])
        if area == 0.0:
            continue
        tol = 1e-9 * abs(area)
        i0 = max(0, int(np.ceil(min(x[a], x[b], x[c]) - 1e-6)))
        i1 = min(size - 1, int(np.floor(max(x[a], x[b], x[c]) + 1e-6)))
        j0 = max(0, int(np.ceil(min(y[a], y[b], y[c]) - 1e-6)))
        j1 = min(size - 1, int(np.floor(max(y[a], y[b], y[c]) + 1e-6)))
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                wa = ((x[b] - i) * (y[c] - j) - (x[c] - i) * (y[b] - j)) / area
                wb = ((x[c] - i) * (y[a] - j) - (x[a] - i) * (y[c] - j)) / area
                wc = 1.0 - wa - wb
                if min(wa, wb, wc) * abs(area) >= -tol:
                    out[j, i] = wa * h[a] + wb * h[b] + wc * h[c]
    return out


def draw_triangles(x, y, h, faces, size):
    """Heights a triangle mesh draws at the grid points (i, j) of a ``size``-square grid,
    linear on each triangle (vertices at grid coordinates x = column, y = row); NaN
    where no triangle covers the point."""
    return _draw_triangles(np.asarray(x, np.float64), np.asarray(y, np.float64),
                           np.asarray(h, np.float64), np.asarray(faces, np.int64), size)


def qm_surface(data, tile, normals=False):
    """Heights a quantized-mesh tile (gzipped, as stored) draws at the (T+1)^2 grid
    points, read back by quantized-mesh-tile at its own quantized u, v, h (what Cesium
    draws); and its vertex count."""
    from quantized_mesh_tile.terrain import TerrainTile
    reader = TerrainTile()
    reader.fromBytesIO(io.BytesIO(gzip.decompress(data)), hasLighting=normals)
    u = np.array(reader.u, np.float64) / QM_MAX * tile
    v = np.array(reader.v, np.float64) / QM_MAX * tile
    lo, hi = reader.header["minimumHeight"], reader.header["maximumHeight"]
    h = lo + np.array(reader.h, np.float64) / QM_MAX * (hi - lo)
    # the high-water-mark codes are decoded modulo the index width, as Cesium's typed
    # arrays do (quantized-mesh-tile leaves them negative when out of first-use order)
    width = 2 ** 16 if len(u) <= 2 ** 16 else 2 ** 32
    faces = np.array(reader.indices, np.int64).reshape(-1, 3) % width
    qu, qv = np.array(reader.u), np.array(reader.v)
    edges = edge_lists(qu, qv, 0, QM_MAX)
    return Drawn(draw_triangles(u, tile - v, h, faces, tile + 1), len(u), edges)


@dataclass
class Drawn:
    """What a globe draws of one tile: heights at the grid points, vertex count, and the
    vertices on each edge (positions along it, for matching neighbours)."""
    heights: np.ndarray
    points: int = 0
    edges: dict = None


def edge_lists(x, y, low, high):
    """Sorted positions along each edge of the vertices on it (x = column, y counted
    from the south): west/east by y, south/north by x."""
    return {"w": sorted(y[x == low]), "e": sorted(y[x == high]),
            "s": sorted(x[y == low]), "n": sorted(x[y == high])}


def tri_surface(data):
    """The heights codec.decode draws from a .tri tile: its planes at every grid sample,
    rounded to the file's quantizer step (what the codec's targets are met on)."""
    heights = np.asarray(codec.decode(data), np.float64)
    return heights[:, :, 0] if heights.ndim == 3 else heights


def tri_mesh_surface(data):
    """The heights a globe draws from a .tri tile: its vertices and triangles
    (`codec.decode_mesh`) linear on each triangle, not rounded."""
    points, values, triangles = codec.decode_mesh(data, strict=True)
    side = codec.read_header(data).width
    x, y = points[:, 0], points[:, 1]
    return Drawn(draw_triangles(x, y, values[:, 0], triangles, side), len(points),
                 edge_lists(x, side - 1 - y, 0, side - 1))


@dataclass
class Measured:
    """One pipeline's layer at one bound: bytes per tile, error per level, cracks."""
    label: str
    data: dict                                   # (z, x, y) -> the tile's bytes
    finest: int
    errors: dict = field(default_factory=dict)   # z -> max |drawn - grid|
    over: dict = field(default_factory=dict)     # z -> worst error / that level's bound
    crack: float = 0.0                           # worst height gap on a shared edge
    uncovered: int = 0                           # grid points no triangle covers
    points: int = 0                              # vertices in all (meshes)
    raster_error: float = None                   # .tri: codec.decode's worst error / bound
    edges: tuple = (0, 0)                        # shared edges listing the same vertices

    @property
    def sizes(self):
        return np.array([len(v) for v in self.data.values()])


def measure(label, data, layer, bound, drawn, finest=None):
    """A `Measured` from each tile's bytes and `Drawn` (``drawn[(z, x, y)]``)."""
    m = Measured(label, data, layer.max_zoom if finest is None else finest)
    for key, d in drawn.items():
        z = key[0]
        err = np.abs(d.heights - layer.grids[key])
        m.uncovered += int(np.isnan(err).sum())
        worst = float(np.nanmax(err)) if np.isfinite(err).any() else 0.0
        m.errors[z] = max(m.errors.get(z, 0.0), worst)
        m.over[z] = max(m.over.get(z, 0.0), worst / layer.max_error(bound, z))
        m.points += d.points
    m.crack = crack({k: d.heights for k, d in drawn.items()})
    m.edges = matching_edges(drawn)
    return m


def crack(surfaces):
    """The largest height difference two same-level neighbours draw at their shared
    edge's grid points (0: they meet; a viewer hides the rest with skirts)."""
    worst = 0.0
    for (z, x, y), s in surfaces.items():
        east, north = surfaces.get((z, x + 1, y)), surfaces.get((z, x, y + 1))
        if east is not None:
            worst = max(worst, float(np.nanmax(np.abs(s[:, -1] - east[:, 0]))))
        if north is not None:
            worst = max(worst, float(np.nanmax(np.abs(s[0, :] - north[-1, :]))))
    return worst


def matching_edges(drawn):
    """(shared edges whose two tiles list the same vertices on them, shared edges)."""
    same = total = 0
    for (z, x, y), d in drawn.items():
        if d.edges is None:
            continue
        for other, mine, theirs in (((z, x + 1, y), "e", "w"), ((z, x, y + 1), "n", "s")):
            if other in drawn:
                total += 1
                same += d.edges[mine] == drawn[other].edges[theirs]
    return same, total


# ---------------------------------------------------------------------------- pipelines

def encode_all(fn, args, client=None):
    """``[fn(*a) for a in args]``, serially or as one Dask task each; with the CPU and
    wall seconds it took (CPU: this process's, so only meaningful serially)."""
    cpu, wall = time.process_time(), time.perf_counter()
    if client is None:
        out = [fn(*a) for a in args]
    else:
        futures = client.map(fn, *zip(*args), pure=False)
        out = client.gather(futures)
    return out, time.process_time() - cpu, time.perf_counter() - wall


def delatin_args(layer, bound, *reorder):
    return [(layer.grids[k], tile_rect(*k), layer.max_error(bound, k[0]), *reorder)
            for k in sorted(layer.grids)]


def heightmap_search(layer, bound):
    """The coarsest heightmap finest level L whose drawing of the level-Z grids is
    within ``bound``, with its `Measured` (L is at most Z + log2(T / 64), where every
    heightmap sample is a grid sample and only the 0.2 m height step is left)."""
    deepest = layer.max_zoom + int(np.log2(layer.tile // (HEIGHTMAP_SIDE - 1)))
    for finest in range(deepest + 1):
        m = heightmap_measured(layer, bound, finest)
        if m.errors[layer.max_zoom] <= bound or finest == deepest:
            return m


def heightmap_measured(layer, bound, finest):
    tiles = heightmap_layer(layer, finest)[0]
    surfaces = {k: Drawn(heightmap_surface(layer, tiles, finest, *k))
                for k in layer.level(layer.max_zoom)}
    return measure(f"(d) heightmap-1.0 to level {finest}", tiles, layer, bound, surfaces,
                   finest)


def layer_grids(dem, tile):
    """The layer's height grids from `codec.tiles.terrain.TerrainGrid` (the very heights
    its writer codes) and the TerrainGrid."""
    from codec.tiles.terrain import TerrainGrid
    grid = TerrainGrid(dem.heights, georef=dem.georef, tile=tile)
    grids = {(z, x, y): np.asarray(grid.heights(z, x, y), np.float32)
             for z in range(grid.max_zoom + 1) for x, y in grid.tiles(z)}
    return LayerGrids(tile, grid.max_zoom, list(grid.bounds), grids,
                      "codec.tiles.terrain.TerrainGrid"), grid


def read_layer(out_dir, keys, suffix):
    return {k: pathlib.Path(out_dir, str(k[0]), str(k[1]), f"{k[2]}{suffix}").read_bytes()
            for k in keys}


def tri_pipelines(layer, grid, bound, out_dir, client=None):
    """(a) and (b): the layer's writer on its TerrainGrid, timed; the .tri and .terrain
    bytes of every tile."""
    keys = sorted(layer.grids)
    from codec.tiles.terrain import write_terrain
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    cpu, wall = time.process_time(), time.perf_counter()
    write_terrain(grid, out_dir, max_error=bound, tile=layer.tile, scheduler=client)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    listed = json.loads(pathlib.Path(out_dir, "layer.json").read_text())["tri"]["maxError"]
    if not np.allclose(listed, [layer.max_error(bound, z) for z in range(layer.max_zoom + 1)]):
        raise RuntimeError(f"layer.json's maxError {listed} is not e * 2**(Z - z): the "
                           "pipelines would be held to different bounds")
    return read_layer(out_dir, keys, ".tri"), read_layer(out_dir, keys, ".terrain"), cpu, wall


@dataclass
class Timing:
    label: str
    tiles: int
    cpu: float
    wall: float
    dask_wall: float = None
    same_bytes: bool = None


def draw_all(fn, data, client=None, **options):
    """``{key: fn(bytes, **options)}`` for every tile, on ``client`` when given (the
    measuring, not timed)."""
    keys = list(data)
    if client is None:
        return {k: fn(data[k], **options) for k in keys}
    return dict(zip(keys, client.gather(client.map(fn, [data[k] for k in keys], pure=False,
                                                    **options))))


def run_bound(layer, grid, bound, workdir, client=None):
    """Every pipeline's `Measured` layer and serial `Timing` at one bound (``client``
    only decodes, after the timed serial runs)."""
    keys = sorted(layer.grids)
    out, timings = [], []
    tri, terrain, cpu, wall = tri_pipelines(layer, grid, bound, workdir / f"serial-{bound}")
    timings.append(Timing("(a)+(b) .tri and .terrain", len(keys), cpu, wall))
    m = measure("(a) .tri", tri, layer, bound, draw_all(tri_mesh_surface, tri, client))
    m.raster_error = max(float(np.abs(tri_surface(v) - layer.grids[k]).max()
                             / layer.max_error(bound, k[0])) for k, v in tri.items())
    out.append(m)
    out.append(measure("(b) .terrain (ours)", terrain, layer, bound,
                       draw_all(qm_surface, terrain, client, tile=layer.tile)))
    files, cpu, wall = encode_all(delatin_tile, delatin_args(layer, bound, True))
    timings.append(Timing("(c) pydelatin + quantized-mesh-encoder", len(keys), cpu, wall))
    delatin = dict(zip(keys, files))
    m = measure(AS_USED, delatin, layer, bound,
                draw_all(qm_surface, delatin, client, tile=layer.tile))
    out.append(m)
    raw, _, _ = encode_all(delatin_tile, delatin_args(layer, bound, False))
    # the same meshes as (c), only numbered as pydelatin leaves them: the same heights drawn
    out.append(Measured("(c) the same, vertices out of order (as the READMEs write)",
                        dict(zip(keys, raw)), layer.max_zoom, m.errors, m.over, m.crack,
                        m.uncovered, m.points, edges=m.edges))
    levels = [layer.level(z) for z in range(layer.max_zoom + 1)]
    per_level, cpu, wall = encode_all(delatin_bounded_level, [
        ([layer.grids[k] for k in ks], [tile_rect(*k) for k in ks], layer.max_error(bound, ks[0][0]))
        for ks in levels])
    timings.append(Timing(PEER, len(keys), cpu, wall))
    bounded = {k: f for ks, files in zip(levels, per_level) for k, f in zip(ks, files)}
    out.append(measure(PEER, bounded, layer, bound,
                       draw_all(qm_surface, bounded, client, tile=layer.tile)))
    hm = heightmap_search(layer, bound)
    out.append(hm)
    _, cpu, wall = heightmap_layer(layer, hm.finest)
    timings.append(Timing("(d) heightmap-1.0", len(hm.data), cpu, wall))
    if hm.finest != layer.max_zoom:
        same = heightmap_measured(layer, bound, layer.max_zoom)
        same.label = f"(d) heightmap-1.0 at the same levels (to {layer.max_zoom})"
        out.append(same)
    return out, timings, {"tri": tri, "terrain": terrain, "delatin": delatin, "heightmap": hm.data}


def dask_run(layer, grid, bound, workdir, client, serial, timings):
    """The same pipelines on the cluster: wall time and the same bytes as serially."""
    keys = sorted(layer.grids)
    tri, terrain, _, wall = tri_pipelines(layer, grid, bound, workdir / f"dask-{bound}", client)
    timings[0].dask_wall = wall
    timings[0].same_bytes = tri == serial["tri"] and terrain == serial["terrain"]
    files, _, wall = encode_all(delatin_tile, delatin_args(layer, bound, True), client)
    timings[1].dask_wall, timings[1].same_bytes = wall, dict(zip(keys, files)) == serial["delatin"]
    tiles, _, wall = heightmap_layer(layer, max(k[0] for k in serial["heightmap"]), client)
    timings[3].dask_wall, timings[3].same_bytes = wall, tiles == serial["heightmap"]


# ------------------------------------------------------------------------------ report

def summary(m, layer):
    """What the report needs of a `Measured` (JSON-ready)."""
    sizes = m.sizes
    finest = [len(v) for k, v in m.data.items() if k[0] == m.finest]
    return {"label": m.label, "finest": m.finest, "tiles": len(sizes),
            "median": float(np.median(sizes)), "mean": float(sizes.mean()),
            "finest_median": float(np.median(finest)), "bytes": int(sizes.sum()),
            "error": m.errors.get(layer.max_zoom, m.errors.get(m.finest)),
            "over": max(m.over.values()), "crack": m.crack, "uncovered": m.uncovered,
            "points": m.points, "raster_over": m.raster_error, "edges": list(m.edges)}


def results_table(row):
    """One DEM's bytes and errors, every bound and pipeline."""
    body = []
    for b in row["bounds"]:
        for s in b["pipelines"]:
            same, total = s["edges"]
            body.append([f"{b['bound']:g}", s["label"], f"0..{s['finest']}", s["tiles"],
                         s["points"] or "-", f"{s['median']:.0f} ({s['finest_median']:.0f})",
                         f"{s['mean']:.0f}", f"{s['bytes'] / 1024:.1f}",
                         f"{s['bytes'] / peer_bytes(b):.3f}", f"{s['error']:.3f}",
                         f"{s['over']:.3f}", f"{same}/{total}" if total else "all (grid)",
                         f"{s['crack']:.4f}"])
    raster = [f"{b['bound']:g} m: {s['raster_over']:.3f}" for b in row["bounds"]
              for s in b["pipelines"] if s.get("raster_over") is not None]
    return "\n".join([bc.md_table(
        ["bound (m)", "pipeline", "levels", "tiles", "vertices", "median B/tile (finest "
         "level)", "mean B/tile", "layer KB", "/ (c*)", "max error at Z (m)",
         "worst level error / its bound", "shared edges, same vertices", "crack (m)"], body),
        "", "The .tri rows' errors are of its mesh drawn linearly, as a globe draws it; "
        "`codec.decode` (planes rounded to the file's quantizer step) gives worst level "
        "error / bound " + ", ".join(raster) + "."])


def peer_bytes(bound_row):
    return next(s["bytes"] for s in bound_row["pipelines"] if s["label"] == PEER)


def speed_table(rows):
    body = []
    for row in rows:
        for b in row["bounds"]:
            for t in b["timings"]:
                dask = t.get("dask_wall")
                body.append([row["dem"], f"{b['bound']:g}", t["label"], t["tiles"],
                             f"{t['cpu']:.2f}", f"{t['tiles'] / t['cpu']:.1f}",
                             f"{t['wall']:.2f}",
                             f"{dask:.2f}" if dask else "-",
                             f"{t['tiles'] / dask:.1f}" if dask else "-",
                             "-" if t.get("same_bytes") is None
                             else "yes" if t["same_bytes"] else "NO"])
    return bc.md_table(["DEM", "bound (m)", "pipeline", "tiles", "serial CPU s",
                        "tiles / CPU s", "serial wall s", "2 workers wall s",
                        "tiles / s (2 workers)", "same bytes"], body)


def targets_table(rows):
    """Issue 24's targets, met or missed, on every DEM and bound."""
    body = []

    def add(target, where, figure, met):
        body.append([target, where, figure, "met" if met else "**missed**"])

    for row in rows:
        for b in row["bounds"]:
            where = f"{row['dem']}, {b['bound']:g} m"
            by = {s["label"]: s for s in b["pipelines"]}
            peer, used = peer_bytes(b), by[AS_USED]["bytes"]
            tri = by["(a) .tri"]
            add(".tri layer <= 1/4 of pydelatin + qm-encoder's bytes", where,
                f"{tri['bytes'] / peer:.3f} of (c*), {tri['bytes'] / used:.3f} of (c)",
                tri["bytes"] <= peer / 4)
            ours = by["(b) .terrain (ours)"]
            add("our .terrain layer <= pydelatin + qm-encoder's bytes", where,
                f"{ours['bytes'] / peer:.3f} of (c*), {ours['bytes'] / used:.3f} of (c)",
                ours["bytes"] <= peer)
            for s in (tri, ours):
                add(f"every level within its bound, no crack (< {CRACK_TOLERANCE * 1000:g} mm)",
                    f"{where}, {s['label']}",
                    f"worst {s['over']:.3f} of the bound, crack {s['crack']:.4f} m",
                    s["over"] <= 1.0 and s["crack"] <= CRACK_TOLERANCE and s["uncovered"] == 0)
            for t in b["timings"]:
                if t.get("same_bytes") is not None:
                    add("same bytes serially and on 2 Dask workers", f"{where}, {t['label']}",
                        "identical" if t["same_bytes"] else "differ", t["same_bytes"])
    return bc.md_table(["target (issue 24)", "where", "measured", "met"], body)


def plot(rows, path):
    fig, axes = plt.subplots(1, len(rows), figsize=(6.2 * len(rows), 4.6), squeeze=False)
    for ax, row in zip(axes[0], rows):
        labels = [s["label"] for s in row["bounds"][0]["pipelines"]]
        for label in labels:
            if "same levels" in label:
                continue
            xs, ys = [], []
            for b in row["bounds"]:
                s = next((s for s in b["pipelines"] if s["label"] == label), None)
                if s:
                    xs.append(b["bound"])
                    ys.append(s["bytes"] / 1024)
            name = "(d) heightmap-1.0 (level meeting the bound)" if label.startswith("(d)") else label
            ax.plot(xs, ys, "o-", label=name)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks([b["bound"] for b in row["bounds"]], [f"{b['bound']:g}" for b in row["bounds"]])
        ax.set_xlabel("max error at the finest level (m)")
        ax.set_ylabel("layer KB (gzip for quantized-mesh and heightmaps)")
        ax.set_title(f"{row['dem']}: T = {row['tile']}, Z = {row['max_zoom']}", fontsize=10)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(rows, facts):
    """docs/bench_terrain.md's text."""
    lines = ["## Terrain layers for CesiumJS (issue 24): bytes at equal maximum error", "",
             f"Generated by `{facts['command']}`"
             + (" (this report rebuilt from its rows by `--from-log`)" if facts.get("rebuilt")
                else "") + f" in {facts['seconds']:.0f} s on "
             f"{facts['date']} on a machine shared by ~{SESSIONS} sessions (1-minute load average "
             f"{facts['load']:.1f} at the end: times are upper bounds, bytes and errors are "
             f"exact); codec {facts['codec']}; heights from {facts['grids']}.", "",
             facts["machine"], "",
             "Every pipeline codes the same per-tile height grids, "
             "`codec.tiles.terrain.TerrainGrid.heights(z, x, y)`: (T+1)^2 heights a tile in "
             "Cesium's geographic tiling, level z held to e * 2^(Z - z) (layer.json's "
             "`tri.maxError`, checked). (a) the layer's .tri files and (b) its .terrain "
             "files (quantized-mesh, gzip), both from `write_terrain(grid, DIR, "
             "max_error=e)`: the same meshes. (c) `pydelatin.Delatin(heights, "
             "max_error=e_z)` on each tile, `pydelatin.util.rescale_positions` to the tile, "
             "`quantized_mesh_encoder.encode(..., bounds=tile)` with the vertices renumbered "
             "in first-use order, gzip -9; the row below it is the same meshes numbered as "
             "pydelatin leaves them, which is what the READMEs' example writes (the "
             "encoder's high-water-mark index code assumes first-use order: out of order "
             "the codes wrap modulo 2^16; Cesium decodes them right, gzip does worse). "
             "(c*) is (c) held to the bound: pydelatin's own error ignores the encoder's "
             "float32 positions and truncated u, v, h, so the written tiles err up to a few "
             "per cent past max_error; (c*) gives pydelatin one max_error a level, "
             "tightened until every tile as written is within the level's bound (one a "
             "level, not one a tile, so that neighbours keep choosing the same edge "
             "vertices: tile by tile, the edges part and crack by up to 20 m). (d) Cesium's "
             "heightmap-1.0: 65x65 uint16 (h + 1000) * 5, child mask, one-byte water mask, "
             "gzip -9, at the coarsest finest level L whose drawing of the level-Z grids "
             "meets the bound (levels 0..L; with T = 64 its samples at level Z are the grid "
             "itself, so L = Z is always within the 0.1 m of its height step).", "",
             "Errors are of what was written, decoded and drawn the way a globe draws it: "
             "the .tri's mesh (`codec.decode_mesh`) and each .terrain as quantized-mesh-tile "
             "reads it (its u, v, h) linear on their triangles, heightmaps by Cesium's "
             "`HeightmapTerrainData.interpolateHeight` triangle rule; max |drawn - grid| "
             "over every grid point of every tile of level Z ((d): its drawing at level Z's "
             "grid points); 'worst level error / its bound' is the largest over the levels. "
             "A crack is the largest height difference two same-level neighbours draw at "
             "the grid points of their shared edge; 'shared edges, same vertices' counts the "
             "shared edges both tiles list the same vertices on. Bytes are the files as "
             "stored and served (.terrain and heightmaps gzipped, .tri as is); "
             "'/ (c*)' is the layer's bytes over (c*)'s.", ""]
    for row in rows:
        lines += [f"### {row['dem']}", "", row["about"] + f"; tile step T = {row['tile']}, "
                  f"finest level Z = {row['max_zoom']}, {row['tiles']} tiles in the layer.", "",
                  results_table(row), ""]
    lines += findings(rows) + globe_lines(rows)
    lines += ["### Speed", "",
              "Tiles encoded a second: serially in this process (CPU seconds) and on a "
              f"dask.distributed LocalCluster of {DASK_WORKERS} workers, one thread each "
              "(wall seconds, workers warmed first), on the 2 cores shared by "
              f"~{SESSIONS} sessions. "
              "(a)+(b) is T1's writer (`codec.tiles.terrain.write_terrain` on the "
              "TerrainGrid: both files of every tile); (c), (c*) and (d) start from the "
              "grids ((c*) with its rounds of tightening, one task a level, so not on Dask).",
              "",
              speed_table(rows), "", "### Targets", "", targets_table(rows), "",
              "![layer bytes against the bound](terrain-bytes.png)", ""]
    return "\n".join(lines)


SCREENSHOT = ("jacksboro", 2.0)  # the layer the globe shows: DEM, bound
SCREENSHOT_OPTIONS = ["--width", "1200", "--height", "800", "--pitch", "-35",
                      "--exaggeration", "2"]


def screenshot(layer_dir, out_png, provider):
    """T2's web/testing/terrain-screenshot.mjs on a layer: its JSON line (tiles the
    globe requested, their bytes, ms), or None with the reason logged."""
    script = bc.ROOT / "web" / "testing" / "terrain-screenshot.mjs"
    if not script.exists():
        bc.log("no", script, "- no globe picture")
        return None
    done = subprocess.run(["node", str(script), str(layer_dir), str(out_png), "--provider",
                           provider, *SCREENSHOT_OPTIONS], capture_output=True, text=True,
                          timeout=600)
    if done.returncode != 0:
        bc.log("terrain-screenshot failed:", done.stderr.strip()[-500:])
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def findings(rows):
    """The ratios the tables hold, summed up over every DEM and bound."""
    def span(label, over=PEER):
        ratios = [by(b)[label]["bytes"] / by(b)[over]["bytes"] for r in rows for b in r["bounds"]]
        return f"{min(ratios):.3f}..{max(ratios):.3f}"

    def by(b):
        return {s["label"].split(" to level")[0]: s for s in b["pipelines"]}

    hm = "(d) heightmap-1.0"
    return ["### In short", "",
            f"Layer bytes over (c*)'s, over every DEM and bound: (a) .tri {span('(a) .tri')}, "
            f"(b) our .terrain {span('(b) .terrain (ours)')}, (c) as used {span(AS_USED)}, "
            f"(d) heightmap-1.0 {span(hm)}; (a) over (d) {span('(a) .tri', hm)}. "
            "With 65x65 tiles the heightmap, exact to its 0.1 m height step, is smaller than "
            "any quantized-mesh layer at these bounds; the .tri layer is smaller than both.",
            ""]


def globe_lines(rows):
    """The globe picture and what one view streamed through each provider."""
    row = next((r for r in rows if r.get("globe")), None)
    if row is None or not row["globe"].get("tri"):
        return []
    bound = SCREENSHOT[1]
    shots = row["globe"]
    lines = ["### On the globe", "",
             f"{row['dem']} at {bound:g} m, through the .tri provider (web/tri-terrain.js), "
             "pictured by `node web/testing/terrain-screenshot.mjs DIR OUT.png "
             + " ".join(SCREENSHOT_OPTIONS) + "` (Debian chromium, SwiftShader WebGL, "
             "heights exaggerated 2x, 50 m contours):", "", "![the globe](terrain-globe.png)", ""]
    body = [[p, s["tiles"], f"{s['bytes'] / 1024:.1f}", f"{s['ms'] / 1000:.1f}",
             "yes" if s["tilesLoaded"] else "no (timeout)"]
            for p, s in shots.items() if s]
    lines += ["The same view through both providers (the same tiles):", "",
              bc.md_table(["provider", "tiles requested", "KB streamed", "s until loaded",
                           "all loaded"], body), ""]
    return lines


def warm(tile):
    """Compile what the pipelines use (in this process or a worker) before timing."""
    dem = Dem("warm", np.add.outer(np.arange(33.0), np.arange(33.0)).astype(np.float32),
              (0.001, 0.0, 7.0, 0.0, -0.001, 46.0), "")
    layer, grid = layer_grids(dem, tile)
    with tempfile.TemporaryDirectory() as tmp:
        tri_pipelines(layer, grid, 1.0, pathlib.Path(tmp, "w"))
    draw_triangles([0, 1, 0], [0, 0, 1], [0, 0, 0], [[0, 1, 2]], 2)


def run_dem(dem, bounds, tile, client, dask_bounds, workdir, pictures):
    layer, grid = layer_grids(dem, tile)
    bc.log(dem.name, f"Z={layer.max_zoom}", f"{len(layer.grids)} tiles", layer.source)
    row = {"dem": dem.name, "about": dem.about, "tile": tile, "max_zoom": layer.max_zoom,
           "tiles": len(layer.grids), "source": layer.source, "bounds": []}
    for bound in bounds:
        measured, timings, files = run_bound(layer, grid, bound, workdir / dem.name, client)
        if client is not None and bound in dask_bounds:
            dask_run(layer, grid, bound, workdir / dem.name, client, files, timings)
        row["bounds"].append({"bound": bound, "pipelines": [summary(m, layer) for m in measured],
                              "timings": [vars(t) for t in timings]})
        if (dem.name, bound) == SCREENSHOT and pictures is not None:
            layer_dir = workdir / dem.name / f"serial-{bound}"
            # the same view through Cesium's own provider: its tiles and bytes (the
            # picture is not kept: the layer has no normals, so it is drawn unlit)
            row["globe"] = {"tri": screenshot(layer_dir, pictures / "terrain-globe.png", "tri"),
                            "quantized-mesh": screenshot(layer_dir, workdir / "qm.png",
                                                         "quantized-mesh")}
        for s in row["bounds"][-1]["pipelines"]:
            bc.log(f"  {bound:g} m", s["label"], f"{s['bytes'] / 1024:.1f} KB",
                   f"err {s['error']:.3f}", f"over {s['over']:.3f}", f"crack {s['crack']:.3f}")
    return row


def start_cluster():
    from dask.distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=DASK_WORKERS, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return cluster, Client(cluster)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="jacksboro at 2 m only (< 3 minutes)")
    parser.add_argument("--bounds", type=float, nargs="+", default=list(BOUNDS))
    parser.add_argument("--tile", type=int, default=64)
    parser.add_argument("--size", type=int, default=2049, help="the ridged DEM's side")
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--out", help="folder for the fragment and plot (default docs/; "
                        "--quick writes nothing unless given one)")
    parser.add_argument("--from-log", help="rebuild the report from the JSON rows a run "
                        "printed, measuring nothing")
    args = parser.parse_args()
    out = pathlib.Path(args.out) if args.out else None if args.quick else bc.DOCS
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    if args.from_log:
        with open(args.from_log) as f:
            data = [json.loads(line) for line in f if line.startswith("{")]
        return write(out, data[:-1], dict(data[-1], rebuilt=True))
    start = time.perf_counter()
    dems = [jacksboro_dem()] + ([] if args.quick else [ridged_dem(args.size)])
    warm(args.tile)
    cluster = client = None
    if not args.no_dask:
        cluster, client = start_cluster()
        client.run(warm, args.tile)
    if args.quick:
        args.bounds = QUICK_BOUNDS
    rows = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for dem in dems:
                rows.append(run_dem(dem, args.bounds, args.tile, client, args.bounds,
                                    pathlib.Path(tmp), out))
                print(json.dumps(rows[-1]), flush=True)
    finally:
        if client is not None:
            client.close()
            cluster.close()
    facts = {"command": "python tools/bench_terrain.py " + " ".join(sys.argv[1:]),
             "seconds": time.perf_counter() - start, "date": datetime.date.today().isoformat(),
             "load": os.getloadavg()[0], "codec": bc.codec_identity(),
             "machine": bc.machine_facts(), "grids": rows[0]["source"]}
    print(json.dumps(facts), flush=True)
    write(out, rows, facts)


def write(out, rows, facts):
    text = report(rows, facts)
    print(targets_table(rows))
    if out is None:
        return
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_terrain.md").write_text(text)
    plot(rows, out / "terrain-bytes.png")


if __name__ == "__main__":
    # run as the module bench_terrain, so that Dask workers import its functions (and
    # their compiled numba kernel) by name instead of unpickling copies of __main__'s
    import bench_terrain
    bench_terrain.main()
