"""Bit-exact rasterization of a triangulated image, at its coded size or any other.

Sample positions (spec section 9). Output pixel ``X`` of a picture ``target`` wide drawn
from a mesh ``side`` wide is at mesh coordinate ``((2X+1)*side - target) / (2*target)``,
clamped to ``0 .. side-1``; `axis_map` gives it as ``n / d`` with ``n = X*s + o``. At the
coded size ``s = d = 1, o = 0``: the pixels themselves.

Ownership. Sample ``p`` belongs to the triangle that contains ``p + t*d`` for all small
``t > 0``, where ``d = (sx, sy*eps)`` points into the image: ``sx = +1`` except on the
last column (-1), ``sy = +1`` except on the last row (-1), ``eps`` infinitesimal. No
edge has that direction, so every sample belongs to exactly one triangle. For an edge
``a -> b`` with orientation ``o = orient2d(a, b, p)`` the sample is on the inner side
when ``o > 0``, or when ``o == 0`` and ``(bx-ax)*sy*eps - (by-ay)*sx > 0``.

Plane values. With the triangle's vertices ``v0, v1, v2``, integer values ``z0, z1, z2``,
``D = orient2d(v0, v1, v2) > 0`` and barycentric weights ``w0 = orient2d(v1, v2, p)``,
``w1 = orient2d(v2, v0, p)``, ``w2 = orient2d(v0, v1, p)``, the value at ``p`` is
``floor((z0*w0 + z1*w1 + z2*w2) / D + 1/2)``: the exact plane rounded half up. Along a
row it is stepped exactly by quotient and remainder, never by floats; every term stays
in int64 for sides up to 16384, targets up to `MAX_TARGET_SIDE` and ``|z| < 2**31``.

The picture is drawn in bands of rows (`draw_bands`), so a caller can turn each into
samples before the next: no int64 picture of the whole image is needed.

Images of one row or one column have no triangles; their points are joined in order by
segments, drawn with the same rounding.
"""
import math
import operator
from fractions import Fraction

import numpy as np

from ._jit import jit, jit_inline, jit_noalloc

MAX_TARGET_SIDE = 1 << 16
"""Largest side of a picture drawn at another size (spec section 9: every term of the
exact drawing then fits in int64)."""
BAND_BYTES = 1 << 21
"""The int64 rows `draw_bands` draws at a time: a band that stays in the cache while it
is turned into samples."""
_NONE = np.int64(1) << 62  # beyond any mesh numerator: an unbounded span end


@jit_inline
def _divmod(n, den):
    """``(n // den, n % den)`` (floor division), free when ``den`` is 1 (as every
    coded-size drawing's ``dx`` and ``dy``)."""
    if den == 1:
        return n, n - n
    q = n // den
    return q, n - q * den


# Walking a triangle row by row. An edge ``a -> b`` that is not horizontal crosses the
# row of mesh height ``ny / dy`` at ``nx = t + rem / m`` in units of ``1 / dx``, with
# ``m = |by - ay| * dy`` and ``0 <= rem < m``; one output row down (``ny + sy``) it moves
# by ``step + step_rem / m``, stepped exactly by integer additions, so a row costs no
# division but its plane start. The walk state is a tuple, not an array, so the compiler
# can keep it in registers. At the coded size ``dx = dy = sy = 1`` and ``nx`` is ``x``.

@jit_inline
def _walk_edge(ax, ay, bx, by, ny, dx, dy, sy):
    """Edge ``a -> b`` at row ``ny``: ``(by - ay, t, rem, m, step, step_rem)``, or
    ``(0, bx - ax, ay * dy, 0, 0, 0)`` if flat."""
    ey = by - ay
    if ey == 0:
        return ey, bx - ax, ay * dy, ey, ey, ey
    s = (bx - ax) * dx if ey > 0 else (ax - bx) * dx
    m = abs(ey) * dy
    t, rem = _divmod(s * (ny - ay * dy), m)
    step, step_rem = _divmod(s * sy, m)
    return ey, ax * dx + t, rem, m, step, step_rem


@jit_inline
def _walk_at(x0, y0, x1, y1, x2, y2, ny, dx, dy, sy):
    return (_walk_edge(x0, y0, x1, y1, ny, dx, dy, sy),
            _walk_edge(x1, y1, x2, y2, ny, dx, dy, sy),
            _walk_edge(x2, y2, x0, y0, ny, dx, dy, sy))


