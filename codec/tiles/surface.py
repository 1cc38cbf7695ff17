"""A DEM as heights over the whole globe, sampled on the grids of Cesium's geographic tiles
(`format_spec/terrain-layer.md` section 4).

The DEM is read whole, reprojected to EPSG:4326 if it is in another CRS (rasterio, the
``terrain`` extra), its voids filled by the harmonic surface of `codec.voids.fill`. Inside
its footprint a height is the bilinear interpolation between pixel centres (clamped to
the edge samples in the outer half pixel); a level whose grid is coarser than the DEM
samples a pyramid of 2x2 means whose spacing is at most the level's, so that coarse
tiles are not aliased. Outside the footprint the height is the nearest edge height
tapered to 0 (the ellipsoid) over a width of half the footprint's larger side, or more
where the taper would fall steeper than 1 in 4: no wall at the DEM's edge, and 0 far
from it, as in the root tiles. Longitudes are one circle: lon -180 and +180 are the same
meridian (the taper crosses it, and a 360-degree DEM interpolates across it), and each
pole, one point, has one height (its nearest edge row's mean, tapered).

Every height is a function of its grid point's longitude and latitude only, computed from
the same integers by every tile that holds the point (`codec.tiles.geographic`): tiles
that share an edge have the same heights on it, at every level.
"""
import math
import os
from dataclasses import dataclass

import numpy as np

from .. import voids, wgs84
from ..metadata import MODEL_GEOCENTRIC, MODEL_GEOGRAPHIC, MODEL_UNKNOWN, Georef
from . import geographic
from .sources import as_source

DEFAULT_TILE = 64  # Cesium's own heightmap tiles are 65 samples a side
TAPER_SLOPE = 0.25  # the taper outside a DEM falls at most 1 in 4 (14 degrees)
METRES_PER_DEGREE = wgs84.A * math.pi / 180  # of latitude, near enough for the taper


