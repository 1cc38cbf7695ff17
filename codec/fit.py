"""Least-squares vertex values for a fixed triangulation.

Given the mesh, the vertex values that minimise the squared error of the planes over all
pixels solve the normal equations ``(A^T A) v = A^T f``, where row ``p`` of ``A`` holds the
barycentric weights of pixel ``p`` in the triangle that owns it. ``A^T A`` is sparse,
symmetric and positive definite (every vertex owns its own pixel with weight 1); it is
kept as one 3x3 block per triangle and solved per channel by Jacobi-preconditioned
conjugate gradients. The fitted values are then rounded to the coded integer grid.

`region_fit` solves the same least squares over a few triangles only, with a few vertices
free and the others fixed (relocation judges a move by it): the normal equations are then
small and dense, built from each triangle's pixel sums in closed form per row and solved
by Cholesky. A thread keeps its scratch (`RegionFit`) and a cache of the sums of the
region's triangles (`TriangleSums`), which a candidate mostly leaves unchanged.
"""
from collections import namedtuple

import numpy as np

from . import delaunay, raster
from ._jit import jit, jit_inline, jit_noalloc, jit_step
from .raster import walk_next, walk_span, walk_start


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


# ---- least squares over a few triangles, some vertices fixed --------------------------

HASH_SLOTS = 2048  # a cache's triangles by vertex triple: at most 1/4 full

RegionFit = namedtuple("RegionFit", "normal rhs solution block corners moments sums squares")
"""One thread's scratch for `region_fit`: the normal equations ``normal`` (free x free)
and ``rhs`` (free x channels) and their ``solution``; one triangle's vertices ``corners``,
its pixel sums ``moments`` (of l0l0, l0l1, l0l2, l1l1, l1l2, l2l2 for the barycentrics
l_i), ``sums`` (l_i f for each channel's f) and ``squares`` (f^2), and ``block``: the
moments as the 3x3 block they add to the normal equations."""

TriangleSums = namedtuple("TriangleSums", "slot_visit slot_key corners moments sums squares")
"""One thread's cache of the pixel sums of the triangles of a `region_fit` with ``store``:
row k holds triangle k's vertices ``corners`` and its ``moments``, ``sums`` and
``squares`` (as in `RegionFit`). A hash table by vertex triple finds the row: ``slot_key``
holds the triple rotated to start at its least vertex and the row, ``slot_visit`` the
visit that filled the slot (a new visit finds the table empty; zero it to reuse a visit
number)."""


def region_scratch(max_free, max_triangles, channels):
    """Empty `RegionFit` and `TriangleSums` for fits of up to ``max_free`` free vertices
    over up to ``max_triangles`` triangles of ``channels`` channels."""
    if 4 * max_triangles > HASH_SLOTS:
        raise ValueError(f"at most {HASH_SLOTS // 4} triangles fit the cache's hash table")
    work = RegionFit(normal=np.empty((max_free, max_free)), rhs=np.empty((max_free, channels)),
                     solution=np.empty((max_free, channels)), block=np.empty((3, 3)),
                     corners=np.empty(3, np.int64), moments=np.empty(6),
                     sums=np.empty((3, channels)), squares=np.empty(channels))
    cache = TriangleSums(slot_visit=np.zeros(HASH_SLOTS, np.int64),
                         slot_key=np.empty((HASH_SLOTS, 4), np.int64),
                         corners=np.empty((max_triangles, 3), np.int64),
                         moments=np.empty((max_triangles, 6)),
                         sums=np.empty((max_triangles, 3, channels)),
                         squares=np.empty((max_triangles, channels)))
    return work, cache


