"""Bit-exact rasterization of a triangulated image.

Pixel ownership. Pixel ``p`` belongs to the triangle that contains ``p + t*d`` for all
small ``t > 0``, where ``d = (sx, sy*eps)`` points into the image: ``sx = +1`` except in
the last column (-1), ``sy = +1`` except in the last row (-1), ``eps`` infinitesimal. No
edge has that direction, so every pixel of the image belongs to exactly one triangle. For
an edge ``a -> b`` with orientation ``o = orient2d(a, b, p)`` the pixel is on the inner
side when ``o > 0``, or when ``o == 0`` and ``(bx-ax)*sy*eps - (by-ay)*sx > 0``.

Plane values. With the triangle's vertices ``v0, v1, v2``, integer values ``z0, z1, z2``,
``D = orient2d(v0, v1, v2) > 0`` and barycentric weights ``w0 = orient2d(v1, v2, p)``,
``w1 = orient2d(v2, v0, p)``, ``w2 = orient2d(v0, v1, p)``, the value at ``p`` is
``floor((2*(z0*w0 + z1*w1 + z2*w2) + D) / (2*D))``: the exact plane rounded half up.
Along a row it is stepped exactly by quotient and remainder, never by floats.

Images of one row or one column have no triangles; their points are joined in order by
segments, drawn with the same rounding (`rasterize_line`).
"""
import numpy as np

from ._jit import jit, jit_inline, jit_noalloc
from .delaunay import locate

_NONE = np.int64(1) << 40  # beyond any image side: an unbounded span end


@jit_inline
def _crossing(ax, ay, bx, by, y):
    """Where edge ``a -> b`` (not horizontal) crosses row ``y``, and its move per row.

    The crossing is ``x + rem / m`` with ``m = |dy|`` and ``0 <= rem < m``; one row down
    it moves by ``step + step_rem / m``. Returns ``(x, rem, m, step, step_rem)``.
    """
    dy = by - ay
    s = bx - ax if dy > 0 else ax - bx
    m = abs(dy)
    num = s * (y - ay)
    q = num // m
    step = s // m
    return ax + q, num - q * m, m, step, s - step * m


@jit_inline
def _flat_bound(dx, ay, y, height):
    """The x range of row ``y`` on the inner side of a horizontal edge: all or nothing."""
    v = dx * (y - ay)
    if v > 0 or (v == 0 and (dx > 0) == (y < height - 1)):
        return -_NONE, _NONE
    return _NONE, -_NONE


@jit_inline
def _cross_bound(dy, x, rem, width):
    """The x range on the inner side of an edge that crosses the row at ``x + rem / |dy|``."""
    exact = rem == 0 and x != width - 1
    if dy < 0:  # inner side is right of the crossing
        return (x if exact else x + 1), _NONE
    return -_NONE, (x - 1 if exact else x)


@jit_noalloc
def _edge_span(ax, ay, bx, by, y, width, height):
    """The x range ``[lo, hi]`` of row ``y`` on the inner side of edge ``a -> b``."""
    if by == ay:
        return _flat_bound(bx - ax, ay, y, height)
    x, rem, _, _, _ = _crossing(ax, ay, bx, by, y)
    return _cross_bound(by - ay, x, rem, width)


@jit_noalloc
def row_span(x0, y0, x1, y1, x2, y2, y, width, height):
    """Pixels ``lo..hi`` of row ``y`` owned by triangle ``(v0, v1, v2)`` (empty if lo > hi)."""
    lo0, hi0 = _edge_span(x0, y0, x1, y1, y, width, height)
    lo1, hi1 = _edge_span(x1, y1, x2, y2, y, width, height)
    lo2, hi2 = _edge_span(x2, y2, x0, y0, y, width, height)
    return max(lo0, lo1, lo2, 0), min(hi0, hi1, hi2, width - 1)


