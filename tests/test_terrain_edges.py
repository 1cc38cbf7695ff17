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
