import numpy as np
import pytest

import naive
from codec import metrics, raster
from codec.refine import Refiner, refine


def noise(shape, seed=0, high=256):
    return np.random.default_rng(seed).integers(0, high, size=shape).astype(np.uint8)


def smooth(h, w, seed=0):
    y, x = np.mgrid[0:h, 0:w]
    rng = np.random.default_rng(seed)
    img = 120 + 80 * np.sin(x / 5.0 + rng.random()) * np.cos(y / 7.0) + rng.normal(0, 3, (h, w))
    return np.clip(img, 0, 255).astype(np.uint8)


def drawn(result, image):
    h, w = image.shape[:2]
    if h == 1 or w == 1:
        return raster.rasterize_line(result.points, result.values, w, h)
    return raster.rasterize(result.points, result.values, result.triangles, w, h)


def sse_of(result, image):
    f = np.asarray(image, np.float64).reshape(image.shape[0], image.shape[1], -1)
    return float(((drawn(result, image) - f) ** 2).sum())


@pytest.mark.parametrize("name", metrics.METRICS)
def test_metric_values_equal_naive_whole_triangle_computation(name):
    image = smooth(17, 23, seed=3).astype(np.float64)
    image[5, 5] = 0.0  # a dark pixel for CZD and SVSAM
    ref = Refiner(image, name)
    ref.run(12)
    res = ref.result()
    f3 = image[:, :, None]
    curv = naive.curvature(f3)
    own = naive.owners(res.points, res.triangles, 23, 17)
    g = raster.rasterize(res.points, res.values, res.triangles, 23, 17)
    for t in range(len(res.triangles)):
        mask = own == t
        expected = naive.triangle_metric(name, f3[mask], g[mask].astype(float), curv[mask])
        assert ref.state.score[t] == pytest.approx(expected, rel=1e-9, abs=1e-9), t
        assert ref.state.sse[t] == pytest.approx(((f3[mask] - g[mask]) ** 2).sum())


def test_curvature_matches_naive():
    image = np.random.default_rng(2).normal(size=(6, 7, 2))
    np.testing.assert_allclose(metrics.curvature(image), naive.curvature(image))


def test_candidate_is_the_worst_non_vertex_pixel():
    image = noise((12, 14), seed=4)
    ref = Refiner(image, "MAE")
    ref.run(9)
    res = ref.result()
    g = drawn(res, image)[:, :, 0]
    err = np.abs(image - g.astype(float))
    own = naive.owners(res.points, res.triangles, 14, 12)
    vertices = {tuple(p) for p in res.points}
    for t in range(len(res.triangles)):
        ys, xs = np.nonzero(own == t)
        cands = [(err[y, x], y * 14 + x) for y, x in zip(ys, xs) if (x, y) not in vertices]
        best = max((e for e, _ in cands), default=0.0)
        if best == 0:
            assert ref.state.cand[t] == -1
        else:
            assert err.flat[ref.state.cand[t]] == best


def test_ramp_is_reproduced_exactly_by_the_four_corners():
    y, x = np.mgrid[0:40, 0:50]
    ramp = (3 * x + 2 * y + 7).astype(np.uint16)
    res = refine(ramp, "MAE", rmse=0.0)
    assert len(res.points) == 4 and res.sse == 0.0
    np.testing.assert_array_equal(drawn(res, ramp)[:, :, 0], ramp)


@pytest.mark.parametrize("metric", ["MAE", "AVSS", "SVS"])
def test_rmse_rule_is_met_and_one_point_fewer_is_not_enough(metric):
    image = smooth(48, 40)
    target = 6.0
    res = refine(image, metric, rmse=target)
    n = len(res.points)
    assert np.sqrt(sse_of(res, image) / image.size) <= target
    fewer = refine(image, metric, points=n - 1)
    assert np.sqrt(sse_of(fewer, image) / image.size) > target
    np.testing.assert_array_equal(fewer.points, res.points[:n - 1])


