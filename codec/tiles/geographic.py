"""Cesium's geographic tiling scheme (EPSG:4326, `format_spec/terrain-layer.md` section 2).

Level ``z`` has ``2**(z + 1)`` columns and ``2**z`` rows of tiles ``180 / 2**z`` degrees a
side; tile ``(x, y)`` counts ``x`` east from longitude -180 and ``y`` north from latitude -90
(TMS). A tile of step ``T`` holds ``(T + 1) x (T + 1)`` grid points; the level's grid
points are numbered globally, column ``g`` at longitude ``-180 + g * s`` and row ``G`` at
latitude ``90 - G * s``, ``s = 180 / (2**z * T)``: two tiles compute a shared grid point
from the same integers, so they place it at the same coordinates, bit for bit.
"""
import math

import numpy as np


def tile_degrees(z):
    """Degrees a side of a tile of level ``z``."""
    return 180.0 / (1 << z)


def spacing(z, tile):
    """Degrees between grid points of level ``z`` for tile step ``tile``."""
    return 180.0 / ((1 << z) * tile)


def rectangle(z, x, y):
    """``(west, south, east, north)`` degrees of tile ``(x, y)`` of level ``z``, as Cesium's
    ``GeographicTilingScheme.tileXYToRectangle`` (TMS y)."""
    d = tile_degrees(z)
    return (-180.0 + x * d, -90.0 + y * d, -180.0 + (x + 1) * d, -90.0 + (y + 1) * d)


def grid_columns(z, x, tile, margin=0):
    """Longitudes of the grid columns of tile column ``x``, ``margin`` more each side."""
    g = np.arange(x * tile - margin, (x + 1) * tile + margin + 1, dtype=np.float64)
    # the antimeridian exactly, whatever spacing()'s rounding: both its tiles' -180 and 180
    return np.where(g == (2 << z) * tile, 180.0, g * spacing(z, tile) - 180.0)


def grid_rows(z, y, tile, margin=0):
    """Latitudes of the grid rows of tile row ``y`` (TMS), north first, ``margin`` more."""
    top = ((1 << z) - 1 - y) * tile
    g = np.arange(top - margin, top + tile + margin + 1, dtype=np.float64)
    return np.where(g == (1 << z) * tile, -90.0, 90.0 - g * spacing(z, tile))  # the pole


def tile_block(bounds, z):
    """``(start_x, start_y, end_x, end_y)``, inclusive: the tiles of level ``z`` that meet
    ``bounds`` (west, south, east, north) with some area; level 0 is both root tiles."""
    if z == 0:
        return 0, 0, 1, 0
    west, south, east, north = bounds
    d = tile_degrees(z)
    columns, rows = 2 << z, 1 << z
    x0 = min(max(math.floor((west + 180.0) / d), 0), columns - 1)
    x1 = min(max(math.ceil((east + 180.0) / d) - 1, x0), columns - 1)
    y0 = min(max(math.floor((south + 90.0) / d), 0), rows - 1)
    y1 = min(max(math.ceil((north + 90.0) / d) - 1, y0), rows - 1)
    return x0, y0, x1, y1


def zoom_for(resolution, tile):
    """The first level whose grid spacing is at most ``resolution`` degrees."""
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"a DEM's resolution must be a positive number of degrees, got "
                         f"{resolution}")
    return max(0, math.ceil(math.log2(180.0 / (tile * resolution)) - 1e-9))
