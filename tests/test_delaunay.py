import itertools

import numpy as np
import pytest

import naive
from codec import delaunay


def canonical(points, triangles):
    """Triangles as a set of vertex-coordinate triples, rotated to a fixed start."""
    out = set()
    for t in triangles:
        tri = [tuple(points[i]) for i in t]
        k = tri.index(min(tri))
        out.add(tuple(tri[k:] + tri[:k]))
    return out


def random_points(rng, width, height, n):
    corners = {(0, 0), (width - 1, 0), (0, height - 1), (width - 1, height - 1)}
    cells = [(x, y) for y in range(height) for x in range(width) if (x, y) not in corners]
    pick = rng.choice(len(cells), size=min(n, len(cells)), replace=False)
    return np.array([cells[i] for i in pick], np.int64).reshape(-1, 2)


def test_predicates_are_exact_at_the_size_limit():
    m = delaunay.MAX_SIDE - 1
    pts = [(0, 0), (m, 0), (m, m), (0, m - 1), (1, 1), (m - 1, 3)]
    for a, b, c, d in itertools.permutations(pts, 4):
        exact = naive.orient(a, b, c)
        assert delaunay.orient2d(*a, *b, *c) == exact
        ax, ay, bx, by, cx, cy, dx, dy = (int(v) for v in (*a, *b, *c, *d))
        r = [(ax - dx, ay - dy, (ax - dx) ** 2 + (ay - dy) ** 2),
             (bx - dx, by - dy, (bx - dx) ** 2 + (by - dy) ** 2),
             (cx - dx, cy - dy, (cx - dx) ** 2 + (cy - dy) ** 2)]
        got = delaunay.incircle(ax, ay, bx, by, cx, cy, dx, dy)
        # exact: python's big integers give the same determinant
        exact_det = (r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
                     - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
                     + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]))
        assert got == exact_det


def test_in_circle_matches_big_integer_perturbation():
    rng = np.random.default_rng(1)
    pts = [tuple(p) for p in rng.integers(0, 6, size=(40, 2))]
    checked = ties = 0
    for a, b, c, d in itertools.combinations(pts, 4):
        if len({a, b, c, d}) < 4:
            continue
        if naive.orient(a, b, c) < 0:
            b, c = c, b
        if naive.orient(a, b, c) == 0:
            continue
        ties += delaunay.incircle(*a, *b, *c, *d) == 0
        assert delaunay.in_circle(*a, *b, *c, *d) == naive.in_circle(a, b, c, d)
        checked += 1
    assert checked > 1000 and ties > 50


@pytest.mark.parametrize("width,height,n", [(2, 2, 0), (7, 5, 20), (16, 9, 60), (31, 23, 150)])
def test_random_points_are_delaunay(width, height, n):
    rng = np.random.default_rng(width * 100 + height)
    xy = random_points(rng, width, height, n)
    points, triangles = delaunay.triangulate(xy, width, height)
    assert len(triangles) == 2 * len(points) - 2 - count_hull(points, width, height)
    naive.check_delaunay(points, triangles, width, height)


def count_hull(points, width, height):
    on = (points[:, 0] == 0) | (points[:, 0] == width - 1) | (points[:, 1] == 0) | \
        (points[:, 1] == height - 1)
    return int(on.sum())


@pytest.mark.parametrize("step", [1, 2, 3])
def test_grid_points_are_delaunay_and_order_independent(step):
    width, height = 13, 10
    grid = [(x, y) for y in range(0, height, step) for x in range(0, width, step)]
    grid = [p for p in grid if p not in {(0, 0), (width - 1, 0), (0, height - 1),
                                         (width - 1, height - 1)}]
    xy = np.array(grid, np.int64)
    points, triangles = delaunay.triangulate(xy, width, height)
    naive.check_delaunay(points, triangles, width, height)
    reference = canonical(points, triangles)
    rng = np.random.default_rng(step)
    for _ in range(5):
        shuffled = xy[rng.permutation(len(xy))]
        p2, t2 = delaunay.triangulate(shuffled, width, height)
        assert canonical(p2, t2) == reference


def test_shuffled_insertion_one_point_at_a_time_gives_identical_triangles():
    # add_points sorts each batch along a Hilbert curve, so insert singly to really vary
    # the insertion order.
    width, height = 12, 12
    xy = np.array([(x, y) for y in range(0, 12, 2) for x in range(1, 11, 2)], np.int64)
    results = set()
    rng = np.random.default_rng(5)
    for _ in range(6):
        mesh = delaunay.empty_mesh(len(xy) + 4)
        delaunay.init_rectangle(mesh, width, height)
        for p in xy[rng.permutation(len(xy))]:
            delaunay.add_points(mesh, p[None])
        results.add(frozenset(canonical(delaunay.mesh_points(mesh),
                                        delaunay.mesh_triangles(mesh))))
    assert len(results) == 1


def test_points_on_the_hull_and_collinear_rows():
    width, height = 9, 4
    xy = np.array([(x, 0) for x in range(1, 8)] + [(x, 2) for x in range(0, 9)], np.int64)
    points, triangles = delaunay.triangulate(xy, width, height)
    naive.check_delaunay(points, triangles, width, height)


def test_two_by_two_has_two_triangles():
    points, triangles = delaunay.triangulate(np.zeros((0, 2)), 2, 2)
    assert len(points) == 4 and len(triangles) == 2
    naive.check_delaunay(points, triangles, 2, 2)


def test_bad_points_raise():
    with pytest.raises(ValueError, match="duplicate"):
        delaunay.triangulate([(1, 1), (1, 1)], 4, 4)
    with pytest.raises(ValueError, match="duplicate"):
        delaunay.triangulate([(0, 0)], 4, 4)
    with pytest.raises(ValueError, match="outside"):
        delaunay.triangulate([(4, 1)], 4, 4)
    with pytest.raises(ValueError, match="exceeds"):
        delaunay.check_size(delaunay.MAX_SIDE + 1, 10)


def test_many_random_points_tile_the_rectangle():
    rng = np.random.default_rng(0)
    width = height = 1000
    xy = random_points(rng, 200, 200, 3000) * 5
    points, triangles = delaunay.triangulate(xy, width, height)
    p = points[triangles]
    areas = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
             - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    assert (areas > 0).all()
    assert areas.sum() == 2 * (width - 1) * (height - 1)