@jit_inline
def walk_start(x0, y0, x1, y1, x2, y2, y):
    """Start walking the edges of triangle ``(v0, v1, v2)`` at pixel row ``y``.

    Returns the walk state: `walk_span` gives its row's `row_span`, `walk_next` the
    state one row down.
    """
    return _walk_at(x0, y0, x1, y1, x2, y2, y, 1, 1, 1)


@jit_inline
def _flat_bound(dx, ay, ny, last_row):
    """The range of row ``ny`` on the inner side of a horizontal edge: all or nothing."""
    v = dx * (ny - ay)
    if v > 0 or (v == 0 and (dx > 0) == (ny < last_row)):
        return -_NONE, _NONE
    return _NONE, -_NONE


@jit_inline
def _cross_bound(dy, x, rem, last_column):
    """The range on the inner side of an edge that crosses the row at ``x + rem / m``."""
    exact = rem == 0 and x != last_column
    if dy < 0:  # inner side is right of the crossing
        return (x if exact else x + 1), _NONE
    return -_NONE, (x - 1 if exact else x)


@jit_inline
def _walk_bounds(edges, ny, last_column, last_row):
    """The ``nx`` range ``[lo, hi]`` of the walked triangle's row ``ny`` within
    ``0 .. last_column`` (``last_column``, ``last_row``: the mesh's, times dx, dy)."""
    lo, hi = 0, last_column
    for e in edges:
        if e[0] == 0:
            a, b = _flat_bound(e[1], e[2], ny, last_row)
        else:
            a, b = _cross_bound(e[0], e[1], e[2], last_column)
        lo, hi = max(lo, a), min(hi, b)
    return lo, hi


@jit_inline
def walk_span(edges, y, width, height):
    """`row_span` of the walked triangle at its current row ``y``."""
    return _walk_bounds(edges, y, width - 1, height - 1)


@jit_noalloc
def row_span(x0, y0, x1, y1, x2, y2, y, width, height):
    """Pixels ``lo..hi`` of row ``y`` owned by triangle ``(v0, v1, v2)`` (empty if lo > hi)."""
    return walk_span(walk_start(x0, y0, x1, y1, x2, y2, y), y, width, height)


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


@jit_noalloc
def triangle_values(points, values, triangles, t, z):
    """Copy triangle ``t``'s vertex values into ``z`` (3, channels); returns its corners."""
    a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
    for k in range(z.shape[1]):
        z[0, k], z[1, k], z[2, k] = values[a, k], values[b, k], values[c, k]
    return (points[a, 0], points[a, 1], points[b, 0], points[b, 1],
            points[c, 0], points[c, 1])


# Per-triangle constants of the drawing, a row per name (each holds a value per channel).
_A, _B, _K, _QA, _RA, _QB, _RB, _DQ, _DR = range(9)


@jit_inline
def _plane_constants(x0, y0, x1, y1, x2, y2, z, dx, dy, sx, tc):
    """Fill ``tc`` (9, channels) for drawing triangle ``(v0, v1, v2)`` with values ``z``
    on the sample grid of denominators ``dx``, ``dy`` and column step ``sx``; returns
    the plane divisor ``2*D``.

    The plane numerator is ``A*x + B*y + K`` at integer points; ``A = QA*dx + RA`` and
    ``B = QB*dy + RB`` split it at fractional ones (spec section 9), and ``DQ + DR/M``
    (``M = 2*D*dx``) is its quotient's step from one output column to the next.
    """
    d = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    den = 2 * d
    m = dx * den
    for c in range(z.shape[1]):
        a, b, k = _plane_coefs(x0, y0, x1, y1, x2, y2, d, z[0, c], z[1, c], z[2, c])
        tc[_A, c], tc[_B, c], tc[_K, c] = a, b, k
        tc[_QA, c], tc[_RA, c] = _divmod(a, dx)
        tc[_QB, c], tc[_RB, c] = _divmod(b, dy)
        # a*sx over m without the product: a = qm*m + rm, rm*sx < 2**61 (a*sx wraps only
        # where no row holds two samples, and then the step is never taken)
        qm, rm = _divmod(a, m)
        if sx != 1:
            q2, rm = _divmod(rm * sx, m)
            qm = qm * sx + q2
        tc[_DQ, c], tc[_DR, c] = qm, rm
    return den


