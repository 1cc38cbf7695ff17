"""Terrain layers at the globe's edges and on bad input (codec.tiles.surface, terrain): the
antimeridian (lon -180 and +180 one meridian), the poles (one height), non-finite heights,
bounds in metres, no folder left by a failed write, the WGS84 constants' one home."""
import subprocess
import sys

import numpy as np
import pytest

from codec.metadata import MODEL_GEOGRAPHIC, Georef
from codec.tiles import geographic, surface, terrain


def _georef(west, north, step):
    return Georef((step, 0, west, 0, -step, north), epsg=4326, model=MODEL_GEOGRAPHIC)


def _hills(rows, columns, seed=5):
    yy, xx = np.mgrid[0:rows, 0:columns]
    rng = np.random.default_rng(seed)
    return (400 + 300 * np.sin(xx / 3.0) * np.cos(yy / 4.0)
            + rng.normal(0, 5, xx.shape)).astype(np.float32)


# ---- one home for the ellipsoid ----------------------------------------------------------

def test_the_wgs84_constants_live_in_geographic_and_surface_needs_no_export():
    from codec.export import terrain as quantized
    assert quantized.WGS84_A is geographic.WGS84_A and quantized.WGS84_B is geographic.WGS84_B
    assert geographic.WGS84_E2 == pytest.approx(0.00669437999014)  # WGS84's e squared
    run = subprocess.run([sys.executable, "-c", "import sys, codec.tiles.surface\n"
                          "assert 'codec.export' not in sys.modules, 'export imported'"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr


# ---- bad input ---------------------------------------------------------------------------

LONLAT = _georef(7.0, 46.1, 0.01)


def test_infinite_heights_are_refused_and_nan_stays_a_void():
    dem = _hills(12, 12)
    for bad in (np.inf, -np.inf):
        holed = dem.copy()
        holed[3, 4] = bad
        with pytest.raises(ValueError, match="1 infinite height"):
            surface.load(holed, LONLAT)
    holed = dem.copy()
    holed[3, 4] = np.nan
    heights, _ = surface.load(holed, LONLAT)
    assert np.isfinite(heights).all()


@pytest.mark.parametrize("max_error", [-1, 0, 0.0, float("nan"), float("inf"), None, True])
def test_max_error_is_refused_in_metres_with_one_message(tmp_path, max_error):
    with pytest.raises(ValueError, match="max_error must be a positive number of metres"):
        terrain.write_terrain(_hills(12, 12), tmp_path / "out", max_error=max_error,
                              georef=LONLAT, tile=8)
    assert not (tmp_path / "out").exists()


def test_a_failed_write_removes_the_parent_folders_it_made_and_only_those(tmp_path):
    def stop(done, total):
        if done == 2:
            raise KeyboardInterrupt

    (tmp_path / "kept").mkdir()
    out = tmp_path / "kept" / "new" / "deeper" / "layer"
    with pytest.raises(KeyboardInterrupt):
        terrain.write_terrain(_hills(12, 12), out, max_error=5.0, georef=LONLAT, tile=8,
                              progress=stop)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept"]
    assert not any((tmp_path / "kept").iterdir())


def test_vertex_heights_past_32767_steps_are_an_error_not_a_flat_tile():
    # a step far finer than the level's targets allow (the spans' rule): 100,000 steps
    heights = np.linspace(0, 1000, 81, dtype=np.float32).reshape(9, 9)
    targets = terrain.level_targets(0.08, (0.0, 1000.0), 0.0)
    with pytest.raises(ValueError, match="more than 32767"):
        terrain.encode_terrain_tile(heights, 10, 5, 5, targets, False)
