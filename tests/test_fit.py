import numpy as np
import pytest

import naive
from codec import delaunay, fit
from codec.relocate import Points
from test_delaunay import random_points


@pytest.mark.parametrize("width,height,n,channels", [(2, 2, 0, 1), (7, 5, 6, 1), (12, 9, 14, 3)])
def test_least_squares_fit_matches_the_dense_solution(width, height, n, channels):
    rng = np.random.default_rng(n)
    points, triangles = delaunay.triangulate(random_points(rng, width, height, n), width, height)
    image = rng.normal(100, 40, (height, width, channels))
    start = image[points[:, 1], points[:, 0]]
    fast = fit.least_squares_fit(points, triangles, image, start)
    np.testing.assert_allclose(fast, naive.least_squares_values(points, triangles, image),
                               atol=1e-4)


def test_a_plane_is_fitted_exactly_and_delaunay_fit_triangulates():
    y, x = np.mgrid[0:9, 0:13]
    image = (3.0 * x - 2.0 * y + 7)[:, :, None]
    points = np.array([(0, 0), (12, 0), (0, 8), (12, 8), (5, 3), (9, 6)])
    triangles, values = fit.delaunay_fit(points, image, np.zeros((6, 1)))
    assert len(triangles) == 6
    np.testing.assert_allclose(values[:, 0], 3.0 * points[:, 0] - 2.0 * points[:, 1] + 7,
                               atol=1e-6)


def test_on_grid_rounds_half_up_and_clips_to_the_image_range():
    image = np.array([[[0.0], [10.0]]])
    values = np.array([[-3.0], [2.5], [3.5], [12.0], [4.49]])
    assert fit.on_grid(values, image)[:, 0].tolist() == [0, 3, 4, 10, 4]
    assert fit.on_grid(values, image, scale=2.0)[:, 0].tolist() == [0, 1, 2, 5, 2]


def test_region_fit_matches_the_dense_solution_and_reuses_the_sums_it_stored():
    rng = np.random.default_rng(5)
    width, height, channels = 15, 12, 2
    points, triangles = delaunay.triangulate(random_points(rng, width, height, 24), width,
                                             height)
    triangles = np.ascontiguousarray(triangles, np.int64)
    n = len(points)
    v = 4 + int(np.argmax([(triangles == u).any(axis=1).sum() for u in range(4, n)]))
    touching = (triangles == v).any(axis=1)
    free = np.array([v] + sorted(set(triangles[touching].ravel().tolist()) - {v}))
    region = np.flatnonzero(np.isin(triangles, free).any(axis=1))
    # the image and values relocation passes: float32 samples, float64 values
    image = rng.normal(100, 40, (height, width, channels)).astype(np.float32)
    values = rng.normal(100, 40, (n, channels))
    state = Points(px=points[:, 0].copy(), py=points[:, 1].copy(), values=values,
                   owner=np.full((height, width), -1, np.int64))
    free_index = np.full(n, -1, np.int64)
    free_index[free] = np.arange(len(free))
    work, cache = fit.region_scratch(32, 64, channels)

    def solve(tris, store, moved):
        error = fit.region_fit(state, image, free_index, tris, np.int64(len(tris)),
                               np.int64(len(free)), np.bool_(store), np.int64(moved),
                               np.int64(1), work, cache)
        return work.solution[:len(free)].copy(), error

    expected, expected_error = naive.region_least_squares(points, triangles, region, values,
                                                          free, image)
    solution, error = solve(triangles[region], True, -1)
    np.testing.assert_allclose(solution, expected, rtol=1e-7, atol=1e-6)
    assert error == pytest.approx(expected_error, rel=1e-7, abs=1e-6)
    # rotated, in another order: found in the cache (or summed again for v's triangles)
    shuffled = np.ascontiguousarray(np.roll(triangles[region], 1, axis=1)[::-1])
    for moved in (-1, v):
        again, again_error = solve(shuffled, False, moved)
        np.testing.assert_allclose(again, expected, rtol=1e-7, atol=1e-6)
        assert again_error == pytest.approx(expected_error, rel=1e-7, abs=1e-6)


def test_region_scratch_refuses_more_triangles_than_its_hash_table_holds():
    with pytest.raises(ValueError, match="triangles"):
        fit.region_scratch(8, fit.HASH_SLOTS // 4 + 1, 1)
