"""Exact, order-independent Delaunay triangulation of pixel positions.

Points are integer pixel coordinates ``(x, y)`` inside a ``width x height`` rectangle whose
four corners are always the first four points, so every later point lies inside or on the
hull and the hull is the rectangle. Predicates are exact in int64 up to ``MAX_SIDE`` pixels
a side. Cocircular ties are broken by symbolic perturbation of the lifted coordinate: each
point is lifted by an infinitesimal that grows with its raster order (``y`` then ``x``), so
the triangulation is a function of the point set alone, whatever the insertion order.

Layout (as in mapbox/delatin): triangle ``t`` owns half-edges ``3t, 3t+1, 3t+2``;
``tri[e]`` is the start vertex of half-edge ``e``, which runs to ``tri[next(e)]``;
``half[e]`` is the twin half-edge or -1 on the hull. Triangles have ``orient2d > 0``.
"""
from collections import namedtuple

import numpy as np

from ._jit import jit, jit_noalloc
from .format import MAX_SIDE  # the largest side for which int64 incircles are exact

Triangulation = namedtuple("Triangulation", "px py tri half count")
"""Flat arrays of a triangulation; ``count[0]`` points and ``count[1]`` triangles in use."""
# Its name before issue 23: numba's cache indexes written by earlier versions name the
# class, and unpickling them (before numba compares the source stamps) needs it.
Mesh = Triangulation

# Status codes returned by the kernels.
OK = 0
DUPLICATE = 1
OUTSIDE = 2