# Walking a triangle row by row: the edge crossings are stepped exactly by integer
# additions, so a row costs no division but its plane start (see `plane_at`). The walk
# state is a tuple, not an array, so the compiler can keep it in registers.

@jit_inline
def _walk_edge(ax, ay, bx, by, y):
    """Edge ``a -> b`` at row ``y``: dy, then x, rem, m, step, step_rem of `_crossing`
    (dx, ay and zeros if flat)."""
    dy = by - ay
    if dy == 0:
        return dy, bx - ax, ay, dy, dy, dy
    x, rem, m, step, step_rem = _crossing(ax, ay, bx, by, y)
    return dy, x, rem, m, step, step_rem


@jit_inline
def walk_start(x0, y0, x1, y1, x2, y2, y):
    """Start walking the edges of triangle ``(v0, v1, v2)`` at row ``y``.

    Returns the walk state: `walk_span` gives its row's `row_span`, `walk_next` the
    state one row down.
    """
    return (_walk_edge(x0, y0, x1, y1, y), _walk_edge(x1, y1, x2, y2, y),
            _walk_edge(x2, y2, x0, y0, y))


@jit_inline
def walk_span(edges, y, width, height):
    """`row_span` of the walked triangle at its current row ``y``."""
    lo, hi = 0, width - 1
    for e in edges:
        if e[0] == 0:
            a, b = _flat_bound(e[1], e[2], y, height)
        else:
            a, b = _cross_bound(e[0], e[1], e[2], width)
        lo, hi = max(lo, a), min(hi, b)
    return lo, hi


@jit_inline
def _edge_next(e):
    dy, x, rem, m, step, step_rem = e
    if dy == 0:
        return e
    x, rem = x + step, rem + step_rem
    if rem >= m:
        x, rem = x + 1, rem - m
    return dy, x, rem, m, step, step_rem


@jit_inline
def walk_next(edges):
    """The walk state one row down."""
    return _edge_next(edges[0]), _edge_next(edges[1]), _edge_next(edges[2])


@jit_inline
def _plane_coefs(x0, y0, x1, y1, x2, y2, d, z0, z1, z2):
    """The numerator of the module notes as ``a*x + b*y + c`` (``d = D``).

    Exact modulo 2**64 like every int64 formula, so it agrees with the direct sum.
    """
    a = -2 * (z0 * (y2 - y1) + z1 * (y0 - y2) + z2 * (y1 - y0))
    b = 2 * (z0 * (x2 - x1) + z1 * (x0 - x2) + z2 * (x1 - x0))
    w0 = (y2 - y1) * x1 - (x2 - x1) * y1
    w1 = (y0 - y2) * x2 - (x0 - x2) * y2
    return a, b, 2 * (z0 * w0 + z1 * w1 + z2 * (d - w0 - w1)) + d


@jit_inline
def _divmod(n, den):
    q = n // den
    return q, n - q * den


@jit_noalloc
def plane_start(x0, y0, x1, y1, x2, y2, z, x, y, q, r, dq, dr):
    """Set quotient ``q``, remainder ``r`` and their per-pixel steps at ``(x, y)``.

    ``z`` holds the vertex values, shape (3, channels); returns the divisor ``2*D``.
    """
    d = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    den = 2 * d
    for c in range(z.shape[1]):
        a, b, k = _plane_coefs(x0, y0, x1, y1, x2, y2, d, z[0, c], z[1, c], z[2, c])
        q[c], r[c] = _divmod(a * x + b * y + k, den)
        dq[c], dr[c] = _divmod(a, den)
    return den


@jit_inline
def plane_setup(x0, y0, x1, y1, x2, y2, z, coefs, dq, dr):
    """Prepare `plane_at` for a triangle; returns the divisor ``2*D``.

    ``coefs`` (3, channels) receives each channel's numerator coefficients, ``dq``,
    ``dr`` the per-pixel steps of `plane_start`.
    """
    d = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    den = 2 * d
    for c in range(z.shape[1]):
        a, b, k = _plane_coefs(x0, y0, x1, y1, x2, y2, d, z[0, c], z[1, c], z[2, c])
        coefs[0, c], coefs[1, c], coefs[2, c] = a, b, k
        dq[c], dr[c] = _divmod(a, den)
    return den