@jit_inline
def _plane_row(tc, c, yi, fy, dx, dy):
    """The part of a row at ``y = yi + fy/dy`` shared by its samples: the integer
    ``B*yi + K + floor(B*fy/dy)`` and ``floor(dx * frac(B*fy/dy))``."""
    ib, fb = _divmod(tc[_RB, c] * fy, dy)
    return tc[_B, c] * yi + tc[_K, c] + tc[_QB, c] * fy + ib, _divmod(fb * dx, dy)[0]


@jit_inline
def _plane_value(tc, c, row, row_frac, nx, dx, den, m):
    """Quotient and remainder over ``m = den*dx`` of ``A*nx + floor(dx*(B*y + K))``
    at ``x = nx/dx`` of the row given by `_plane_row`: the sample value (spec section 9's
    ``floor(T / 2D)``) and the remainder that steps it along the row."""
    xi, fx = _divmod(nx, dx)
    ia, fa = _divmod(tc[_RA, c] * fx, dx)
    q, r = _divmod(tc[_A, c] * xi + row + tc[_QA, c] * fx + ia, den)
    r = r * dx + fa + row_frac  # below 2*m
    if r >= m:
        return q + 1, r - m
    return q, r


@jit_inline
def _ceil_div(n, den):
    return -_divmod(-n, den)[0]


@jit_inline
def _draw_rows(points, values, triangles, t, first, last, xmap, ymap, band, width, row0,
               z, tc, row, row_frac):
    """Output rows ``first..last`` of triangle ``t`` into ``band``, flat (rows, ``width``,
    channels) whose row 0 is output row ``row0``; ``xmap``, ``ymap`` are the axes'
    `axis_map`. (Flat indexing: numba's three-index stores cost 1.5x the drawing.)"""
    channels = z.shape[1]
    sx, ox, dx, last_x, lin_x0, lin_x1 = xmap
    sy, oy, dy, last_y, _, _ = ymap
    x0, y0, x1, y1, x2, y2 = triangle_values(points, values, triangles, t, z)
    den = _plane_constants(x0, y0, x1, y1, x2, y2, z, dx, dy, sx, tc)
    m = dx * den
    ny = min(max(first * sy + oy, 0), last_y)
    edges = _walk_at(x0, y0, x1, y1, x2, y2, ny, dx, dy, sy)
    for y in range(first, last + 1):
        if y > first:
            # the walk steps by sy; a row clamped to the border restarts it
            below = min(max(y * sy + oy, 0), last_y)
            if below == ny + sy:
                edges = walk_next(edges)
            else:
                edges = _walk_at(x0, y0, x1, y1, x2, y2, below, dx, dy, sy)
            ny = below
        lo, hi = _walk_bounds(edges, ny, last_x, last_y)
        if lo > hi:
            continue
        # owning the border (lo = 0, hi = last_x) owns the samples clamped to it
        a = 0 if lo == 0 else max(_ceil_div(lo - ox, sx), 0)
        b = width - 1 if hi == last_x else min(_divmod(hi - ox, sx)[0], width - 1)
        if a > b:
            continue
        yi, fy = _divmod(ny, dy)
        for c in range(channels):
            row[c], row_frac[c] = _plane_row(tc, c, yi, fy, dx, dy)
        base = (y - row0) * width * channels
        for c in range(channels):  # a channel at a time keeps the steps in registers
            if a < lin_x0:
                v = _plane_value(tc, c, row[c], row_frac[c], 0, dx, den, m)[0]
                for x in range(a, min(b, lin_x0 - 1) + 1):
                    band[base + x * channels + c] = v
            start = max(a, lin_x0)
            q, r = _plane_value(tc, c, row[c], row_frac[c], start * sx + ox, dx, den, m)
            dq, dr = tc[_DQ, c], tc[_DR, c]
            for x in range(start, min(b, lin_x1) + 1):
                band[base + x * channels + c] = q
                q, r = pixel_step(q, r, dq, dr, m)
            if b > lin_x1:
                v = _plane_value(tc, c, row[c], row_frac[c], last_x, dx, den, m)[0]
                for x in range(max(a, lin_x1 + 1), b + 1):
                    band[base + x * channels + c] = v


