"""A DEM as a terrain layer that CesiumJS streams (`format_spec/terrain-layer.md`).

::

    from codec.tiles import terrain
    terrain.write_terrain("dem.tif", "layer/", max_error=0.5, normals=True)
    # then CesiumTerrainProvider.fromUrl("layer/") (tiles served with Content-Encoding: gzip)

The layer follows Cesium's geographic tiling scheme (`codec.tiles.geographic`): level ``z``
holds the tiles that meet the DEM's footprint, each a grid of ``(T + 1) x (T + 1)`` heights
(`TerrainGrid.heights`, `codec.tiles.surface`) encoded as a crack-free tile
(`codec.tiles.encode.encode_tile`: each border refined from its own samples, so two tiles
that share it hold the same vertices there), written twice: ``z/x/y.tri`` and, the same
mesh, ``z/x/y.terrain`` (quantized-mesh, gzip). The finest level ``Z`` is held to
``max_error`` and level ``z`` to ``max_error * coarsen ** (Z - z)``. A tile is one task, a
plain function of its inputs: the serial loop and a Dask cluster give the same bytes.
"""
import contextlib
import dataclasses
import gzip
import json
import math
import os
import shutil
import tempfile

import numpy as np

from .. import decoder
from ..export.terrain import QUANTIZED, tile_bytes
from ..options import DEFAULT_COARSEN, TileOptions
from . import geographic, surface
from .encode import encode_tile, make_targets
from .layout import MAX_TILE
from .surface import DEFAULT_TILE

MAX_ZOOM = 24  # about 2 cm between samples of 64-step tiles
MAX_TILES = 1 << 20
# the .tri step is an eighth of a level's bound: a coarser step costs vertices (the picture
# held to bound - step/2, vertex heights on a coarse lattice): jacksboro at 5 m, step
# bound/2, /8, /64: 133,433, 101,124, 95,238 vertices (pydelatin held to the bound 94,837)
STEP_FRACTION = 8


