"""Target rules (codec.targets): the numbers a caller may ask for, and what they mean."""
import numpy as np
import pytest

import codec
from codec import targets


def smooth(h, w, seed=0):
    y, x = np.mgrid[0:h, 0:w]
    rng = np.random.default_rng(seed)
    img = 120 + 80 * np.sin(x / 5.0 + rng.random()) * np.cos(y / 7.0)
    return np.clip(img + rng.normal(0, 2, (h, w)), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("psnr", [0, -1, -0.5, np.inf, np.nan])
def test_a_psnr_must_be_a_positive_number_of_db(psnr):
    with pytest.raises(ValueError, match="psnr must be a positive number of dB"):
        codec.encode(smooth(8, 8), psnr=psnr)


@pytest.mark.parametrize("name", ["rmse", "max_error"])
@pytest.mark.parametrize("value", [-1, np.inf, np.nan, "x"])
def test_errors_are_non_negative_sample_units(name, value):
    with pytest.raises(ValueError, match=f"{name} must be a .*number"):
        codec.encode(smooth(8, 8), **{name: value})


def test_fewer_points_than_the_corners_are_refused():
    img = smooth(8, 8)
    with pytest.raises(ValueError, match="points=3 is fewer than the 4 corners"):
        codec.encode(img, points=3)
    assert codec.read_info(codec.encode(img, points=4, effort=0))["levels"] == [4]
    # a row has two corners: two points are a whole file
    assert codec.read_info(codec.encode(img[:1], points=2, effort=0))["levels"] == [2]
    for bad in (0, -2, 2.5, np.nan):
        with pytest.raises(ValueError, match="points must be a positive whole number"):
            codec.encode(img, points=bad)


def test_psnr_and_rmse_are_one_rule():
    peak = 255.0
    assert targets.rmse_of_psnr(targets.psnr_of_rmse(7.5, peak), peak) == pytest.approx(7.5)
    assert targets.psnr_of_rmse(0.0, peak) == np.inf
    img = smooth(8, 8)
    both = targets.Targets(img, rmse=3.0, psnr=20.0, max_error=None)
    assert both.rmse == 3.0  # the stricter of the two (psnr 20 is rmse 25.5)


def test_reached_figures_are_measured_on_the_decoded_samples():
    img = smooth(8, 8)
    rule = targets.Targets(img, None, 30.0, None)
    off = img.astype(np.int16) + np.where(np.arange(64).reshape(8, 8) % 2, 2, -2)
    got = rule.reached(img, off)
    assert got["rmse"] == pytest.approx(2.0) and got["max_error"] == 2.0
    assert got["psnr"] == pytest.approx(20 * np.log10(255 / 2.0))
    assert rule.met(img, off) and not targets.Targets(img, 1.5, None, None).met(img, off)


def photo(name="moon-64.png"):
    from PIL import Image
    from pathlib import Path
    return np.asarray(Image.open(Path(__file__).parent / "data" / name))


@pytest.mark.parametrize("effort", [0, 1])
def test_a_psnr_target_lands_within_a_fifth_of_a_db(effort):
    # enough points (about 300) that one point more or less moves the PSNR little
    img = photo("astronaut-rgb-64.png")
    got = []
    data = codec.encode(img, psnr=28.0, effort=effort, report=got.append)
    out = codec.decode(data)
    reached = targets.psnr_of_rmse(np.sqrt(np.mean((out - img.astype(float)) ** 2)), 255.0)
    assert 28.0 <= reached <= 28.2
    (figures,) = got
    assert figures.size == len(data) and figures.psnr == pytest.approx(reached)
    assert figures.points == codec.read_info(data)["points"]


def test_an_rmse_target_lands_within_three_percent():
    img = photo()
    got = []
    codec.encode(img, rmse=3.0, effort=1, report=got.append)
    assert 3.0 * 0.97 <= got[0].rmse <= 3.0


def test_a_byte_budget_is_filled_within_three_percent():
    img = photo()
    for effort in (0, 1):
        size = len(codec.encode(img, max_bytes=900, effort=effort))
        assert 900 * 0.97 <= size <= 900


def test_every_effort_level_makes_a_file_and_more_is_refused():
    from codec import encoder
    img = photo()
    assert len(encoder.EFFORTS) == targets.MAX_EFFORT + 1
    for effort in range(targets.MAX_EFFORT + 1):
        out = codec.decode(codec.encode(img, points=120, effort=effort))
        assert out.shape == img.shape
    with pytest.raises(ValueError, match=f"effort must be an integer in 0..{targets.MAX_EFFORT}"):
        codec.encode(img, effort=targets.MAX_EFFORT + 1)


def test_all_targets_hold_and_only_the_greedy_stops_at_the_first():
    peak = 255.0
    # all: psnr 20 dB is an RMSE of 25.5; with rmse=3 both hold at 3
    assert targets.strictest_rmse(3.0, 20.0, peak) == 3.0
    assert targets.strictest_rmse(None, 20.0, peak) == pytest.approx(25.5)
    assert targets.strictest_rmse(3.0, None, peak) == 3.0
    # any: codec.refine.refine stops at the first rule that holds, the larger RMSE
    assert targets.first_stop_rmse(3.0, 20.0, peak) == pytest.approx(25.5)
    assert targets.strictest_rmse(None, None, peak) is None
    assert targets.first_stop_rmse(None, None, peak) is None
    from codec.refine import refine
    img = smooth(24, 24)
    loose = refine(img, "MAE", rmse=3.0, psnr=20.0)
    assert len(loose.points) == len(refine(img, "MAE", psnr=20.0).points)


def test_coded_stops_are_the_targets_in_quantizer_steps():
    assert targets.coded_stops(None, None, 2.0, 10) == (-1.0, -1.0)
    assert targets.coded_stops(4.0, 3.0, 2.0, 10) == (40.0, 1.5)


def test_a_tile_meets_its_share_of_the_budget():
    img = smooth(8, 8)
    off = img.astype(np.int16) + 2  # every sample 2 off: squared error 4 a sample
    assert targets.meets_share(img, off, 2.0, None, 64, 1)
    assert not targets.meets_share(img, off, 2.0, None, 63, 1)  # fewer pixels answered for
    assert not targets.meets_share(img, off, None, 1.5, 64, 1)
    figures = targets.measure(img, off, 255.0)
    assert figures["rmse"] == 2.0 and figures["max_error"] == 2.0


@pytest.mark.parametrize("options, message", [
    ({}, "error target"), ({"psnr": 0}, "psnr must be a positive"),
    ({"rmse": -1}, "rmse must be a non-negative"),
    ({"max_error": 1, "coarsen": 0.5}, "coarsen must be a number >= 1"),
    ({"max_error": 1, "coarsen": "x"}, "coarsen must be a number"),
])
def test_tile_options_are_checked_when_made(options, message):
    with pytest.raises(ValueError, match=message):
        codec.TileOptions(**options)
    with pytest.raises(TypeError):
        codec.TileOptions.of(codec.TileOptions(max_error=1), tile=3)


@pytest.mark.parametrize("levels", ["x", 2.5, 0, 256])
def test_a_levels_that_is_no_whole_number_in_range_is_refused_by_name(levels):
    # "x" used to escape as int()'s own "invalid literal" message
    with pytest.raises(ValueError, match=r"levels must be an integer in 1\.\.255"):
        targets.validate(levels=levels)