@jit_inline
def plane_at(coefs, den, x, y, q, r):
    """`plane_start`'s ``q`` and ``r`` at ``(x, y)`` from `plane_setup`'s ``coefs``."""
    for c in range(q.shape[0]):
        q[c], r[c] = _divmod(coefs[0, c] * x + coefs[1, c] * y + coefs[2, c], den)


@jit_inline
def pixel_step(q, r, dq, dr, den):
    """One pixel right for one channel: the new ``(q, r)``."""
    q += dq
    r += dr
    if r >= den:
        return q + 1, r - den
    return q, r


@jit_inline
def plane_step(q, r, dq, dr, den):
    """Advance the plane values one pixel to the right."""
    for c in range(q.shape[0]):
        q[c], r[c] = pixel_step(q[c], r[c], dq[c], dr[c], den)


@jit_noalloc
def triangle_values(points, values, triangles, t, z):
    """Copy triangle ``t``'s vertex values into ``z`` (3, channels); returns its corners."""
    a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
    for k in range(z.shape[1]):
        z[0, k], z[1, k], z[2, k] = values[a, k], values[b, k], values[c, k]
    return (points[a, 0], points[a, 1], points[b, 0], points[b, 1],
            points[c, 0], points[c, 1])


@jit
def _draw(points, values, triangles, out):
    height, width, channels = out.shape
    z = np.empty((3, channels), np.int64)
    coefs = np.empty((3, channels), np.int64)
    q = np.empty(channels, np.int64)
    r = np.empty(channels, np.int64)
    dq = np.empty(channels, np.int64)
    dr = np.empty(channels, np.int64)
    for t in range(triangles.shape[0]):
        x0, y0, x1, y1, x2, y2 = triangle_values(points, values, triangles, t, z)
        den = plane_setup(x0, y0, x1, y1, x2, y2, z, coefs, dq, dr)
        top = max(min(y0, y1, y2), 0)
        edges = walk_start(x0, y0, x1, y1, x2, y2, top)
        for y in range(top, min(max(y0, y1, y2), height - 1) + 1):
            lo, hi = walk_span(edges, y, width, height)
            edges = walk_next(edges)
            if lo > hi:
                continue
            plane_at(coefs, den, lo, y, q, r)
            for c in range(channels):  # a channel at a time keeps the steps in registers
                qc, rc, dqc, drc = q[c], r[c], dq[c], dr[c]
                for x in range(lo, hi + 1):
                    out[y, x, c] = qc
                    qc, rc = pixel_step(qc, rc, dqc, drc, den)


@jit_noalloc
def line_start(za, zb, a, b, x, q, r, dq, dr):
    """`plane_start` for the segment from ``(a, za)`` to ``(b, zb)`` (rows ``za``, ``zb``)."""
    den = 2 * (b - a)
    for c in range(za.shape[0]):
        num = 2 * (za[c] * (b - x) + zb[c] * (x - a)) + (b - a)
        step = 2 * (zb[c] - za[c])
        q[c] = num // den
        r[c] = num - q[c] * den
        dq[c] = step // den
        dr[c] = step - dq[c] * den
    return den


@jit
def _draw_line(pos, vals, out_line):
    """Segments between consecutive sorted positions ``pos`` on a 1-D line."""
    channels = out_line.shape[1]
    q = np.empty(channels, np.int64)
    r = np.empty(channels, np.int64)
    dq = np.empty(channels, np.int64)
    dr = np.empty(channels, np.int64)
    for i in range(pos.shape[0] - 1):
        den = line_start(vals[i], vals[i + 1], pos[i], pos[i + 1], pos[i], q, r, dq, dr)
        for x in range(pos[i], pos[i + 1] + 1):
            out_line[x, :] = q
            plane_step(q, r, dq, dr, den)
    if pos.shape[0] == 1:
        out_line[pos[0], :] = vals[0]