@jit_noalloc
def _triangle_moments(x0, y0, x1, y1, x2, y2, image, moments, sums, squares):
    """The pixel sums of triangle ``(x0..y2)`` (`RegionFit`), over the pixels it owns.

    The barycentrics are affine along a row, so each row's sums are closed forms in its
    pixel count and its sums of f, x*f and f^2: the pixels are read once, in order, from
    the image itself (float32, which the cache holds better than prefix sums would).
    """
    height, width, channels = image.shape
    for i in range(6):
        moments[i] = 0.0
    for ch in range(channels):
        sums[0, ch] = 0.0
        sums[1, ch] = 0.0
        sums[2, ch] = 0.0
        squares[ch] = 0.0
    d = float((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0))
    if d <= 0:
        return
    inv = 1.0 / d
    a0 = -(y2 - y1) * inv
    a1 = -(y0 - y2) * inv
    a2 = -a0 - a1
    top = min(y0, y1, y2)
    edges = walk_start(x0, y0, x1, y1, x2, y2, top)
    for y in range(top, max(y0, y1, y2) + 1):
        lo, hi = walk_span(edges, y, width, height)
        edges = walk_next(edges)
        if lo > hi:
            continue
        # with u = x - lo: l_i = a_i u + k_i; n, su, suu are the counts of 1, u, u^2
        k0 = ((x2 - x1) * (y - y1) - (y2 - y1) * (lo - x1)) * inv
        k1 = ((x0 - x2) * (y - y2) - (y0 - y2) * (lo - x2)) * inv
        k2 = 1.0 - k0 - k1
        n = float(hi - lo + 1)
        su = n * (n - 1.0) / 2.0
        suu = (n - 1.0) * n * (2.0 * n - 1.0) / 6.0
        moments[0] += a0 * a0 * suu + 2.0 * a0 * k0 * su + k0 * k0 * n
        moments[1] += a0 * a1 * suu + (a0 * k1 + a1 * k0) * su + k0 * k1 * n
        moments[2] += a0 * a2 * suu + (a0 * k2 + a2 * k0) * su + k0 * k2 * n
        moments[3] += a1 * a1 * suu + 2.0 * a1 * k1 * su + k1 * k1 * n
        moments[4] += a1 * a2 * suu + (a1 * k2 + a2 * k1) * su + k1 * k2 * n
        moments[5] += a2 * a2 * suu + 2.0 * a2 * k2 * su + k2 * k2 * n
        for ch in range(channels):
            sf, suf, sff = 0.0, 0.0, 0.0
            for x in range(lo, hi + 1):
                f = float(image[y, x, ch])
                sf += f
                suf += (x - lo) * f
                sff += f * f
            sums[0, ch] += a0 * suf + k0 * sf
            sums[1, ch] += a1 * suf + k1 * sf
            sums[2, ch] += a2 * suf + k2 * sf
            squares[ch] += sff


@jit_inline
def _hash_slot(a, b, c):
    """Hash slot of the triangle (a, b, c) in the rotation starting at its least vertex."""
    if b < a and b < c:
        a, b, c = b, c, a
    elif c < a and c < b:
        a, b, c = c, a, b
    return ((a * 73856093) ^ (b * 19349663) ^ (c * 83492791)) & (HASH_SLOTS - 1), a, b, c


@jit_step
def _store(cache, triangles, k, visit, work):
    """Keep the sums in ``work`` as those of triangle ``triangles[k]``, in row k of the
    cache, and enter that row in the hash table (open addressing)."""
    for i in range(6):
        cache.moments[k, i] = work.moments[i]
    for ch in range(work.squares.shape[0]):
        cache.squares[k, ch] = work.squares[ch]
        for i in range(3):
            cache.sums[k, i, ch] = work.sums[i, ch]
    a, b, c = triangles[k, 0], triangles[k, 1], triangles[k, 2]
    cache.corners[k, 0], cache.corners[k, 1], cache.corners[k, 2] = a, b, c
    h, a, b, c = _hash_slot(a, b, c)
    while cache.slot_visit[h] == visit:
        h = (h + 1) & (HASH_SLOTS - 1)
    cache.slot_visit[h] = visit
    cache.slot_key[h, 0], cache.slot_key[h, 1], cache.slot_key[h, 2] = a, b, c
    cache.slot_key[h, 3] = k


@jit_step
def _cached(cache, triangles, k, moved, visit):
    """The cache's row of triangle ``triangles[k]`` (same cyclic order), or -1. Triangles
    with the vertex ``moved`` never match (their shape changed)."""
    a, b, c = triangles[k, 0], triangles[k, 1], triangles[k, 2]
    if a == moved or b == moved or c == moved:
        return -1
    h, a, b, c = _hash_slot(a, b, c)
    key = cache.slot_key
    while cache.slot_visit[h] == visit:
        if key[h, 0] == a and key[h, 1] == b and key[h, 2] == c:
            return key[h, 3]
        h = (h + 1) & (HASH_SLOTS - 1)
    return -1