@jit
def _draw_band(points, values, triangles, rows, order, active, state, xmap, ymap, band,
               row0):
    """Draw output rows ``row0 .. row0 + len(band) - 1`` into ``band``.

    ``rows`` holds each triangle's first and last output row, ``order`` the triangles
    by first row; ``active`` and ``state`` (the next in ``order``, the active count)
    carry the triangles that reach past this band to the next call.
    """
    width, channels = band.shape[1], band.shape[2]
    last_row = row0 + band.shape[0] - 1
    flat = band.reshape(-1)
    z = np.empty((3, channels), np.int64)
    tc = np.empty((9, channels), np.int64)
    row = np.empty(channels, np.int64)
    row_frac = np.empty(channels, np.int64)
    nxt, count = state[0], state[1]
    while nxt < order.shape[0] and rows[order[nxt], 0] <= last_row:
        active[count] = order[nxt]
        count += 1
        nxt += 1
    kept = 0
    for i in range(count):
        t = active[i]
        _draw_rows(points, values, triangles, t, max(rows[t, 0], row0),
                   min(rows[t, 1], last_row), xmap, ymap, flat, width, row0, z, tc, row,
                   row_frac)
        if rows[t, 1] > last_row:
            active[kept] = t
            kept += 1
    state[0], state[1] = nxt, kept


