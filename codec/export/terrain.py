"""Cesium quantized-mesh 1.0 terrain tiles (github.com/CesiumGS/quantized-mesh).

`tile_bytes` writes a tile from its quantized vertices: ``u, v`` (0 .. 32767 across the
tile's rectangle, west to east and south to north), height codes (0 .. 32767 between the
header's minimum and maximum height), counter-clockwise triangles, optionally the
``octvertexnormals`` extension. The header (centre, bounding sphere, horizon occlusion
point) is computed in float64 from the vertices as Cesium decodes them. Written here, not
through quantized-mesh-encoder: that package rounds longitudes to float32 (7.6e-6 degrees
at longitude 100, ten ``u`` steps of a level-14 tile), truncates ``u``, ``v`` and heights
instead of rounding them, gives the horizon occlusion point outside the ellipsoid-scaled
frame the format asks for, and cannot take the height range a tile set needs on a shared
edge (`codec.tiles.terrain`).

`quantized_mesh_bytes` writes one georeferenced `codec.export.Mesh` (a whole .tri file) as
a tile spanning its vertices: the encoder lists the vertices on each border (west, south,
east, north), which clients use to hang skirts that hide the cracks between tiles of
different levels of detail.
"""
import struct

import numpy as np

from .. import wgs84
from ..metadata import MODEL_GEOGRAPHIC, MODEL_UNKNOWN

QUANTIZED = 32767  # u, v and heights are 0 .. 32767
_SCALED = np.array([wgs84.A, wgs84.A, wgs84.B])  # the ellipsoid-scaled frame's axes
NORMALS_EXTENSION = 1  # octvertexnormals
_HEADER = struct.Struct("<3d2f4d3d")
_FAR = 1e8  # scaled-space magnitude of an occlusion point no horizon hides


def geodetic_to_ecef(lon, lat, height):
    """Earth-centred, Earth-fixed metres of WGS84 longitudes, latitudes (degrees) and
    heights (metres), ``(n, 3)``."""
    lam, phi = np.radians(lon), np.radians(lat)
    n = wgs84.A / np.sqrt(1.0 - wgs84.E2 * np.sin(phi) ** 2)
    return np.column_stack([(n + height) * np.cos(phi) * np.cos(lam),
                            (n + height) * np.cos(phi) * np.sin(lam),
                            (n * (1.0 - wgs84.E2) + height) * np.sin(phi)])


def oct_encode(normals):
    """Unit vectors ``(n, 3)`` as two bytes each, as Cesium's
    ``AttributeCompression.octEncode`` (range 255, rounded half up)."""
    p = normals / np.abs(normals).sum(axis=1, keepdims=True)
    x, y = p[:, 0], p[:, 1]
    below = normals[:, 2] < 0
    fx = np.where(below, (1.0 - np.abs(y)) * np.where(x < 0, -1.0, 1.0), x)
    fy = np.where(below, (1.0 - np.abs(x)) * np.where(y < 0, -1.0, 1.0), y)
    xy = np.column_stack([fx, fy])
    return np.floor((np.clip(xy, -1.0, 1.0) * 0.5 + 0.5) * 255.0 + 0.5).astype(np.uint8)


def _occlusion_point(points, centre):
    """The horizon occlusion point in the ellipsoid-scaled frame (Cesium's
    ``EllipsoidalOccluder.computeHorizonCullingPointFromVertices``); where no point along
    the centre's direction hides the tile behind the horizon (a vertex a quarter of the
    globe away), one so far out that no horizon hides it."""
    direction = centre / _SCALED
    direction = direction / np.linalg.norm(direction)
    scaled = points / _SCALED
    magnitude = np.linalg.norm(scaled, axis=1)
    unit = scaled / magnitude[:, None]
    magnitude = np.maximum(magnitude, 1.0)
    cos_alpha = unit @ direction
    sin_alpha = np.linalg.norm(np.cross(unit, direction), axis=1)
    cos_beta = 1.0 / magnitude
    sin_beta = np.sqrt(magnitude ** 2 - 1.0) * cos_beta
    with np.errstate(divide="ignore"):
        candidates = 1.0 / (cos_alpha * cos_beta - sin_alpha * sin_beta)
    if not (np.isfinite(candidates).all() and (candidates > 0).all()):
        return direction * _FAR
    return direction * candidates.max()


def _first_use_order(faces, n):
    """Vertices in the order the triangles first use them (the high-water-mark code of
    the indices needs it) and the renumbering of the faces."""
    flat = faces.ravel()
    _, first = np.unique(flat, return_index=True)
    order = flat[np.sort(first)]
    renumber = np.full(n, -1, np.int64)
    renumber[order] = np.arange(len(order))
    return order, renumber[faces]