@jit_step
def _triangle_sums(points, image, triangles, k, store, moved, visit, work, cache):
    """The pixel sums of triangle ``triangles[k]`` into ``work``, in its vertex order, or
    in that of ``cache.corners[j]`` for the returned ``j >= 0``.

    ``store``: keep them in the cache's row k; otherwise reuse the cache's, if the
    triangle is there unchanged (`_cached`)."""
    moments, sums, squares = work.moments, work.sums, work.squares
    j = -1 if store else _cached(cache, triangles, k, moved, visit)
    if j >= 0:
        for i in range(6):
            moments[i] = cache.moments[j, i]
        for ch in range(squares.shape[0]):
            squares[ch] = cache.squares[j, ch]
            for i in range(3):
                sums[i, ch] = cache.sums[j, i, ch]
        return j
    px, py = points.px, points.py
    a, b, c = triangles[k, 0], triangles[k, 1], triangles[k, 2]
    _triangle_moments(px[a], py[a], px[b], py[b], px[c], py[c], image, moments, sums, squares)
    if store:
        _store(cache, triangles, k, visit, work)
    return -1


@jit_step
def _cholesky_solve(normal, rhs, solution, nfree, error):
    """Solve ``normal solution = rhs`` (Cholesky, in place in normal's lower half);
    returns ``error - rhs . solution``, or inf if singular.

    The tiny ridge keeps vertices that own no pixel solvable."""
    trace = 0.0
    for i in range(nfree):
        trace += normal[i, i]
    ridge = 1e-12 * trace + 1e-12
    for i in range(nfree):
        for j in range(i + 1):
            s = normal[i, j] + (ridge if i == j else 0.0)
            for k in range(j):
                s -= normal[i, k] * normal[j, k]
            if i == j:
                if s <= 0.0:
                    return np.inf
                normal[i, i] = np.sqrt(s)
            else:
                normal[i, j] = s / normal[j, j]
    for ch in range(rhs.shape[1]):
        for i in range(nfree):
            s = rhs[i, ch]
            for k in range(i):
                s -= normal[i, k] * solution[k, ch]
            solution[i, ch] = s / normal[i, i]
        for i in range(nfree - 1, -1, -1):
            s = solution[i, ch]
            for k in range(i + 1, nfree):
                s -= normal[k, i] * solution[k, ch]
            solution[i, ch] = s / normal[i, i]
        for i in range(nfree):
            error -= rhs[i, ch] * solution[i, ch]
    return error


@jit_noalloc
def region_fit(points, image, free, triangles, count, nfree, store, moved, visit, work, cache):
    """Least squares over the pixels of ``triangles[:count]`` with the vertices ``u`` of
    ``free[u] >= 0`` free (unknown number ``free[u] < nfree``), the others at
    ``points.values``. Fills ``work.solution[:nfree]`` with the optimum and returns its
    squared error (inf if singular).

    ``points``: the vertices' ``px, py`` and ``values`` (n, channels); ``image`` (h, w,
    channels). ``store``: keep each triangle's pixel sums in ``cache`` under ``visit``;
    otherwise reuse those of its triangles that ``cache`` holds for ``visit`` and that do
    not have the vertex ``moved``."""
    channels = image.shape[2]
    normal, rhs, values = work.normal, work.rhs, points.values
    moments, sums, squares = work.moments, work.sums, work.squares
    normal[:nfree, :nfree] = 0.0
    rhs[:nfree, :] = 0.0
    const = 0.0
    block, corners = work.block, work.corners
    for k in range(count):
        j = _triangle_sums(points, image, triangles, k, store, moved, visit, work, cache)
        rows, r = (cache.corners, j) if j >= 0 else (triangles, k)
        corners[0], corners[1], corners[2] = rows[r, 0], rows[r, 1], rows[r, 2]
        block[0, 0], block[0, 1], block[0, 2] = moments[0], moments[1], moments[2]
        block[1, 0], block[1, 1], block[1, 2] = moments[1], moments[3], moments[4]
        block[2, 0], block[2, 1], block[2, 2] = moments[2], moments[4], moments[5]
        for ch in range(channels):
            const += squares[ch]
        for i in range(3):
            si = free[corners[i]]
            for ch in range(channels):
                if si >= 0:
                    rhs[si, ch] += sums[i, ch]
                else:
                    const -= 2.0 * values[corners[i], ch] * sums[i, ch]
            for j in range(3):
                sj = free[corners[j]]
                w = block[i, j]
                if si >= 0 and sj >= 0:
                    normal[si, sj] += w
                elif si >= 0:  # j fixed: moves to the right-hand side
                    for ch in range(channels):
                        rhs[si, ch] -= w * values[corners[j], ch]
                elif sj < 0:
                    for ch in range(channels):
                        const += w * values[corners[i], ch] * values[corners[j], ch]
    return _cholesky_solve(normal, rhs, work.solution, nfree, const)