@jit
def _band_order(rows, band_rows, order):
    """The triangles by the band of their first row, each band's in their own order: a
    stable counting sort (sorting by first row made drawing 2M triangles of a 2048x2048
    mesh 1.5x slower, reading the mesh arrays out of order)."""
    last_band = 0
    for t in range(rows.shape[0]):
        last_band = max(last_band, rows[t, 0] // band_rows)
    starts = np.zeros(last_band + 2, np.int64)
    for t in range(rows.shape[0]):
        starts[rows[t, 0] // band_rows + 1] += 1
    for b in range(last_band + 1):
        starts[b + 1] += starts[b]
    for t in range(rows.shape[0]):
        b = rows[t, 0] // band_rows
        order[starts[b]] = t
        starts[b] += 1


@jit
def _triangle_rows(points, triangles, ymap, height, target, rows):
    """Each triangle's first and last output row (first > last: none)."""
    sy, oy, dy, _, _, _ = ymap
    for t in range(triangles.shape[0]):
        top, bottom = height, -1
        for k in range(3):
            top = min(top, points[triangles[t, k], 1])
            bottom = max(bottom, points[triangles[t, k], 1])
        rows[t, 0] = 0 if top == 0 else max(_ceil_div(top * dy - oy, sy), 0)
        rows[t, 1] = target - 1 if bottom == height - 1 else \
            min(_divmod(bottom * dy - oy, sy)[0], target - 1)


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


@jit_inline
def _line_value(pos, vals, j, n, d, c):
    """Channel ``c`` of the segment ``pos[j] .. pos[j+1]`` at ``n / d`` (spec section 9)."""
    a, b = pos[j], pos[j + 1]
    xi, f = _divmod(n, d)
    dz = vals[j + 1, c] - vals[j, c]
    q, r = _divmod(2 * dz, d)
    return vals[j, c] + (2 * dz * (xi - a) + q * f + (r * f) // d + (b - a)) // (2 * (b - a))


@jit
def _draw_line(pos, vals, amap, out_line):
    """The line of sorted positions ``pos`` sampled at the ``len(out_line)`` output
    positions of `axis_map` ``amap``."""
    s, o, d, last, _, _ = amap
    j = 0
    for i in range(out_line.shape[0]):
        if pos.shape[0] == 1:
            out_line[i, :] = vals[0]
            continue
        n = min(max(i * s + o, 0), last)
        while j < pos.shape[0] - 2 and pos[j + 1] * d < n:
            j += 1
        for c in range(out_line.shape[1]):
            out_line[i, c] = _line_value(pos, vals, j, n, d, c)


def axis_map(side, target):
    """Output index ``i`` -> mesh coordinate ``clamp(i*s + o, 0, last) / d`` along an
    axis of ``side`` coded pixels drawn as ``target`` (spec section 9, reduced by their
    gcd): ``(s, o, d, last, first, end)``, with ``first .. end`` the indices whose
    position needs no clamp."""
    g = math.gcd(side, target)
    u, v = side // g, target // g
    s, o, d = (u, (u - v) // 2, v) if (u - v) % 2 == 0 else (2 * u, u - v, 2 * v)
    last = (side - 1) * d
    return s, o, d, last, -(o // s) if o < 0 else 0, min(target - 1, (last - o) // s)


def target_size(width, height, scale=None, size=None):
    """The ``(height, width)`` a picture is drawn at: ``size``, or the coded size times
    ``scale`` rounded half up (spec section 9), or the coded size.

    Raises ``ValueError`` for both, a scale that is not a positive number, or a size
    outside 1..`MAX_TARGET_SIDE`.
    """
    if scale is not None and size is not None:
        raise ValueError("give scale or size, not both")
    if scale is not None:
        if isinstance(scale, bool) or not isinstance(scale, (int, float, np.number)) or \
                not math.isfinite(scale) or scale <= 0:
            raise ValueError(f"scale must be a positive number, got {scale!r}")
        half = Fraction(1, 2)
        size = tuple(max(1, math.floor(Fraction(float(scale) * n) + half))
                     for n in (height, width))
    elif size is None:
        return height, width
    try:
        h, w = (operator.index(n) for n in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (height, width) in whole pixels, got {size!r}") \
            from None
    if not (1 <= h <= MAX_TARGET_SIDE and 1 <= w <= MAX_TARGET_SIDE):
        raise ValueError(f"size {w}x{h} (width x height) outside 1..{MAX_TARGET_SIDE} a "
                         "side")
    return h, w


def draw_bands(points, values, triangles, width, height, size=None, band_rows=None):
    """Draw the planes of a triangulation (or the segments of a one-row or one-column
    image) at ``size``, in bands of rows.

    Parameters
    ----------
    points : ndarray of int, shape (n, 2)
        Vertex ``(x, y)`` pixel positions.
    values : ndarray of int, shape (n, channels)
        Integer vertex values (in the coded value domain).
    triangles : ndarray of int, shape (m, 3)
        Positively oriented vertex triples covering the image rectangle; ignored for
        one-row and one-column images.
    width, height : int
        The coded size.
    size : (height, width), optional
        The size drawn at (`target_size`); default the coded size.
    band_rows : int, optional
        Rows a band; default those of `BAND_BYTES`.

    Yields
    ------
    (int, ndarray of int64, shape (rows, target width, channels))
        The first output row of the band and its values. The array is reused for the
        next band: use it before asking for the next.
    """
    points = np.asarray(points, np.int64)
    values = np.asarray(values, np.int64)
    target_h, target_w = target_size(width, height, size=size)
    channels = values.shape[1]
    if band_rows is None:
        band_rows = BAND_BYTES // (8 * target_w * channels)
    band_rows = int(min(target_h, max(1, band_rows)))
    band = np.empty((band_rows, target_w, channels), np.int64)
    if width == 1 or height == 1:
        yield from _line_bands(points, values, width, height, target_w, target_h, band)
        return
    triangles = np.asarray(triangles, np.int64)
    xmap, ymap = axis_map(width, target_w), axis_map(height, target_h)
    rows = np.empty((len(triangles), 2), np.int64)
    _triangle_rows(points, triangles, ymap, height, target_h, rows)
    order = np.empty(len(triangles), np.int64)
    _band_order(rows, band_rows, order)
    active = np.empty(len(triangles), np.int64)
    state = np.zeros(2, np.int64)
    for row0 in range(0, target_h, band_rows):
        part = band[:min(band_rows, target_h - row0)]
        _draw_band(points, values, triangles, rows, order, active, state, xmap, ymap,
                   part, row0)
        yield row0, part


def _line_bands(points, values, width, height, target_w, target_h, band):
    """`draw_bands` of a one-row or one-column image: one line, repeated."""
    axis = 0 if height == 1 else 1
    pos = points[:, axis]
    order = np.argsort(pos, kind="stable")
    side, target = (width, target_w) if axis == 0 else (height, target_h)
    line = np.empty((target, values.shape[1]), np.int64)
    _draw_line(pos[order], values[order], axis_map(side, target), line)
    for row0 in range(0, target_h, len(band)):
        part = band[:min(len(band), target_h - row0)]
        part[:] = line[None] if axis == 0 else line[row0:row0 + len(part), None]
        yield row0, part


def rasterize(points, values, triangles, width, height, size=None):
    """`draw_bands` as one int64 array (height, width, channels) of the whole picture."""
    bands = draw_bands(points, values, triangles, width, height, size, band_rows=1 << 30)
    return next(bands)[1]


def rasterize_line(points, values, width, height, size=None):
    """Draw a one-row or one-column image from its points joined in order."""
    return rasterize(points, values, None, width, height, size)