class TerrainGrid:
    """A DEM on the grids of Cesium's geographic tiles: which tiles each level has and the
    heights of each (the same heights whatever encodes them).

    Parameters
    ----------
    dem : path or array
        A ``.tif``/``.tiff`` (its own georeferencing and nodata), a ``.npy`` or an array
        (give ``georef``): one height a sample, metres; NaN marks voids.
    georef : codec.metadata.Georef, optional
        Where the DEM is; another CRS than EPSG:4326 is reprojected (rasterio).
    tile : int
        Tile step ``T``: tiles are ``T + 1`` heights a side, sharing their edges.
    max_zoom : int, optional
        The finest level ``Z``; by default the first whose spacing is at most the DEM's.
    """

    def __init__(self, dem, *, georef=None, tile=DEFAULT_TILE, max_zoom=None):
        if isinstance(tile, bool) or not isinstance(tile, (int, np.integer)) or \
                not 1 <= tile <= MAX_TILE:
            raise ValueError(f"tile must be an integer 1 .. {MAX_TILE}, got {tile!r}")
        if max_zoom is not None and (isinstance(max_zoom, bool) or not isinstance(
                max_zoom, (int, np.integer)) or not 0 <= max_zoom <= MAX_ZOOM):
            raise ValueError(f"max_zoom must be an integer 0 .. {MAX_ZOOM}, got {max_zoom!r}")
        self.tile = int(tile)
        heights, self.footprint = surface.load(dem, georef)
        self._pyramid = [heights]
        fp = self.footprint
        self.max_zoom = min(MAX_ZOOM, geographic.zoom_for(min(fp.dx, fp.dy), self.tile)) \
            if max_zoom is None else int(max_zoom)
        self.height_range = (min(float(heights.min()), 0.0), max(float(heights.max()), 0.0))
        count = sum(len(self.tiles(z)) for z in range(self.max_zoom + 1))
        if count > MAX_TILES:
            raise ValueError(f"{count} tiles down to level {self.max_zoom}: more than "
                             f"{MAX_TILES}; give a smaller max_zoom or a larger tile")

    @property
    def bounds(self):
        """``(west, south, east, north)`` degrees: the DEM's footprint."""
        return self.footprint.bounds

    def block(self, z):
        """``(start_x, start_y, end_x, end_y)`` of level ``z``'s tiles (TMS y)."""
        return geographic.tile_block(self.bounds, z)

    def tiles(self, z):
        """``[(x, y), ...]``: level ``z``'s tiles, in the order they are written."""
        x0, y0, x1, y1 = self.block(z)
        return [(x, y) for y in range(y0, y1 + 1) for x in range(x0, x1 + 1)]

    def _level(self, p):
        while len(self._pyramid) <= p:
            self._pyramid.append(surface.halve(self._pyramid[-1]))
        return self._pyramid[p]

    def patch(self, z, x, y, margin=0):
        """``(window, row0, col0, p)``: the pixels of pyramid level ``p`` that tile
        ``(x, y)``'s heights (and ``margin`` more grid points a side) are drawn from."""
        p = surface.pyramid_level(self.footprint, z, self.tile)
        pixels = self._level(p)
        fx, fy = self.footprint.pixel_positions(
            geographic.grid_columns(z, x, self.tile, margin),
            geographic.grid_rows(z, y, self.tile, margin), p)
        col0, row0 = int(fx.min()), int(fy.min())
        col1 = min(int(fx.max()) + 1, pixels.shape[1] - 1)
        if fx.min() < 0 or fx.max() > pixels.shape[1] - 1:  # a 360-degree DEM's seam:
            col0, col1 = 0, pixels.shape[1] - 1  # its first and last columns
        row1 = min(int(fy.max()) + 1, pixels.shape[0] - 1)
        return np.array(pixels[row0:row1 + 1, col0:col1 + 1]), row0, col0, p

    def heights(self, z, x, y, margin=0):
        """float32 ``(T + 1 + 2 margin)`` square: tile ``(x, y)``'s heights, row 0 north
        (column ``i`` at ``west + i * (east - west) / T``), ``margin`` more a side."""
        window, row0, col0, p = self.patch(z, x, y, margin)
        return self.footprint.sample(window, row0, col0, p,
                                     geographic.grid_columns(z, x, self.tile, margin),
                                     geographic.grid_rows(z, y, self.tile, margin))

    def uv_shift(self, z):
        """Metres a height of level ``z`` can move when quantized-mesh rounds a vertex to
        its u, v (half of 1/32767 of the tile each way) on the level's steepest slopes."""
        p = surface.pyramid_level(self.footprint, z, self.tile)
        return geographic.tile_degrees(z) / (2 * QUANTIZED) * surface.slope_bound(
            self.footprint, self._level(p), p, geographic.spacing(z, self.tile))


def level_max_error(max_error, z, max_zoom, coarsen=DEFAULT_COARSEN):
    """The geometric error level ``z`` is held to: ``max_error * coarsen ** (Z - z)``."""
    return max_error * coarsen ** (max_zoom - z)


def level_targets(bound, height_range, tile_span, shift=0.0):
    """The .tri targets of a level (one for all its tiles, so that shared edges refine
    alike) whose meshes, drawn linearly as a globe draws them, are within ``bound`` of
    the level's grids (heights in ``height_range``, each tile's within ``tile_span``).

    The step is ``bound / STEP_FRACTION``, or coarser where a tile's heights would span
    more than 32767 steps (quantized-mesh then holds every .tri height exactly); the
    decoded picture (the mesh rounded to the step) is held to ``bound`` less half a step
    (the rounding) and ``shift`` (metres the .terrain's u, v rounding can move a height).
    """
    step = max(bound / STEP_FRACTION, tile_span / (QUANTIZED - 8))
    target = bound - step / 2 - shift
    if not target > 0:
        raise ValueError(f"a bound of {bound:g} m cannot be held by quantized-mesh: a tile "
                         f"spans {tile_span:g} m of heights (15 bits: steps of {step:g} m) "
                         f"and its u, v rounding moves heights by up to {shift:g} m on this "
                         "DEM's slopes; give a larger max_error or a smaller tile")
    coded = make_targets(np.float32, 1, [height_range], TileOptions(max_error=step))
    return dataclasses.replace(coded, max_error=target)


