"""Slow, obvious reference implementations the fast kernels are tested against."""
from fractions import Fraction
import itertools
import math

import numpy as np

_BIG = 1 << 64  # separates the perturbation orders: every cofactor is below 2**62


def raster_rank(x, y):
    """Raster order of a pixel, the same for every image up to 2**20 wide."""
    return (int(y) << 20) + int(x)


def in_circle(a, b, c, d):
    """Is ``d`` inside the circle of ccw ``abc``, with lifts ``z = |p|^2 + eps^(-rank)``?

    The perturbation is written out with big integers: the four points, ranked 0-3 in
    raster order, are lifted by ``_BIG ** rank`` on top of ``|p|^2 * _BIG ** 5``, so any
    nonzero exact determinant dominates and, on a tie, the latest point's term does.
    """
    scale = _BIG ** 5

    def lift(p):
        return (p[0] * p[0] + p[1] * p[1]) * scale + _BIG ** rank_of[p]

    pts = [tuple(map(int, p)) for p in (a, b, c, d)]
    order = sorted(pts, key=lambda p: raster_rank(*p))
    rank_of = {p: i for i, p in enumerate(order)}
    (ax, ay), (bx, by), (cx, cy), (dx, dy) = pts
    za, zb, zc, zd = (lift(p) for p in pts)
    m = [[ax - dx, ay - dy, za - zd], [bx - dx, by - dy, zb - zd], [cx - dx, cy - dy, zc - zd]]
    det = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
           - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
           + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    return det > 0


def orient(a, b, c):
    return (int(b[0]) - int(a[0])) * (int(c[1]) - int(a[1])) - \
        (int(b[1]) - int(a[1])) * (int(c[0]) - int(a[0]))


def check_delaunay(points, triangles, width, height):
    """Assert that ``triangles`` is the perturbed Delaunay triangulation of ``points``."""
    points = [tuple(map(int, p)) for p in points]
    area = 0
    used = set()
    for t in triangles:
        a, b, c = (points[i] for i in t)
        o = orient(a, b, c)
        assert o > 0, f"triangle {a, b, c} is not positively oriented"
        area += o
        used.update(int(i) for i in t)
        for i, d in enumerate(points):
            if i in t:
                continue
            assert not in_circle(a, b, c, d), f"{d} inside the circle of {a, b, c}"
    assert area == 2 * (width - 1) * (height - 1), "triangles do not tile the rectangle"
    assert used == set(range(len(points))), "some point is not a vertex"


def owner_side(a, b, p, width, height):
    """Is pixel ``p`` on the inner side of edge ``a -> b`` under the ownership rule?"""
    o = orient(a, b, p)
    if o != 0:
        return o > 0
    sx = -1 if p[0] == width - 1 else 1
    sy = -1 if p[1] == height - 1 else 1
    dx, dy = int(b[0]) - int(a[0]), int(b[1]) - int(a[1])
    # cross(b - a, (sx, sy*eps)) = -dy*sx + dx*sy*eps
    return (-dy * sx, dx * sy) > (0, 0)


def owners(points, triangles, width, height):
    """Owning triangle of every pixel, found by testing every triangle."""
    own = np.full((height, width), -1, np.int64)
    for y in range(height):
        for x in range(width):
            for k, t in enumerate(triangles):
                a, b, c = (points[i] for i in t)
                if all(owner_side(u, v, (x, y), width, height)
                       for u, v in ((a, b), (b, c), (c, a))):
                    assert own[y, x] < 0, f"pixel {(x, y)} owned twice"
                    own[y, x] = k
            assert own[y, x] >= 0, f"pixel {(x, y)} owned by no triangle"
    return own


def plane_value(points, values, t, x, y):
    """Exact plane through triangle ``t`` at ``(x, y)``, rounded half up, per channel."""
    a, b, c = (points[i] for i in t)
    d = orient(a, b, c)
    w = (orient(b, c, (x, y)), orient(c, a, (x, y)), orient(a, b, (x, y)))
    out = []
    for ch in range(values.shape[1]):
        num = sum(int(values[i, ch]) * wi for i, wi in zip(t, w))
        out.append(math.floor(Fraction(num, d) + Fraction(1, 2)))
    return out


def rasterize(points, values, triangles, width, height):
    own = owners(points, triangles, width, height)
    out = np.zeros((height, width, values.shape[1]), np.int64)
    for y in range(height):
        for x in range(width):
            out[y, x] = plane_value(points, values, triangles[own[y, x]], x, y)
    return out