@dataclass(frozen=True)
class Footprint:
    """Where a north-up EPSG:4326 DEM is: its top-left corner, degrees per pixel and
    size, the widths (degrees) the taper outside it takes at least: ``half``, half the
    footprint's larger side, and ``steepest``, the width over which the DEM's highest
    height falls by at most `TAPER_SLOPE`; and the means of its north and south rows, whose
    tapered values are the poles' one height each."""
    west: float
    north: float
    dx: float
    dy: float
    width: int
    height: int
    half: float
    steepest: float
    north_mean: float = 0.0
    south_mean: float = 0.0

    @property
    def taper(self):
        return max(self.half, self.steepest)

    @property
    def bounds(self):
        return (self.west, self.north - self.dy * self.height,
                self.west + self.dx * self.width, self.north)

    @property
    def wraps(self):
        """True when the DEM spans all 360 degrees: its east edge is its west edge."""
        return math.isclose(self.dx * self.width, 360.0, rel_tol=1e-9)

    def shape(self, p):
        """Pixels of pyramid level ``p`` (each a mean of up to 2**p x 2**p pixels)."""
        return -(-self.height >> p), -(-self.width >> p)

    def meridians(self, lons):
        """Each longitude, or it plus or minus 360 (the same meridian), whichever is
        nearest the footprint: lon -180 and +180 sample alike. A 360-degree DEM's from its
        west edge on."""
        west, _, east, _ = self.bounds
        if self.wraps:
            return west + np.mod(lons - west, 360.0)
        nearest, out = lons, np.maximum(np.maximum(west - lons, lons - east), 0)
        for turn in (-360.0, 360.0):
            other = lons + turn
            gap = np.maximum(np.maximum(west - other, other - east), 0)
            nearer = gap < out
            nearest, out = np.where(nearer, other, nearest), np.where(nearer, gap, out)
        return nearest

    def pixel_positions(self, lons, lats, p):
        """Fractional column and row of pyramid level ``p`` (0 at the first pixel's
        centre) of each longitude and latitude, clamped to the pixel centres (a
        360-degree DEM's columns are not: -0.5 .. w - 0.5, its seam half pixels)."""
        h, w = self.shape(p)
        fx = (self.meridians(lons) - self.west) / (self.dx * (1 << p)) - 0.5
        fy = (self.north - lats) / (self.dy * (1 << p)) - 0.5
        return (fx if self.wraps else np.clip(fx, 0, w - 1)), np.clip(fy, 0, h - 1)

    def sample(self, window, row0, col0, p, lons, lats):
        """Heights (float32, rows x columns) at the grid of ``lats`` x ``lons`` from
        ``window``, the pixels of pyramid level ``p`` from row ``row0``, column ``col0``
        (a 360-degree DEM's seam columns interpolate between its first and last)."""
        fx, fy = self.pixel_positions(lons, lats, p)
        ix, iy = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
        tx, ty = fx - ix, fy - iy
        h, w = self.shape(p)
        if self.wraps:  # the next column across the seam only where it weighs
            jx = np.where(tx > 0, (ix + 1) % w, ix % w)
        else:
            jx = np.minimum(ix + 1, w - 1)
        jx, jy = jx - col0, np.minimum(iy + 1, h - 1) - row0
        ix, iy = ix % w - col0, iy - row0
        top = window[np.ix_(iy, ix)] * (1 - tx) + window[np.ix_(iy, jx)] * tx
        bottom = window[np.ix_(jy, ix)] * (1 - tx) + window[np.ix_(jy, jx)] * tx
        heights = top * (1 - ty)[:, None] + bottom * ty[:, None]
        west, south, east, north = self.bounds
        lons = self.meridians(lons)
        out_x = np.maximum(np.maximum(west - lons, lons - east), 0)
        out_y = np.maximum(np.maximum(south - lats, lats - north), 0)
        distance = np.hypot(out_x[None, :] * np.cos(np.radians(lats))[:, None],
                            out_y[:, None])
        heights = (heights * self.fade(distance)).astype(np.float32)
        for pole, edge in ((90.0, north), (-90.0, south)):
            # every point of a pole row is the pole: one height, where the taper reaches it
            if (lats == pole).any() and self.fade(abs(pole - edge)) > 0:
                heights[lats == pole] = self.pole_height(pole)
        return heights

    def fade(self, distance):
        """The taper's factor at ``distance`` degrees (of latitude) from the footprint."""
        return 0.5 * (1 + np.cos(np.pi * np.minimum(distance / self.taper, 1.0)))

    def pole_height(self, pole):
        """The height at latitude ``pole`` (90 or -90): its nearest edge row's mean,
        tapered by the distance to it."""
        _, south, _, north = self.bounds
        edge, mean = (north, self.north_mean) if pole > 0 else (south, self.south_mean)
        return np.float32(mean * self.fade(abs(pole - edge)))


def _geographic(georef):
    """True for a north-up EPSG:4326 longitude/latitude grid, or one that names no CRS
    (taken to be degrees, as `codec.export.terrain` does)."""
    a, b, _, d, e, _ = georef.transform
    named = georef.epsg == 4326 or (georef.epsg is None and georef.wkt is None
                                    and georef.model in (MODEL_GEOGRAPHIC, MODEL_UNKNOWN))
    return named and b == 0 and d == 0


def _crs_name(georef):
    if georef.epsg is not None:
        return f"EPSG:{georef.epsg}"
    if georef.wkt is not None:
        return f"the CRS {georef.wkt[:60]!r}"
    return "no CRS"


