"""The encoder's and decoder's promises on random inputs (hypothesis), and the findings
of the issue-15 attack that led to them.

For images of every sample type and shape (constant, noise, ramps, extreme values) and
random targets and budgets: the decoded result meets every target asked for, or the call
raises ValueError; the same bytes come out every time; every prefix of a file decodes or
raises TriFormatError, nothing else.
"""
import warnings

import numpy as np
import pytest

import codec
from codec import targets as target_rules

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

DTYPES = [np.uint8, np.uint16, np.int16, np.float32, np.float64]
FAST = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _limits(dtype):
    if np.dtype(dtype).kind == "f":
        return -1e6, 1e6  # beyond, float32 grids are refused (overflow) or coarse
    info = np.iinfo(dtype)
    return int(info.min), int(info.max)


@st.composite
def images(draw, max_side=40):
    dtype = draw(st.sampled_from(DTYPES))
    h = draw(st.integers(1, max_side))
    w = draw(st.integers(1, max_side))
    channels = draw(st.sampled_from([None, None, 1, 2, 3, 4]))
    shape = (h, w) if channels is None else (h, w, channels)
    lo, hi = _limits(dtype)
    kind = draw(st.sampled_from(["constant", "noise", "ramp", "extremes"]))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    if kind == "constant":
        arr = np.full(shape, draw(st.integers(lo, hi) if np.dtype(dtype).kind != "f"
                                  else st.floats(lo, hi)))
    elif kind == "noise":
        a, b = sorted(draw(st.tuples(st.integers(lo, hi), st.integers(lo, hi))))
        arr = rng.uniform(a, b, shape)
    elif kind == "ramp":
        y, x = np.mgrid[0:h, 0:w]
        ramp = (x * 7 + y * 3) % 256
        arr = np.broadcast_to(ramp[..., None] if channels else ramp, shape)
    else:
        arr = rng.choice([lo, hi], shape)
    if np.dtype(dtype).kind != "f":
        arr = np.clip(np.round(arr), lo, hi)
    return np.ascontiguousarray(arr.astype(dtype))


@st.composite
def targets(draw):
    options = {}
    if draw(st.booleans()):
        options["max_error"] = draw(st.sampled_from([0, 0.5, 1, 3, 20, 1000]))
    if draw(st.integers(0, 3)) == 0:
        options["rmse"] = draw(st.sampled_from([0, 0.5, 2, 10]))
    if draw(st.integers(0, 3)) == 0:
        options["psnr"] = draw(st.sampled_from([20.0, 35.0, 60.0]))
    if draw(st.integers(0, 2)) == 0:
        options["points"] = draw(st.integers(1, 200))
    if draw(st.integers(0, 4)) == 0:
        options["max_bytes"] = draw(st.integers(20, 400))
    options["effort"] = draw(st.sampled_from([0, 0, 0, 1]))
    return options


def _peak(image):
    """PSNR peak, written out here (not the codec's) so that the check is independent."""
    if image.dtype == np.uint8:
        return 255.0
    if image.dtype == np.uint16:
        return 65535.0
    return float(image.max()) - float(image.min()) or 1.0


def _hwc(image):
    """(h, w, channels): a 1-channel image decodes as (h, w), whatever its input shape."""
    return image if image.ndim == 3 else image[:, :, None]


def _misses(image, decoded, options):
    err = _hwc(decoded).astype(np.float64) - _hwc(image).astype(np.float64)
    rmse = float(np.sqrt(np.mean(err ** 2)))
    out = []
    if "max_error" in options and np.abs(err).max() > options["max_error"]:
        out.append(("max_error", float(np.abs(err).max())))
    if "rmse" in options and rmse > options["rmse"]:
        out.append(("rmse", rmse))
    if "psnr" in options and rmse > _peak(image) / 10 ** (options["psnr"] / 20):
        out.append(("psnr", rmse))
    return out


