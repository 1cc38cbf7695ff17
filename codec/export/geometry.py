"""A .tri file's mesh in 3D coordinates: what every export format writes."""
from dataclasses import dataclass

import numpy as np

from ..decoder import decode_mesh
from ..format import MAX_PIXELS, read_header
from ..metadata import Georef, read_metadata

_LUMA = np.array([0.299, 0.587, 0.114])  # ITU-R BT.601, for the heights of colour images


@dataclass
class Mesh:
    """A triangle mesh with z up.

    Attributes
    ----------
    vertices : ndarray (n, 3) float64
        ``x, y, z`` of each vertex (see `codec.export`).
    faces : ndarray (m, 3) int64
        Vertex indices, counter-clockwise seen from +z.
    colors : ndarray (n, 3) uint8 or None
        RGB of each vertex, for colour images.
    pixels : ndarray (n, 2) int64
        The pixel ``(column, row)`` of each vertex.
    width, height : int
        The image size in pixels.
    georef : Georef or None
        The georeferencing the coordinates are in (None: pixels).
    """
    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    pixels: np.ndarray
    width: int
    height: int
    georef: Georef = None

    def edges(self):
        """Vertex indices on the west, south, east and north borders of the image."""
        x, y = self.pixels[:, 0], self.pixels[:, 1]
        return (np.flatnonzero(x == 0), np.flatnonzero(y == self.height - 1),
                np.flatnonzero(x == self.width - 1), np.flatnonzero(y == 0))


def build_mesh(data, *, transform=None, pixels=False, z_scale=None, level=None,
               max_pixels=MAX_PIXELS):
    """The `Mesh` of .tri bytes.

    Parameters
    ----------
    data : bytes
        A .tri file.
    transform : Georef or 6 numbers, optional
        Georeferencing: a `codec.metadata.Georef` or its affine ``(a, b, c, d, e, f)``. By
        default the file's own (its ``geor`` chunk), if it has one.
    pixels : bool
        Pixel coordinates even if the file is georeferenced.
    z_scale : float, optional
        Heights are the sample values times this; by default 1 for gray images and
        elevation grids, 0 (flat) for colour images, whose height is their luma.
    level : int, optional
        The mesh of levels ``0..level`` only (fewer triangles).
    max_pixels : int or None
        Refuse larger images, as `codec.decode` does (None: no limit).
    """
    header = read_header(data, max_pixels=max_pixels)
    if header.width < 2 or header.height < 2:
        raise ValueError(f"a {header.width}x{header.height} image has no triangles")
    points, values, triangles = decode_mesh(data, level=level, strict=True,
                                            max_pixels=max_pixels)
    georef = None
    if not pixels:
        if transform is None:
            georef = read_metadata(header.chunks).georef
        else:
            georef = transform if isinstance(transform, Georef) else Georef(tuple(transform))
    values = values.astype(np.float64)
    colour = values.shape[1] >= 3
    if z_scale is None:
        z_scale = 0.0 if colour else 1.0
    heights = values[:, :3] @ _LUMA if colour else values[:, 0]
    if georef is None:
        xy = np.stack([points[:, 0], header.height - 1 - points[:, 1]], axis=1)
        det = -1.0
    else:
        xy = georef.pixel_centres(points)
        a, b, _, d, e, _ = georef.transform
        det = a * e - b * d
    vertices = np.column_stack([xy.astype(np.float64), z_scale * heights])
    faces = triangles.astype(np.int64)
    if det < 0:  # the map to x, y mirrors: keep the triangles counter-clockwise
        faces = faces[:, [0, 2, 1]]
    colors = None
    if colour:
        if header.dtype.kind in "ui":
            top = float(np.iinfo(header.dtype).max)
        else:  # float colour images: their own maximum is white
            top = max(float(values[:, :3].max()), np.finfo(np.float64).tiny)
        colors = np.clip(np.rint(values[:, :3] * (255 / top)), 0, 255).astype(np.uint8)
    return Mesh(vertices, faces, colors, points.astype(np.int64), header.width,
                header.height, georef)