def _reproject(heights, georef):
    """``(heights, georef)`` warped to EPSG:4326 by rasterio (bilinear; NaN outside the
    source)."""
    name = _crs_name(georef)
    if georef.model == MODEL_GEOCENTRIC or (georef.epsg is None and georef.wkt is None):
        raise ValueError(f"a DEM in {name} (model {georef.model}) cannot be placed on the "
                         "globe: give a geographic or projected CRS (an EPSG code or WKT)")
    try:
        import rasterio.transform
        import rasterio.warp
        from rasterio.crs import CRS
        from rasterio.errors import CRSError
        from rasterio.transform import Affine
    except ImportError:
        raise ImportError(f"a DEM in {name} is reprojected to EPSG:4326 by rasterio: "
                          "pip install 'tri-codec[terrain]'") from None
    try:
        crs = CRS.from_epsg(georef.epsg) if georef.epsg is not None else CRS.from_wkt(
            georef.wkt)
    except CRSError as exc:
        raise ValueError(f"a DEM in {name} cannot be reprojected: {exc}") from None
    if not (crs.is_geographic or crs.is_projected):
        raise ValueError(f"a DEM in {name} cannot be reprojected: neither geographic nor "
                         "projected")
    h, w = heights.shape
    src = Affine(*georef.transform)
    try:
        dst, width, height = rasterio.warp.calculate_default_transform(
            crs, "EPSG:4326", w, h, *rasterio.transform.array_bounds(h, w, src))
        out = np.full((height, width), np.nan, np.float32)
        rasterio.warp.reproject(heights.astype(np.float32), out, src_transform=src,
                                src_crs=crs, src_nodata=np.nan, dst_transform=dst,
                                dst_crs="EPSG:4326", dst_nodata=np.nan,
                                resampling=rasterio.warp.Resampling.bilinear)
    except Exception as exc:  # PROJ's and GDAL's errors have no common type
        raise ValueError(f"a DEM in {name} cannot be reprojected to EPSG:4326: {exc}") \
            from None
    return out, Georef(tuple(dst)[:6], epsg=4326, model=MODEL_GEOGRAPHIC)


def load(dem, georef=None):
    """``(heights, footprint)``: a DEM (path, array) as float64 north-up EPSG:4326 heights
    with no void, and where it is."""
    source = as_source(dem)
    shape = source.shape
    if len(shape) == 3 and shape[2] != 1:
        raise ValueError(f"a DEM has one height a sample, not {shape[2]} channels")
    if min(shape[:2]) < 2:
        raise ValueError(f"a DEM needs at least 2x2 samples, got {shape[1]}x{shape[0]}")
    georef = source.georef if georef is None else georef
    if georef is None:
        where = f" {os.fspath(dem)!r}" if isinstance(dem, (str, os.PathLike)) else ""
        raise ValueError(f"the DEM{where} has no georeferencing: give georef= (a "
                         "codec.metadata.Georef) or a GeoTIFF")
    heights = np.asarray(source.read(0, (0, shape[0] - 1), (0, shape[1] - 1)),
                         np.float64).reshape(shape[:2])
    if source.nodata is not None:
        heights[heights == source.nodata] = np.nan
    infinite = int(np.isinf(heights).sum())
    if infinite:
        raise ValueError(f"the DEM has {infinite} infinite height{'s' * (infinite > 1)} (inf "
                         "or -inf): mark voids as NaN or nodata")
    if not _geographic(georef):
        heights, georef = _reproject(heights, georef)
        heights = heights.astype(np.float64)
    a, _, c, _, e, f = georef.transform
    if a < 0:  # east to the right, north at the top
        heights, c, a = heights[:, ::-1], c + a * heights.shape[1], -a
    if e > 0:
        heights, f, e = heights[::-1], f + e * heights.shape[0], -e
    mask = np.isnan(heights)
    if mask.all():
        raise ValueError("the DEM holds no height: every sample is a void (NaN or nodata)")
    if mask.any():
        heights = voids.fill(heights, mask)
    h, w = heights.shape
    steepest = math.pi * float(np.abs(heights).max()) / (2 * TAPER_SLOPE * METRES_PER_DEGREE)
    footprint = Footprint(c, f, a, -e, w, h, max(a * w, -e * h) / 2, steepest,
                          float(heights[0].mean()), float(heights[-1].mean()))
    west, south, east, north = footprint.bounds
    if east - west > 360 and not footprint.wraps:
        raise ValueError(f"the DEM spans {east - west:g} degrees of longitude, more than 360: "
                         "its first and last columns are one meridian (drop the last)")
    if west + a / 2 < -180 or east - a / 2 > 180 or south - e / 2 < -90 or \
            north + e / 2 > 90:  # the outer pixel centres (e < 0)
        raise ValueError(f"the DEM spans longitudes {west:g}..{east:g}, latitudes "
                         f"{south:g}..{north:g}: its samples must lie in -180..180, -90..90 "
                         "(one across the antimeridian is not supported; a transform that "
                         "names no CRS is taken to be degrees)")
    return np.ascontiguousarray(heights), footprint