def rasterize(points, values, triangles, width, height):
    """Draw the planes of a triangulation.

    Parameters
    ----------
    points : ndarray of int, shape (n, 2)
        Vertex ``(x, y)`` pixel positions.
    values : ndarray of int, shape (n, channels)
        Integer vertex values (in the coded value domain).
    triangles : ndarray of int, shape (m, 3)
        Positively oriented vertex triples covering the image rectangle.
    width, height : int

    Returns
    -------
    ndarray of int64, shape (height, width, channels)
    """
    values = np.asarray(values, np.int64)
    out = np.zeros((height, width, values.shape[1]), np.int64)
    _draw(np.asarray(points, np.int64), values, np.asarray(triangles, np.int64), out)
    return out


def rasterize_line(points, values, width, height):
    """Draw a one-row or one-column image from its points joined in order."""
    points = np.asarray(points, np.int64)
    values = np.asarray(values, np.int64)
    axis = 0 if height == 1 else 1
    pos = points[:, axis]
    order = np.argsort(pos, kind="stable")
    line = np.zeros((max(width, height), values.shape[1]), np.int64)
    _draw_line(pos[order], values[order], line)
    return line.reshape(height, width, values.shape[1])


@jit
def _plane_values_at(mesh, values, xs, ys, out):
    """Plane value of the triangle holding each point (any one if on an edge)."""
    channels = values.shape[1]
    z = np.empty((3, channels), np.int64)
    q = np.empty(channels, np.int64)
    r = np.empty(channels, np.int64)
    dq = np.empty(channels, np.int64)
    dr = np.empty(channels, np.int64)
    t = 0
    for i in range(xs.shape[0]):
        t = locate(mesh, xs[i], ys[i], t)
        if t < 0:
            return False
        a, b, c = mesh.tri[3 * t], mesh.tri[3 * t + 1], mesh.tri[3 * t + 2]
        z[0, :] = values[a]
        z[1, :] = values[b]
        z[2, :] = values[c]
        plane_start(mesh.px[a], mesh.py[a], mesh.px[b], mesh.py[b], mesh.px[c], mesh.py[c],
                    z, xs[i], ys[i], q, r, dq, dr)
        out[i, :] = q
    return True


@jit
def _line_values_at(pos, vals, xs, out):
    """Segment value at each ``xs`` between the sorted positions ``pos``."""
    channels = vals.shape[1]
    q = np.empty(channels, np.int64)
    r = np.empty(channels, np.int64)
    dq = np.empty(channels, np.int64)
    dr = np.empty(channels, np.int64)
    for i in range(xs.shape[0]):
        j = min(max(np.searchsorted(pos, xs[i]) - 1, 0), pos.shape[0] - 2)
        line_start(vals[j], vals[j + 1], pos[j], pos[j + 1], xs[i], q, r, dq, dr)
        out[i, :] = q


def plane_values_at(mesh, values, xy):
    """Values the mesh draws at the pixels ``xy`` (n, 2): the exact rounded planes."""
    xy = np.asarray(xy, np.int64).reshape(-1, 2)
    out = np.empty((len(xy), values.shape[1]), np.int64)
    if not _plane_values_at(mesh, np.asarray(values, np.int64), xy[:, 0].copy(),
                            xy[:, 1].copy(), out):
        raise ValueError("point outside the mesh")
    return out


def line_values_at(pos, values, xs):
    """Values a one-row/one-column image draws at positions ``xs`` (pos sorted, >= 2)."""
    xs = np.asarray(xs, np.int64)
    out = np.empty((len(xs), values.shape[1]), np.int64)
    _line_values_at(np.asarray(pos, np.int64), np.asarray(values, np.int64), xs, out)
    return out