@settings(FAST, max_examples=60)
@given(image=images(max_side=100), options=targets())
def test_every_target_holds_or_the_call_raises(image, options):
    try:
        data = codec.encode(image, **options)
    except ValueError:
        return
    decoded = codec.decode(data, max_pixels=None)
    assert decoded.dtype == image.dtype and _hwc(decoded).shape == _hwc(image).shape
    assert _misses(image, decoded, options) == []
    if "max_bytes" in options:
        assert len(data) <= options["max_bytes"]
    if "points" in options:
        corners = len({(0, 0), (image.shape[1] - 1, 0), (0, image.shape[0] - 1),
                       (image.shape[1] - 1, image.shape[0] - 1)})
        assert codec.read_info(data)["points"] <= max(options["points"], corners)
    assert codec.encode(image, **options) == data  # the same bytes every time


@FAST
@given(image=images(max_side=24), data=st.data())
def test_every_prefix_decodes_or_raises_a_format_error(image, data):
    try:
        tri = codec.encode(image, points=data.draw(st.integers(1, 60)), effort=0)
    except ValueError:
        return
    cuts = data.draw(st.lists(st.integers(0, len(tri)), min_size=1, max_size=12))
    for cut in [*cuts, len(tri) - 1, len(tri) // 2]:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", codec.TruncatedFileWarning)
                picture = codec.decode(tri[:cut])
        except codec.TriFormatError:
            continue
        assert _hwc(picture).shape == _hwc(image).shape and picture.dtype == image.dtype
    dec = codec.Decoder(draw=False)
    for start in range(0, len(tri), 7):
        dec.feed(tri[start:start + 7])
    assert dec.complete
    np.testing.assert_array_equal(dec.image(), codec.decode(tri))


# ---- the attack's findings (issue 15), each a case the properties above also cover ----

def _moon():
    from PIL import Image
    from pathlib import Path
    return np.asarray(Image.open(Path(__file__).parent / "data" / "moon-64.png"))


@pytest.mark.parametrize("options, budget, target", [
    (dict(points=10, max_error=0), "points", "max_error"),
    (dict(points=10, psnr=60), "points", "psnr"),
    (dict(max_bytes=200, max_error=0), "max_bytes", "max_error")])
def test_a_target_missed_by_a_budget_raises_naming_both(options, budget, target):
    with pytest.raises(ValueError, match=f"{budget}=.*cannot meet {target}=.*raise {budget}"):
        codec.encode(_moon(), effort=0, **options)


def test_float_grids_with_an_error_of_zero_are_exact_or_refused():
    rng = np.random.default_rng(3)
    metres = np.round(rng.uniform(300, 900, (20, 24))).astype(np.float32)
    data = codec.encode(metres, max_error=0, effort=0)
    np.testing.assert_array_equal(codec.decode(data), metres)
    with pytest.raises(ValueError, match="error of 0"):
        codec.encode(rng.uniform(0, 1, (20, 24)).astype(np.float32), max_error=0)


def test_float32_values_whose_step_would_overflow_encode_to_a_file_decoders_accept():
    ramp = np.linspace(0, 1e35, 32 * 32).reshape(32, 32).astype(np.float32)
    data = codec.encode(ramp, max_error=1e31, effort=0)
    decoded = codec.decode(data)
    assert np.isfinite(decoded).all() and np.abs(decoded.astype(np.float64) - ramp).max() <= 1e31
    with pytest.raises(ValueError, match="float64"):
        codec.encode(np.array([[-3.4e38, 3.4e38], [0, 1]], np.float32))


def test_int16_psnr_peak_is_the_whole_range():
    wide = np.array([[-30000, 30000], [0, 5]], np.int16)
    assert target_rules.peak(wide.dtype, wide) == 60000.0


def test_a_short_coverage_guided_fuzzing_pass_finds_nothing(tmp_path):
    """tools/fuzz_atheris.py for a few seconds: no exception but TriFormatError, no hang."""
    pytest.importorskip("atheris")
    import subprocess
    import sys
    from pathlib import Path
    tool = Path(__file__).resolve().parent.parent / "tools" / "fuzz_atheris.py"
    run = subprocess.run([sys.executable, str(tool), "-runs=3000", "-max_total_time=15",
                          "-timeout=10", "-rss_limit_mb=3000", "-seed=1"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "Done" in run.stderr and not list(tmp_path.glob("crash-*"))