@jit_noalloc
def orient2d(ax, ay, bx, by, cx, cy):
    """Twice the signed area of ``abc``: positive when ``c`` is left of ``a -> b``."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@jit_noalloc
def incircle(ax, ay, bx, by, cx, cy, dx, dy):
    """Exact lifted determinant: positive when ``d`` is inside the circle of ``abc``."""
    adx = ax - dx
    ady = ay - dy
    bdx = bx - dx
    bdy = by - dy
    cdx = cx - dx
    cdy = cy - dy
    alift = adx * adx + ady * ady
    blift = bdx * bdx + bdy * bdy
    clift = cdx * cdx + cdy * cdy
    return (adx * (bdy * clift - cdy * blift)
            - ady * (bdx * clift - cdx * blift)
            + alift * (bdx * cdy - cdx * bdy))


@jit_noalloc
def _later(ax, ay, bx, by):
    """Raster order: is ``a`` after ``b`` (larger y, then larger x)?"""
    return ay > by or (ay == by and ax > bx)


@jit_noalloc
def in_circle(ax, ay, bx, by, cx, cy, dx, dy):
    """Is ``d`` inside the circle of the positively oriented ``abc``, ties perturbed?

    On an exact tie the point latest in raster order has the largest lift; the sign is
    then that of its cofactor, an orientation of the other three (never zero, since
    three distinct points of a circle are not collinear).
    """
    det = incircle(ax, ay, bx, by, cx, cy, dx, dy)
    if det != 0:
        return det > 0
    mx, my, which = ax, ay, 0
    if _later(bx, by, mx, my):
        mx, my, which = bx, by, 1
    if _later(cx, cy, mx, my):
        mx, my, which = cx, cy, 2
    if _later(dx, dy, mx, my):
        which = 3
    if which == 0:
        return orient2d(bx, by, cx, cy, dx, dy) > 0
    if which == 1:
        return orient2d(cx, cy, ax, ay, dx, dy) > 0
    if which == 2:
        return orient2d(ax, ay, bx, by, dx, dy) > 0
    return False  # lifting d moves it outside


@jit_noalloc
def _link(half, e, f):
    half[e] = f
    if f >= 0:
        half[f] = e


@jit_noalloc
def _set_triangle(tri, half, t, a, b, c, ha, hb, hc):
    tri[3 * t] = a
    tri[3 * t + 1] = b
    tri[3 * t + 2] = c
    _link(half, 3 * t, ha)
    _link(half, 3 * t + 1, hb)
    _link(half, 3 * t + 2, hc)


@jit_noalloc
def _mark(t, dirty, is_dirty, n_dirty):
    """Remember that triangle ``t`` changed; returns the new dirty count."""
    if is_dirty.shape[0] > 0 and not is_dirty[t]:
        is_dirty[t] = True
        dirty[n_dirty] = t
        n_dirty += 1
    return n_dirty


@jit_noalloc
def legalize(mesh, stack, n_stack, dirty, is_dirty, n_dirty):
    """Lawson flips from the half-edges on ``stack`` (each opposite the new point)."""
    tri, half, px, py = mesh.tri, mesh.half, mesh.px, mesh.py
    while n_stack > 0:
        n_stack -= 1
        e = stack[n_stack]
        f = half[e]
        if f < 0:
            continue
        t = e // 3
        en = 3 * t + (e + 1) % 3
        ep = 3 * t + (e + 2) % 3
        u = f // 3
        fn = 3 * u + (f + 1) % 3
        fp = 3 * u + (f + 2) % 3
        a, b, p, d = tri[e], tri[en], tri[ep], tri[fp]
        if not in_circle(px[a], py[a], px[b], py[b], px[p], py[p], px[d], py[d]):
            continue
        # Quad a, d, b, p: replace diagonal a-b by p-d; t = (d, p, a), u = (p, d, b).
        h_pa, h_bp, h_ad, h_db = half[ep], half[en], half[fn], half[fp]
        tri[e], tri[en], tri[ep] = d, p, a
        tri[f], tri[fn], tri[fp] = p, d, b
        _link(half, e, f)
        _link(half, en, h_pa)
        _link(half, ep, h_ad)
        _link(half, fn, h_db)
        _link(half, fp, h_bp)
        n_dirty = _mark(t, dirty, is_dirty, n_dirty)
        n_dirty = _mark(u, dirty, is_dirty, n_dirty)
        stack[n_stack] = ep
        stack[n_stack + 1] = fn
        n_stack += 2
    return n_dirty


@jit_noalloc
def insert(mesh, p, t, stack, dirty, is_dirty, n_dirty):
    """Insert point ``p`` into triangle ``t``, which contains it (inside or on an edge).

    Returns the new dirty count, or -1 if ``p`` is a vertex of ``t`` or outside it.
    """
    tri, half, px, py, count = mesh.tri, mesh.half, mesh.px, mesh.py, mesh.count
    t = np.int64(t)
    x, y = px[p], py[p]
    on_edge = -1
    for i in range(3):
        a = tri[3 * t + i]
        b = tri[3 * t + (i + 1) % 3]
        o = orient2d(px[a], py[a], px[b], py[b], x, y)
        if o < 0:
            return -1
        if o == 0:
            if on_edge >= 0:
                return -1
            on_edge = 3 * t + i
    n_tri = count[1]
    if on_edge < 0:
        v0, v1, v2 = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
        h0, h1, h2 = half[3 * t], half[3 * t + 1], half[3 * t + 2]
        t1, t2 = n_tri, n_tri + 1
        _set_triangle(tri, half, t, v0, v1, p, h0, 3 * t1 + 2, 3 * t2 + 1)
        _set_triangle(tri, half, t1, v1, v2, p, h1, 3 * t2 + 2, 3 * t + 1)
        _set_triangle(tri, half, t2, v2, v0, p, h2, 3 * t + 2, 3 * t1 + 1)
        count[1] = n_tri + 2
        stack[0], stack[1], stack[2] = 3 * t, 3 * t1, 3 * t2
        n_stack = 3
        for s in (t, t1, t2):
            n_dirty = _mark(s, dirty, is_dirty, n_dirty)
    else:
        e = on_edge
        en = 3 * t + (e + 1) % 3
        ep = 3 * t + (e + 2) % 3
        a, b, c = tri[e], tri[en], tri[ep]
        h_bc, h_ca = half[en], half[ep]
        f = half[e]
        t1 = n_tri
        if f < 0:
            _set_triangle(tri, half, t, a, p, c, -1, 3 * t1 + 2, h_ca)
            _set_triangle(tri, half, t1, p, b, c, -1, h_bc, 3 * t + 1)
            count[1] = n_tri + 1
            stack[0], stack[1] = 3 * t + 2, 3 * t1 + 1
            n_stack = 2
            for s in (t, t1):
                n_dirty = _mark(s, dirty, is_dirty, n_dirty)
        else:
            u = f // 3
            fn = 3 * u + (f + 1) % 3
            fp = 3 * u + (f + 2) % 3
            d = tri[fp]
            h_ad, h_db = half[fn], half[fp]
            u1 = n_tri + 1
            _set_triangle(tri, half, t, a, p, c, 3 * u1, 3 * t1 + 2, h_ca)
            _set_triangle(tri, half, t1, p, b, c, 3 * u, h_bc, 3 * t + 1)
            _set_triangle(tri, half, u, b, p, d, 3 * t1, 3 * u1 + 2, h_db)
            _set_triangle(tri, half, u1, p, a, d, 3 * t, h_ad, 3 * u + 1)
            count[1] = n_tri + 2
            stack[0], stack[1], stack[2], stack[3] = 3 * t + 2, 3 * t1 + 1, 3 * u + 2, 3 * u1 + 1
            n_stack = 4
            for s in (t, t1, u, u1):
                n_dirty = _mark(s, dirty, is_dirty, n_dirty)
    return legalize(mesh, stack, n_stack, dirty, is_dirty, n_dirty)


@jit_noalloc
def locate(mesh, x, y, t):
    """Walk from triangle ``t`` to one that contains ``(x, y)``; -1 if it is outside."""
    tri, half, px, py = mesh.tri, mesh.half, mesh.px, mesh.py
    # A visibility walk ends on Delaunay triangulations; the cap only guards corrupt meshes.
    for _ in range(mesh.count[1] + 3):
        moved = False
        for i in range(3):
            a = tri[3 * t + i]
            b = tri[3 * t + (i + 1) % 3]
            if orient2d(px[a], py[a], px[b], py[b], x, y) < 0:
                f = half[3 * t + i]
                if f < 0:
                    return -1
                t = f // 3
                moved = True
                break
        if not moved:
            return t
    return -1


@jit
def init_rectangle(mesh, width, height):
    """Points 0-3 are the corners (0,0), (w-1,0), (0,h-1), (w-1,h-1); two triangles."""
    px, py = mesh.px, mesh.py
    px[0], py[0] = 0, 0
    px[1], py[1] = width - 1, 0
    px[2], py[2] = 0, height - 1
    px[3], py[3] = width - 1, height - 1
    mesh.half[:6] = -1
    _set_triangle(mesh.tri, mesh.half, 0, 0, 1, 3, -1, -1, -1)
    _set_triangle(mesh.tri, mesh.half, 1, 0, 3, 2, 2, -1, -1)
    mesh.count[0] = 4
    mesh.count[1] = 2
    stack = np.empty(2, np.int64)
    stack[0] = 2
    no_dirty = np.empty(0, np.int64)
    legalize(mesh, stack, 1, no_dirty, np.empty(0, np.bool_), 0)


def flip_stack(mesh):
    """Scratch space for `insert_all`'s flips, for a mesh of this capacity."""
    return np.empty(max(64, 2 * len(mesh.tri) // 3 + 8), np.int64)


@jit
def insert_all(mesh, order, stack):
    """Insert points ``order`` (indices already stored in px/py) by walking; status code.

    ``stack`` is scratch space (`flip_stack`).
    """
    no_dirty = np.empty(0, np.int64)
    no_flags = np.empty(0, np.bool_)
    t = 0
    for p in order:
        t = locate(mesh, mesh.px[p], mesh.py[p], t)
        if t < 0:
            return OUTSIDE
        if insert(mesh, p, t, stack, no_dirty, no_flags, np.int64(0)) < 0:  # one signature
            return DUPLICATE
        mesh.count[0] += 1
    return OK


@jit
def hilbert_keys(x, y, order):
    """Hilbert-curve index of each point on a ``2**order`` grid (for coherent walks)."""
    keys = np.empty(x.shape[0], np.int64)
    n = np.int64(1) << order
    for i in range(x.shape[0]):
        xi, yi, d = np.int64(x[i]), np.int64(y[i]), np.int64(0)
        s = n >> 1
        while s > 0:
            rx = 1 if (xi & s) > 0 else 0
            ry = 1 if (yi & s) > 0 else 0
            d += s * s * ((3 * rx) ^ ry)
            if ry == 0:
                if rx == 1:
                    xi = n - 1 - xi
                    yi = n - 1 - yi
                xi, yi = yi, xi
            s >>= 1
        keys[i] = d
    return keys


def check_size(width, height):
    """Raise ``ValueError`` unless a ``width x height`` image can be triangulated exactly."""
    if width < 1 or height < 1:
        raise ValueError(f"image size {width}x{height} is empty")
    if width > MAX_SIDE or height > MAX_SIDE:
        raise ValueError(
            f"image size {width}x{height} exceeds {MAX_SIDE} pixels a side, the limit of "
            "exact int64 Delaunay predicates")


def empty_mesh(capacity):
    """Arrays for up to ``capacity`` points (and the ``2 * capacity`` triangles they make)."""
    capacity = max(int(capacity), 4)
    n_half = 3 * (2 * capacity)
    return Triangulation(np.zeros(capacity, np.int64), np.zeros(capacity, np.int64),
                         np.full(n_half, -1, np.int32), np.full(n_half, -1, np.int32),
                         np.zeros(2, np.int64))


def grow_mesh(mesh, capacity):
    """A copy of ``mesh`` with room for ``capacity`` points."""
    bigger = empty_mesh(capacity)
    n, h = mesh.count[0], 3 * mesh.count[1]
    bigger.px[:n], bigger.py[:n] = mesh.px[:n], mesh.py[:n]
    bigger.tri[:h], bigger.half[:h] = mesh.tri[:h], mesh.half[:h]
    bigger.count[:] = mesh.count
    return bigger


def add_points(mesh, xy):
    """Insert the points ``xy`` (n, 2) into ``mesh`` in place, in a Hilbert order.

    Raises ``ValueError`` for points outside the rectangle or already present; the
    mesh must have room (see `grow_mesh`).
    """
    xy = np.asarray(xy, dtype=np.int64).reshape(-1, 2)
    first = int(mesh.count[0])
    if first + len(xy) > len(mesh.px):
        raise ValueError("mesh capacity exceeded")
    width, height = int(mesh.px[3]) + 1, int(mesh.py[3]) + 1
    x, y = xy[:, 0], xy[:, 1]
    if len(xy) and (x.min() < 0 or y.min() < 0 or x.max() >= width or y.max() >= height):
        raise ValueError(f"point outside the {width}x{height} image")
    order_bits = max(1, int(max(width, height) - 1).bit_length())
    order = np.argsort(hilbert_keys(x, y, order_bits), kind="stable")
    mesh.px[first:first + len(xy)] = x
    mesh.py[first:first + len(xy)] = y
    status = insert_all(mesh, (first + order).astype(np.int64), flip_stack(mesh))
    if status == DUPLICATE:
        raise ValueError("duplicate point")
    if status == OUTSIDE:
        raise ValueError("point outside the triangulation")


def triangulate(xy, width, height):
    """Delaunay triangulation of pixel positions in a ``width x height`` image.

    Parameters
    ----------
    xy : array_like of int, shape (n, 2)
        Distinct ``(x, y)`` pixel positions; the four image corners are added first
        (they must not be repeated in ``xy``).
    width, height : int
        Image size, both >= 2 and <= `MAX_SIDE`.

    Returns
    -------
    points : ndarray of int64, shape (n + 4, 2)
        The corners, then ``xy``, in that order.
    triangles : ndarray of int32, shape (m, 3)
        Vertex indices into ``points``, each triangle with ``orient2d > 0``; the same
        set of triangles for any order of ``xy``.
    """
    check_size(width, height)
    if width < 2 or height < 2:
        raise ValueError("a triangulation needs an image at least 2x2")
    xy = np.asarray(xy, dtype=np.int64).reshape(-1, 2)
    mesh = empty_mesh(len(xy) + 4)
    init_rectangle(mesh, width, height)
    add_points(mesh, xy)
    return mesh_points(mesh), mesh_triangles(mesh)


def mesh_points(mesh):
    n = int(mesh.count[0])
    return np.stack([mesh.px[:n], mesh.py[:n]], axis=1)


def mesh_triangles(mesh):
    return mesh.tri[:3 * int(mesh.count[1])].reshape(-1, 3).copy()