def sample_position(i, side, target):
    """Mesh coordinate of output pixel ``i`` of ``target`` drawn from ``side`` (exact)."""
    return min(max(Fraction((2 * i + 1) * side - target, 2 * target), 0), side - 1)


def sample_value(points, values, triangles, width, height, size, x, y):
    """Output pixel ``(x, y)`` of the picture drawn at ``size`` (height, width): the exact
    plane of the one triangle that owns its mesh position, found by testing them all."""
    p = (sample_position(x, width, size[1]), sample_position(y, height, size[0]))
    sx, sy = (-1 if p[0] == width - 1 else 1), (-1 if p[1] == height - 1 else 1)

    def inner(u, v):
        o = (v[0] - u[0]) * (p[1] - u[1]) - (v[1] - u[1]) * (p[0] - u[0])
        return o > 0 or (o == 0 and (-(v[1] - u[1]) * sx, (v[0] - u[0]) * sy) > (0, 0))

    owner = [t for t in triangles if all(inner(u, v) for u, v in itertools.pairwise(
        [tuple(map(int, points[i])) for i in (*t, t[0])]))]
    assert len(owner) == 1, f"output pixel {(x, y)} owned {len(owner)} times"
    a, b, c = (tuple(map(int, points[i])) for i in owner[0])
    w = [(v[0] - u[0]) * (p[1] - u[1]) - (v[1] - u[1]) * (p[0] - u[0])
         for u, v in ((b, c), (c, a), (a, b))]
    return [math.floor(sum(int(values[i, ch]) * wi for i, wi in zip(owner[0], w))
                       / orient(a, b, c) + Fraction(1, 2)) for ch in range(values.shape[1])]


def draw_at(points, values, triangles, width, height, size):
    """The picture drawn at ``size`` (height, width), a `sample_value` per pixel."""
    return np.array([[sample_value(points, values, triangles, width, height, size, x, y)
                      for x in range(size[1])] for y in range(size[0])], np.int64)


def draw_line_at(points, values, width, height, size):
    """A one-row or one-column image drawn at ``size``: exact segments along its axis,
    the same in every row (column)."""
    along = 0 if height == 1 else 1
    side, target = (width, size[1]) if along == 0 else (height, size[0])
    pos = sorted((int(p[along]), i) for i, p in enumerate(points))
    line = []
    for i in range(target):
        x = sample_position(i, side, target)
        if len(pos) == 1:
            line.append([int(v) for v in values[pos[0][1]]])
            continue
        (a, ia), (b, ib) = next((s, e) for s, e in itertools.pairwise(pos) if s[0] <= x <= e[0])
        line.append([math.floor((int(za) * (b - x) + int(zb) * (x - a)) / (b - a)
                                + Fraction(1, 2)) for za, zb in zip(values[ia], values[ib])])
    line = np.array(line, np.int64)
    line = line[None] if along == 0 else line[:, None]
    return np.broadcast_to(line, (*size, values.shape[1])).copy()


def triangle_metric(name, f, g, curv):
    """A metric of Eq. 1-12 from the pixels of one triangle, read as in codec.metrics.

    ``f`` and ``g`` are (pixels, channels) arrays, ``curv`` the (pixels,) Laplacian weights.
    """
    e = f - g
    norm = np.sqrt((e * e).sum(axis=1))
    n = len(norm)
    if n == 0:
        return 0.0
    sigma = np.sqrt(max(((e - e.mean(axis=0)) ** 2).sum(axis=1).mean(), 0.0))
    mae = norm.max()
    sse = (norm * norm).sum()
    if name == "MAE":
        return mae
    if name == "AVS":
        return norm.sum()
    if name == "SVS":
        return sse
    if name == "LMAE":
        return (norm / curv).max()
    if name == "LAVS":
        return (norm / curv).sum()
    if name == "MAEA":
        return mae * n
    if name == "MAES":
        return mae * sigma
    if name == "AVSS":
        return norm.sum() * sigma
    if name == "SVSAS":
        return sse * n * sigma
    if name == "JC":
        return mae * (1 - np.all(np.abs(e) <= 0.5, axis=1).sum() / n)
    if name == "CZD":
        total = f + g
        terms = np.where(total != 0, 1 - 2 * np.minimum(f, g) / np.where(total, total, 1), 0)
        den = terms.sum()
        return mae * n / den if den > 0 else 0.0
    if name == "SVSAM":
        return sse * n / (abs(f.mean()) + 1)
    raise ValueError(name)