def encode_terrain_tile(heights, z, x, y, targets, normals):
    """``(tri bytes, gzip-compressed quantized-mesh bytes)`` of one tile from its heights
    (`TerrainGrid.heights`, with one point of margin if ``normals``)."""
    margin = 1 if normals else 0
    tile = heights.shape[0] - 1 - 2 * margin
    core = heights[margin:tile + 1 + margin, margin:tile + 1 + margin]
    tri = encode_tile(core, targets, tile * tile)
    points, values, triangles = decoder.decode_mesh(tri, strict=True)
    q = targets.quantizer
    steps = np.rint((values[:, 0].astype(np.float64) - q.offset) / q.step).astype(np.int64)
    low = int(steps.min())
    spread = QUANTIZED // max(int(steps.max()) - low, 1)
    if spread == 0:  # the step keeps grid heights within 32767 steps, not a fit overshooting
        raise ValueError(f"tile {z}/{x}/{y}: its vertex heights span {int(steps.max()) - low} "
                         f"steps of {q.step:g} m, more than 32767 (quantized-mesh's 15 bits)")
    bottom = q.offset + low * q.step  # heights on the level's lattice: shared ones alike
    height_range = (bottom, bottom + QUANTIZED / spread * q.step)
    px, py = points[:, 0].astype(np.int64), points[:, 1].astype(np.int64)
    u = (2 * px * QUANTIZED + tile) // (2 * tile)  # i * 32767 / T rounded half up
    v = (2 * (tile - py) * QUANTIZED + tile) // (2 * tile)
    # the mesh's triangles turn one way in grid rows (y down), as export.geometry relies on:
    # north up mirrors them, so two corners swap
    faces = triangles.astype(np.int64)[:, [0, 2, 1]]
    vertex_normals = None
    if normals:
        vertex_normals = surface.grid_normals(
            heights, px, py, geographic.grid_columns(z, x, tile)[px],
            geographic.grid_rows(z, y, tile)[py], geographic.spacing(z, tile))
    mesh = tile_bytes(geographic.rectangle(z, x, y), u, v, (steps - low) * spread,
                      height_range, faces, vertex_normals)
    return tri, gzip.compress(mesh, compresslevel=9, mtime=0)


def write_terrain(dem, out_dir, *, max_error, tile=DEFAULT_TILE, max_zoom=None,
                  normals=False, coarsen=DEFAULT_COARSEN, georef=None, scheduler=None,
                  progress=None):
    """Write a terrain layer: ``out_dir/layer.json``, ``z/x/y.terrain`` and ``z/x/y.tri``.

    Parameters
    ----------
    dem : path, array or TerrainGrid
        The DEM (see `TerrainGrid`; ``georef``, ``tile`` and ``max_zoom`` make one, and
        are not read for a TerrainGrid).
    out_dir : path
        A directory that does not exist or is empty; the layer is written beside it and
        moved there when whole, so a failed run leaves nothing.
    max_error : float
        Metres: the finest level's bound on every height of its grid; level ``z`` is held
        to ``max_error * coarsen ** (Z - z)`` (`level_max_error`).
    normals : bool
        Write per-vertex normals (quantized-mesh's ``octvertexnormals``).
    scheduler : dask.distributed.Client or str, optional
        Run the tiles on this cluster; the bytes are those of the serial run.
    progress : callable, optional
        Called with ``(tiles written, tiles in all)`` after each tile.

    Returns
    -------
    TerrainGrid
    """
    try:  # metres, checked here: TileOptions speaks of sample units and allows 0
        metres = float(max_error)
    except (TypeError, ValueError):
        metres = math.nan
    if isinstance(max_error, bool) or not (math.isfinite(metres) and metres > 0):
        raise ValueError(f"max_error must be a positive number of metres, got {max_error!r}")
    options = TileOptions(max_error=max_error, coarsen=coarsen)  # checked when made
    out_dir = os.fspath(out_dir)
    if os.path.exists(out_dir) and (not os.path.isdir(out_dir) or os.listdir(out_dir)):
        raise ValueError(f"{out_dir!r} exists and is not an empty directory")
    grid = dem if isinstance(dem, TerrainGrid) else TerrainGrid(
        dem, georef=georef, tile=tile, max_zoom=max_zoom)
    bounds = [level_max_error(options.max_error, z, grid.max_zoom, options.coarsen)
              for z in range(grid.max_zoom + 1)]
    for z, bound in enumerate(bounds):  # a bound the u/v rounding alone breaks: now
        level_targets(bound, grid.height_range, 0.0, grid.uv_shift(z))
    parent = os.path.dirname(os.path.abspath(out_dir))
    made, folder = [], parent  # the parent folders this call makes, removed on error
    while not os.path.isdir(folder):
        made.append(folder)
        folder = os.path.dirname(folder)
    staging = None
    try:
        os.makedirs(parent, exist_ok=True)
        staging = tempfile.mkdtemp(prefix=f".{os.path.basename(out_dir)}.", dir=parent)
        os.chmod(staging, 0o755)  # mkdtemp's 0700 would hide the layer from a web server
        _write_tiles(grid, bounds, normals, scheduler, staging, progress)
        with open(os.path.join(staging, "layer.json"), "w") as f:
            json.dump(layer_json(grid, bounds, normals), f, indent=1)
        if os.path.isdir(out_dir):
            os.rmdir(out_dir)
        os.rename(staging, out_dir)
    except BaseException:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
        for folder in made:  # deepest first; one another process filled stays
            with contextlib.suppress(OSError):
                os.rmdir(folder)
        raise
    return grid