def _zigzag_deltas(values):
    d = np.diff(values.astype(np.int64), prepend=0)
    return ((d << 1) ^ (d >> 63)).astype("<u2")


def tile_bytes(rectangle, u, v, codes, height_range, faces, normals=None):
    """A quantized-mesh tile (not compressed).

    Parameters
    ----------
    rectangle : (west, south, east, north)
        The tile's degrees (its tiling scheme's).
    u, v, codes : ndarray (n,) int
        Quantized positions and heights, 0 .. 32767.
    height_range : (minimum, maximum)
        Metres of height codes 0 and 32767 (the header's minimum and maximum height).
    faces : ndarray (m, 3) int
        Triangles, counter-clockwise in ``(u, v)``.
    normals : ndarray (n, 3), optional
        Unit normals in Earth-centred coordinates: the ``octvertexnormals`` extension.
    """
    u, v, codes = (np.asarray(a, np.int64) for a in (u, v, codes))
    if min(u.min(), v.min(), codes.min()) < 0 or max(u.max(), v.max(),
                                                     codes.max()) > QUANTIZED:
        raise ValueError("quantized-mesh u, v and heights must be 0 .. 32767")
    order, faces = _first_use_order(np.asarray(faces, np.int64), len(u))
    u, v, codes = u[order], v[order], codes[order]
    west, south, east, north = rectangle
    low, high = (float(np.float32(h)) for h in height_range)  # as the header holds them
    points = geodetic_to_ecef(west + u / QUANTIZED * (east - west),
                              south + v / QUANTIZED * (north - south),
                              low + codes / QUANTIZED * (high - low))
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    radius = float(np.linalg.norm(points - centre, axis=1).max())
    occlusion = _occlusion_point(points, centre)
    out = [_HEADER.pack(*centre, low, high, *centre, radius, *occlusion),
           struct.pack("<I", len(u)), _zigzag_deltas(u).tobytes(),
           _zigzag_deltas(v).tobytes(), _zigzag_deltas(codes).tobytes()]
    wide = len(u) > 65536
    index = np.dtype("<u4" if wide else "<u2")
    size = sum(len(b) for b in out)
    out.append(bytes(-size % index.itemsize))  # indices aligned to their width
    flat = faces.ravel()
    highest = np.concatenate([[0], np.maximum.accumulate(flat)[:-1] + 1])
    out += [struct.pack("<I", len(faces)), (highest - flat).astype(index).tobytes()]
    for on_edge, along in ((u == 0, v), (v == 0, u), (u == QUANTIZED, v), (v == QUANTIZED, u)):
        listed = np.flatnonzero(on_edge)
        listed = listed[np.argsort(along[listed], kind="stable")]
        out += [struct.pack("<I", len(listed)), listed.astype(index).tobytes()]
    if normals is not None:
        encoded = oct_encode(np.asarray(normals, np.float64)[order]).tobytes()
        out += [struct.pack("<BI", NORMALS_EXTENSION, len(encoded)), encoded]
    return b"".join(out)


def quantized_mesh_bytes(mesh):
    """The quantized-mesh tile of a georeferenced `codec.export.Mesh`."""
    georef = mesh.georef
    if georef is None:
        raise ValueError("a quantized-mesh tile needs longitude/latitude coordinates: give "
                         "the transform to degrees (or encode a georeferenced file)")
    if georef.model not in (MODEL_GEOGRAPHIC, MODEL_UNKNOWN) or georef.epsg not in (None,
                                                                                   4326):
        raise ValueError(f"a quantized-mesh tile needs EPSG:4326 longitude/latitude, not "
                         f"EPSG:{georef.epsg}: reproject the grid first")
    a, b, _, d, e, _ = georef.transform
    if b != 0 or d != 0:
        raise ValueError("a quantized-mesh tile needs a north-up transform (b = d = 0)")
    lon, lat, height = mesh.vertices.T
    if np.abs(lon).max() > 180 or np.abs(lat).max() > 90:
        raise ValueError("coordinates outside longitude -180..180, latitude -90..90: the "
                         "transform is not to degrees")
    rectangle = (lon.min(), lat.min(), lon.max(), lat.max())
    low, high = float(height.min()), float(height.max())

    def quantized(values, lo, hi):
        if hi == lo:
            return np.zeros(len(values), np.int64)
        return np.floor((values - lo) / (hi - lo) * QUANTIZED + 0.5).astype(np.int64)

    return tile_bytes(rectangle, quantized(lon, rectangle[0], rectangle[2]),
                      quantized(lat, rectangle[1], rectangle[3]), quantized(height, low, high),
                      (low, high), mesh.faces)