def test_psnr_and_max_error_rules():
    image = smooth(40, 44, seed=1)
    res = refine(image, "MAE", psnr=32.0)
    mse = sse_of(res, image) / image.size
    assert 10 * np.log10(255 ** 2 / mse) >= 32.0
    fewer = refine(image, "MAE", points=len(res.points) - 1)
    assert 10 * np.log10(255 ** 2 / (sse_of(fewer, image) / image.size)) < 32.0
    res = refine(image, "AVSS", max_error=10)
    worst = np.abs(drawn(res, image)[:, :, 0] - image.astype(float)).max()
    assert worst <= 10 and res.max_error == worst
    fewer = refine(image, "AVSS", points=len(res.points) - 1)
    assert np.abs(drawn(fewer, image)[:, :, 0] - image.astype(float)).max() > 10


def test_point_budget_and_density():
    image = noise((30, 30))
    assert len(refine(image, "MAE", points=50).points) == 50
    assert len(refine(image, "MAE", density=0.1).points) == 90
    res = refine(image, "MAE", points=50, rmse=1000.0)
    assert len(res.points) == 4  # the looser rule stops first


def test_points_are_distinct_and_start_with_the_corners():
    image = noise((20, 25), seed=7)
    res = refine(image, "SVSAM", points=300)
    assert len({tuple(p) for p in res.points}) == 300
    np.testing.assert_array_equal(res.points[:4], [(0, 0), (24, 0), (0, 19), (24, 19)])


def test_refining_every_pixel_is_lossless_and_stops():
    image = noise((9, 11), seed=8)
    res = refine(image, "AVS")
    assert len(res.points) <= image.size and res.sse == 0.0
    np.testing.assert_array_equal(drawn(res, image)[:, :, 0], image)


@pytest.mark.parametrize("shape", [(1, 1), (1, 17), (17, 1), (2, 2), (1, 2)])
def test_degenerate_shapes(shape):
    image = noise(shape, seed=shape[1])
    res = refine(image, "MAE", rmse=0.0)
    np.testing.assert_array_equal(drawn(res, image)[:, :, 0], image)
    assert res.sse == 0.0
    assert len({tuple(p) for p in res.points}) == len(res.points)


def test_line_stop_rule_and_sse():
    image = smooth(1, 200)
    res = refine(image, "AVSS", rmse=3.0)
    assert np.sqrt(sse_of(res, image) / image.size) <= 3.0
    assert res.sse == pytest.approx(sse_of(res, image))
    fewer = refine(image, "AVSS", points=len(res.points) - 1)
    assert np.sqrt(sse_of(fewer, image) / image.size) > 3.0


def test_constant_image_needs_only_corners():
    res = refine(np.full((13, 9), 77, np.uint8), "JC", points=100)
    assert len(res.points) == 4 and res.sse == 0.0


def test_sixteen_bit_float_negative_and_rgb_inputs():
    y, x = np.mgrid[0:30, 0:30]
    u16 = (x * 2000 + y * 5 + (x * y) % 7).astype(np.uint16)
    res = refine(u16, "MAE", max_error=3)
    assert np.abs(drawn(res, u16)[:, :, 0] - u16.astype(float)).max() <= 3
    dem = (-50.0 + 30 * np.sin(x / 4.0) + y).astype(np.float32)
    res = refine(dem, "SVSAM", rmse=1.0)
    assert sse_of(res, dem) == pytest.approx(res.sse)
    assert np.sqrt(res.sse / dem.size) <= 1.0
    rgb = np.stack([smooth(30, 30, s) for s in range(3)], axis=2)
    res = refine(rgb, "AVSS", points=60)
    assert res.values.shape == (60, 3)
    assert sse_of(res, rgb) == pytest.approx(res.sse)


def test_bad_input_raises_clear_errors():
    with pytest.raises(ValueError, match="unknown metric"):
        refine(np.zeros((4, 4)), "XYZ")
    with pytest.raises(ValueError, match="NaN"):
        refine(np.full((4, 4), np.nan), "MAE")
    with pytest.raises(ValueError, match="shape"):
        refine(np.zeros((2, 2, 2, 2)), "MAE")
    with pytest.raises(ValueError, match="density"):
        refine(np.zeros((4, 4)), "MAE", density=2.0)


def test_resuming_gives_the_same_points_as_one_run():
    image = smooth(60, 70, seed=9)
    one = refine(image, "AVSS", points=1500)
    ref = Refiner(image, "AVSS")
    for n in (10, 700, 1100, 1500):  # crosses capacity growth
        ref.run(n)
    np.testing.assert_array_equal(ref.result().points, one.points)
    np.testing.assert_array_equal(ref.result().values, one.values)
    assert ref.result().sse == pytest.approx(one.sse)
