import numpy as np
import pytest

import naive
from codec import delaunay, raster
from test_delaunay import random_points


@pytest.mark.parametrize("width,height,n,channels", [
    (2, 2, 0, 1), (5, 3, 4, 1), (11, 7, 15, 2), (16, 16, 40, 3), (9, 2, 6, 1), (2, 9, 5, 1)])
def test_rasterize_matches_naive_ownership_and_rounding(width, height, n, channels):
    rng = np.random.default_rng(width * height)
    xy = random_points(rng, width, height, n)
    points, triangles = delaunay.triangulate(xy, width, height)
    values = rng.integers(-300, 300, size=(len(points), channels))
    fast = raster.rasterize(points, values, triangles, width, height)
    slow = naive.rasterize(points, values, triangles, width, height)
    np.testing.assert_array_equal(fast, slow)


def test_grid_mesh_every_pixel_exactly_once():
    # a regular grid: every pixel lies on edges or vertices of many triangles
    width, height = 9, 9
    xy = [(x, y) for y in range(0, 9, 2) for x in range(0, 9, 2)]
    xy = np.array([p for p in xy if p not in {(0, 0), (8, 0), (0, 8), (8, 8)}])
    points, triangles = delaunay.triangulate(xy, width, height)
    own = naive.owners(points, triangles, width, height)  # asserts exactly one owner
    values = np.arange(len(points))[:, None] * 7
    fast = raster.rasterize(points, values, triangles, width, height)
    for y in range(height):
        for x in range(width):
            assert fast[y, x, 0] == naive.plane_value(points, values, triangles[own[y, x]],
                                                      x, y)[0]


def test_plane_rounds_half_up():
    points = np.array([(0, 0), (2, 0), (0, 2), (2, 2)])
    _, triangles = delaunay.triangulate(np.zeros((0, 2)), 3, 3)
    points = np.array([(0, 0), (2, 0), (0, 2), (2, 2)])
    values = np.array([[0], [1], [1], [2]])  # the midpoints are exactly 0.5 and 1.5
    out = raster.rasterize(points, values, triangles, 3, 3)[:, :, 0]
    np.testing.assert_array_equal(out, [[0, 1, 1], [1, 1, 2], [1, 2, 2]])
    negative = raster.rasterize(points, -values, triangles, 3, 3)[:, :, 0]
    np.testing.assert_array_equal(negative, [[0, 0, -1], [0, -1, -1], [-1, -1, -2]])


def test_line_rasterization():
    points = np.array([(0, 0), (6, 0), (2, 0)])
    values = np.array([[0], [9], [4]])
    out = raster.rasterize_line(points, values, 7, 1)[0, :, 0]
    # 0..2: 0, 2, 4; 2..6: 4, 5.25, 6.5 -> 7, 7.75, 9
    np.testing.assert_array_equal(out, [0, 2, 4, 5, 7, 8, 9])
    column = raster.rasterize_line(points[:, ::-1], values, 1, 7)[:, 0, 0]
    np.testing.assert_array_equal(column, out)


@pytest.mark.parametrize("width,height,n", [(2, 2, 0), (9, 7, 10), (13, 4, 12), (3, 11, 6)])
def test_row_span_is_the_pixels_each_triangle_owns(width, height, n):
    rng = np.random.default_rng(n + width)
    points, triangles = delaunay.triangulate(random_points(rng, width, height, n), width, height)
    own = naive.owners(points, triangles, width, height)
    for t, (a, b, c) in enumerate(triangles):
        (x0, y0), (x1, y1), (x2, y2) = points[a], points[b], points[c]
        for y in range(height):
            lo, hi = raster.row_span(x0, y0, x1, y1, x2, y2, y, width, height)
            assert list(range(lo, hi + 1)) == np.flatnonzero(own[y] == t).tolist()
