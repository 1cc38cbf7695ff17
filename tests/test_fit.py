import numpy as np
import pytest

import naive
from codec import delaunay, fit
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