def halve(pixels):
    """A pyramid's next level: each 2x2 block's mean (an odd last row or column is its
    own block's mean), summed in one fixed order so that every window gives the same."""
    padded = np.pad(pixels, ((0, pixels.shape[0] % 2), (0, pixels.shape[1] % 2)), "edge")
    return ((padded[0::2, 0::2] + padded[0::2, 1::2]) +
            (padded[1::2, 0::2] + padded[1::2, 1::2])) * 0.25


def pyramid_level(footprint, z, tile):
    """The pyramid level level ``z`` samples: the coarsest whose spacing is at most the
    level's grid spacing (0: the DEM itself)."""
    ratio = geographic.spacing(z, tile) / min(footprint.dx, footprint.dy)
    top = max(footprint.width, footprint.height).bit_length()
    return min(max(0, math.floor(math.log2(ratio) + 1e-9)), top) if ratio >= 1 else 0


def grid_normals(grid, px, py, lons, lats, spacing):
    """Unit Earth-centred normals ``(n, 3)`` of a tile's height grid at its grid points
    ``(px, py)`` (longitudes ``lons``, latitudes ``lats``): ``grid`` has one point of
    margin a side, and the slopes are its central differences over ``spacing`` degrees,
    which the tiles sharing an edge compute from the same heights."""
    lam, phi = np.radians(lons), np.radians(lats)
    sin_phi, cos_phi = np.sin(phi), np.cos(phi)
    prime = wgs84.A / np.sqrt(1.0 - wgs84.E2 * sin_phi ** 2)  # radii of curvature
    meridian = prime * (1.0 - wgs84.E2) / (1.0 - wgs84.E2 * sin_phi ** 2)
    step = 2.0 * math.radians(spacing)
    rise_east = grid[py + 1, px + 2].astype(np.float64) - grid[py + 1, px]
    rise_north = grid[py, px + 1].astype(np.float64) - grid[py + 2, px + 1]
    along = step * prime * cos_phi
    slope_east = np.divide(rise_east, along, out=np.zeros_like(along), where=along > 1e-6)
    slope_north = rise_north / (step * meridian)
    up = np.column_stack([cos_phi * np.cos(lam), cos_phi * np.sin(lam), sin_phi])
    east = np.column_stack([-np.sin(lam), np.cos(lam), np.zeros_like(lam)])
    north = np.column_stack([-sin_phi * np.cos(lam), -sin_phi * np.sin(lam), cos_phi])
    normal = up - slope_east[:, None] * east - slope_north[:, None] * north
    return normal / np.linalg.norm(normal, axis=1, keepdims=True)


def slope_bound(footprint, pixels, p, spacing):
    """Metres per degree of longitude plus per degree of latitude that a level's surface,
    sampled from pyramid level ``p`` (``pixels``) every ``spacing`` degrees, rises at
    most: its bilinear slopes and the taper's, and no more than its whole height range
    over one spacing. A 360-degree DEM's seam cells count, and so does a pole's one height
    against the row beside it."""
    fp = footprint
    if fp.wraps:  # the seam cell, between the last column and the first
        pixels = np.concatenate([pixels, pixels[:, :1]], axis=1)
    rise_x = np.abs(np.diff(pixels, axis=1)) / (fp.dx * (1 << p))
    rise_y = np.abs(np.diff(pixels, axis=0)) / (fp.dy * (1 << p))
    if min(pixels.shape) > 1:  # a bilinear cell's steepest rise: its edges' along each axis
        cells = np.maximum(rise_x[1:], rise_x[:-1]) + np.maximum(rise_y[:, 1:], rise_y[:, :-1])
    else:
        cells = np.concatenate([rise_x.ravel(), rise_y.ravel()])
    # the taper's rise, L1 in degrees: at most sqrt(2) times its gradient's length
    taper = np.abs(pixels).max() * math.pi / (2 * fp.taper) * math.sqrt(2)
    span = max(float(pixels.max()), 0.0) - min(float(pixels.min()), 0.0)
    steepest = float(cells.max(initial=0.0))
    _, south, _, north = fp.bounds
    for pole, edge in ((90.0, north), (-90.0, south)):
        if fp.fade(abs(pole - edge)) > 0:  # the pole's row is one height: a rise to it
            rise = float(np.abs(pixels - fp.pole_height(pole)).max()) / spacing
            steepest = max(steepest, rise)
    return min(steepest + taper, 2 * span / spacing)