def plan(grid, bounds, normals, call):
    """Every tile's task, level by level, as ``call(encode_terrain_tile, ...)`` results:
    the heights of a level are sampled here (its targets need their spans), then its
    tiles' calls are made (run as they are asked for in the serial loop, graph nodes for
    Dask)."""
    margin = 1 if normals else 0
    for z in range(grid.max_zoom + 1):
        heights = [grid.heights(z, x, y, margin) for x, y in grid.tiles(z)]
        core = (slice(margin, grid.tile + 1 + margin),) * 2
        span = max(float(np.ptp(h[core])) for h in heights)
        targets = level_targets(bounds[z], grid.height_range, span, grid.uv_shift(z))
        for (x, y), h in zip(grid.tiles(z), heights):
            yield call(encode_terrain_tile, h, z, x, y, targets, normals)


def _write_tiles(grid, bounds, normals, scheduler, out_dir, progress):
    """Encode every tile (serially or on ``scheduler``) and write its two files."""
    names = [(z, x, y) for z in range(grid.max_zoom + 1) for x, y in grid.tiles(z)]
    if scheduler is None:
        _save(names, plan(grid, bounds, normals, lambda f, *a: f(*a)), out_dir, progress)
        return
    from .cluster import client_for, dask_calls, run_in_order
    call, _ = dask_calls(None)  # no source: each task is given its tile's heights
    graph = list(plan(grid, bounds, normals, call))
    with client_for(scheduler) as client:
        _save(names, run_in_order(client, graph), out_dir, progress)


def _save(names, results, out_dir, progress):
    for done, ((z, x, y), (tri, mesh)) in enumerate(zip(names, results), 1):
        folder = os.path.join(out_dir, str(z), str(x))
        os.makedirs(folder, exist_ok=True)
        for data, ext in ((tri, "tri"), (mesh, "terrain")):
            with open(os.path.join(folder, f"{y}.{ext}"), "wb") as f:
                f.write(data)
        if progress is not None:
            progress(done, len(names))


def layer_json(grid, bounds, normals):
    """Cesium's ``layer.json`` of a layer, with our ``"tri"`` key beside (Cesium ignores
    it): the .tri tiles' URL template, their size and each level's error bound."""
    available = []
    for z in range(grid.max_zoom + 1):
        x0, y0, x1, y1 = grid.block(z)
        available.append([{"startX": x0, "startY": y0, "endX": x1, "endY": y1}])
    layer = {
        "tilejson": "2.1.0", "name": "tri-codec terrain", "version": "1.0.0",
        "format": "quantized-mesh-1.0", "scheme": "tms", "projection": "EPSG:4326",
        "tiles": ["{z}/{x}/{y}.terrain?v={version}"],
        "bounds": [float(b) for b in grid.bounds], "minzoom": 0, "maxzoom": grid.max_zoom,
        "available": available,
    }
    if normals:
        layer["extensions"] = ["octvertexnormals"]
    layer["tri"] = {"tiles": ["{z}/{x}/{y}.tri"], "tile": grid.tile,
                    "samples": grid.tile + 1, "maxError": bounds,
                    "heightsOutside": "taper"}
    return layer