def curvature(f):
    """|4-neighbour Laplacian| + 1 with replicated edges, channel norm, by loops."""
    h, w, ch = f.shape
    out = np.zeros((h, w))
    for y in range(h):
        for x in range(w):
            acc = 0.0
            for c in range(ch):
                nb = [f[max(y - 1, 0), x, c], f[min(y + 1, h - 1), x, c],
                      f[y, max(x - 1, 0), c], f[y, min(x + 1, w - 1), c]]
                lap = sum(nb) - 4 * f[y, x, c]
                acc += lap * lap
            out[y, x] = math.sqrt(acc) + 1
    return out


def plane_sse(points, triangles, values, image):
    """Squared error of the float planes through ``values`` (n, channels) over ``image``
    (h, w, channels), each pixel taken from the triangle that owns it (`owner_side`).

    Vectorized over the pixels of each triangle; asserts every pixel is owned once.
    """
    h, w, _ = image.shape
    ys, xs = np.mgrid[0:h, 0:w]
    sx = np.where(xs == w - 1, -1, 1)
    sy = np.where(ys == h - 1, -1, 1)
    owned = np.zeros((h, w), np.int64)
    total = 0.0
    for t in triangles:
        corners = [tuple(int(c) for c in points[i]) for i in t]
        inside = np.ones((h, w), bool)
        for (ux, uy), (vx, vy) in zip(corners, corners[1:] + corners[:1]):
            dx, dy = vx - ux, vy - uy
            o = dx * (ys - uy) - dy * (xs - ux)
            first, second = -dy * sx, dx * sy
            tie = (first > 0) | ((first == 0) & (second > 0))
            inside &= np.where(o != 0, o > 0, tie)
        owned += inside
        (ax, ay), (bx, by), (cx, cy) = corners
        d = orient(*corners)
        px, py = xs[inside], ys[inside]
        weights = [((cx - bx) * (py - by) - (cy - by) * (px - bx)) / d,
                   ((ax - cx) * (py - cy) - (ay - cy) * (px - cx)) / d,
                   ((bx - ax) * (py - ay) - (by - ay) * (px - ax)) / d]
        plane = sum(wi[:, None] * values[i] for wi, i in zip(weights, t))
        total += float(((plane - image[py, px]) ** 2).sum())
    assert (owned == 1).all(), "pixels owned by no or several triangles"
    return total


def least_squares_values(points, triangles, image):
    """Vertex values minimising the plane SSE, from the dense design matrix: row ``p``
    holds pixel ``p``'s barycentric weights in the triangle that owns it."""
    height, width, channels = image.shape
    own = owners(points, triangles, width, height)
    design = np.zeros((height * width, len(points)))
    for y in range(height):
        for x in range(width):
            a, b, c = triangles[own[y, x]]
            d = orient(points[a], points[b], points[c])
            l0 = orient(points[b], points[c], (x, y)) / d
            l1 = orient(points[c], points[a], (x, y)) / d
            design[y * width + x, [a, b, c]] += [l0, l1, 1 - l0 - l1]
    return np.linalg.lstsq(design, image.reshape(-1, channels), rcond=None)[0]


def region_least_squares(points, triangles, region, values, free, image):
    """The values of the vertices ``free`` minimising the plane SSE over the pixels that
    the triangles ``triangles[region]`` own in the triangulation ``triangles``, the other
    vertices at ``values``, from the dense design matrix: ``(free values, squared error)``."""
    height, width, channels = image.shape
    own = owners(points, triangles, width, height)
    column = {int(u): k for k, u in enumerate(free)}
    design, target = [], []
    for y, x in zip(*np.nonzero(np.isin(own, region))):
        t = triangles[own[y, x]]
        d = orient(*(points[i] for i in t))
        a, b, c = (points[i] for i in t)
        l0 = orient(b, c, (x, y)) / d
        l1 = orient(c, a, (x, y)) / d
        row, rest = np.zeros(len(free)), image[y, x].astype(np.float64)
        for i, weight in zip(t, (l0, l1, 1 - l0 - l1)):
            if int(i) in column:
                row[column[int(i)]] += weight
            else:
                rest = rest - weight * values[i]
        design.append(row)
        target.append(rest)
    design, target = np.array(design), np.array(target)
    solution = np.linalg.lstsq(design, target, rcond=None)[0]
    return solution, float(((design @ solution - target) ** 2).sum())
