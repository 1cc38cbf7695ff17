"""Least-squares vertex values for a fixed triangulation.

Given the mesh, the vertex values that minimise the squared error of the planes over all
pixels solve the normal equations ``(A^T A) v = A^T f``, where row ``p`` of ``A`` holds the
barycentric weights of pixel ``p`` in the triangle that owns it. ``A^T A`` is sparse,
symmetric and positive definite (every vertex owns its own pixel with weight 1); it is
kept as one 3x3 block per triangle and solved per channel by Jacobi-preconditioned
conjugate gradients. The fitted values are then rounded to the coded integer grid.
"""
import numpy as np

from . import delaunay, raster
from ._jit import jit


@jit
def _normal_equations(tri, px, py, f, blocks, rhs):
    height, width, channels = f.shape
    for t in range(tri.shape[0]):
        a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
        x0, y0, x1, y1, x2, y2 = px[a], py[a], px[b], py[b], px[c], py[c]
        d = float((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0))
        for y in range(min(y0, y1, y2), max(y0, y1, y2) + 1):
            lo, hi = raster.row_span(x0, y0, x1, y1, x2, y2, y, width, height)
            for x in range(lo, hi + 1):
                l0 = ((x2 - x1) * (y - y1) - (y2 - y1) * (x - x1)) / d
                l1 = ((x0 - x2) * (y - y2) - (y0 - y2) * (x - x2)) / d
                l2 = 1.0 - l0 - l1
                blocks[t, 0, 0] += l0 * l0
                blocks[t, 0, 1] += l0 * l1
                blocks[t, 0, 2] += l0 * l2
                blocks[t, 1, 1] += l1 * l1
                blocks[t, 1, 2] += l1 * l2
                blocks[t, 2, 2] += l2 * l2
                for ch in range(channels):
                    v = f[y, x, ch]
                    rhs[a, ch] += l0 * v
                    rhs[b, ch] += l1 * v
                    rhs[c, ch] += l2 * v
        blocks[t, 1, 0] = blocks[t, 0, 1]
        blocks[t, 2, 0] = blocks[t, 0, 2]
        blocks[t, 2, 1] = blocks[t, 1, 2]


@jit
def _matvec(tri, blocks, x, out):
    out[:] = 0.0
    for t in range(tri.shape[0]):
        for i in range(3):
            s = 0.0
            for j in range(3):
                s += blocks[t, i, j] * x[tri[t, j]]
            out[tri[t, i]] += s


@jit
def _dot(a, b):
    """Plain loop: numba's np.dot would need scipy's BLAS."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@jit
def _conjugate_gradients(tri, blocks, rhs, x, iterations, tolerance):
    n = x.shape[0]
    diag = np.zeros(n)
    for t in range(tri.shape[0]):
        for i in range(3):
            diag[tri[t, i]] += blocks[t, i, i]
    ax = np.empty(n)
    _matvec(tri, blocks, x, ax)
    r = rhs - ax
    z = r / diag
    p = z.copy()
    rz = _dot(r, z)
    stop = tolerance * tolerance * max(_dot(rhs, rhs), 1e-300)
    for _ in range(iterations):
        if _dot(r, r) <= stop:
            break
        _matvec(tri, blocks, p, ax)
        alpha = rz / _dot(p, ax)
        x += alpha * p
        r -= alpha * ax
        z = r / diag
        rz_new = _dot(r, z)
        p = z + (rz_new / rz) * p
        rz = rz_new
    return x


def least_squares_fit(points, triangles, image, start, iterations=500, tolerance=1e-7):
    """Vertex values minimising the squared error of the planes over all pixels.

    Parameters
    ----------
    points : ndarray of int, shape (n, 2)
    triangles : ndarray of int, shape (m, 3)
        A triangulation of ``points`` covering the image (not a line).
    image : ndarray of float64, shape (h, w, channels)
        The image in the coded value domain.
    start : ndarray, shape (n, channels)
        Initial values (the image at the vertices), also the fallback for a channel
        where the solver fails.

    Returns
    -------
    ndarray of float64, shape (n, channels)
        The fit, in coded steps; see `on_grid` for values a file can hold.
    """
    points = np.asarray(points, np.int64)
    tri = np.ascontiguousarray(triangles, np.int64)
    n, channels = len(points), image.shape[2]
    blocks = np.zeros((len(tri), 3, 3))
    rhs = np.zeros((n, channels))
    _normal_equations(tri, points[:, 0].copy(), points[:, 1].copy(), image, blocks, rhs)
    out = np.empty((n, channels))
    for ch in range(channels):
        x = _conjugate_gradients(tri, blocks, np.ascontiguousarray(rhs[:, ch]),
                                 np.asarray(start[:, ch], np.float64).copy(), iterations,
                                 tolerance)
        out[:, ch] = x if np.isfinite(x).all() else start[:, ch]
    return out


def delaunay_fit(points, image, start):
    """The Delaunay triangles of ``points`` (the four image corners first) and the
    `least_squares_fit` values over them: ``(triangles, values)``."""
    height, width = image.shape[:2]
    _, triangles = delaunay.triangulate(points[4:], width, height)
    return triangles, least_squares_fit(points, triangles, image, start)


def on_grid(values, image, scale=1.0):
    """``values / scale`` rounded half up and clipped to each channel's range in ``image``.

    Returns int64 vertex values in units of ``scale`` coded steps.
    """
    lo = np.floor(image.min(axis=(0, 1)) / scale)
    hi = np.ceil(image.max(axis=(0, 1)) / scale)
    return np.floor(np.clip(values / scale, lo, hi) + 0.5).astype(np.int64)
