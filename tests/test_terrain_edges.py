"""Terrain layers at the globe's edges and on bad input (codec.tiles.surface, terrain): the
antimeridian (lon -180 and +180 one meridian), the poles (one height), non-finite heights,
bounds in metres, no folder left by a failed write, the WGS84 constants' one home
(codec.wgs84)."""
import gzip
import io
import json
import subprocess
import sys

import numpy as np
import pytest

from codec import decoder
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

def test_the_wgs84_constants_have_one_home_that_joins_no_two_sides():
    from codec import wgs84
    from codec.export import terrain as quantized
    assert quantized.wgs84 is wgs84 and surface.wgs84 is wgs84
    assert wgs84.E2 == pytest.approx(0.00669437999014)  # WGS84's e squared
    # the tile sets do not load the exporter, and the exporter not the tile sets (encoder)
    for module, away in (("codec.tiles.surface", "codec.export"),
                         ("codec.export.terrain", "codec.tiles")):
        run = subprocess.run([sys.executable, "-c", f"import sys, {module}\n"
                              f"assert {away!r} not in sys.modules, {away!r}"],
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


# ---- the antimeridian and the poles ------------------------------------------------------

GLOBAL = _georef(-180.0, 90.0, 10.0)  # 36 x 18 pixels of 10 degrees: the whole globe


@pytest.fixture(scope="module")
def global_layer(tmp_path_factory):
    out = tmp_path_factory.mktemp("global") / "layer"
    grid = terrain.write_terrain(_hills(18, 36), out, max_error=20.0, georef=GLOBAL, tile=8,
                                 normals=True)
    return grid, out


def _seam_pairs(grid):
    """Per level and tile row: the westmost and eastmost tiles (on the seam if they touch
    -180 and 180)."""
    for z in range(grid.max_zoom + 1):
        x0, y0, x1, y1 = grid.block(z)
        for y in range(y0, y1 + 1):
            yield z, (x0, y), (x1, y)


def _column(data, i):
    """``{row: value}`` of a .tri tile's vertices in grid column ``i``."""
    points, values, _ = decoder.decode_mesh(data, strict=True)
    return {int(r): float(v) for (c, r), v in zip(points, values[:, 0]) if c == i}


def test_a_global_dem_has_one_seam_at_every_level(global_layer):
    grid, out = global_layer
    assert grid.footprint.wraps
    t, pairs = grid.tile, 0
    for z, (x0, y), (x1, _) in _seam_pairs(grid):
        assert (x0, x1) == (0, (2 << z) - 1)
        west, east = grid.heights(z, x0, y, 1), grid.heights(z, x1, y, 1)
        # lon -180 and +180 (and the normals' margin columns beside them) hold one height
        np.testing.assert_array_equal(west[:, :3], east[:, -3:])
        assert np.abs(west[1:-1, 1]).min() > 50  # the DEM's own heights, not the taper's 0
        # the files: the seam edge has the same vertices, with the same values, in both
        left = _column((out / str(z) / str(x0) / f"{y}.tri").read_bytes(), 0)
        right = _column((out / str(z) / str(x1) / f"{y}.tri").read_bytes(), t)
        assert left == right and len(left) >= 2
        pairs += 1
    assert pairs == sum(1 << z for z in range(grid.max_zoom + 1))


def test_the_terrain_tiles_share_the_seam_edge(global_layer):
    reader = pytest.importorskip("quantized_mesh_tile.terrain")
    grid, out = global_layer

    def edge(z, x, y, side):
        west, south, east, north = geographic.rectangle(z, x, y)
        tile = reader.TerrainTile(west=west, south=south, east=east, north=north)
        data = gzip.decompress((out / str(z) / str(x) / f"{y}.terrain").read_bytes())
        tile.fromBytesIO(io.BytesIO(data), hasLighting=True)
        listed = tile.westI if side == "west" else tile.eastI
        return sorted((tile.v[k], round(tile.getVerticesCoordinates()[k][2], 3),
                       tuple(tile.vLight[k])) for k in listed)

    for z, (x0, y), (x1, _) in _seam_pairs(grid):
        assert edge(z, x0, y, "west") == edge(z, x1, y, "east")


@pytest.mark.parametrize("west", [170.0, -180.0])
def test_a_dem_touching_the_antimeridian_tapers_across_it(west):
    # 10 degrees wide at 10..20 N, touching +180 (from the west) or -180 (from the east)
    grid = terrain.TerrainGrid(_hills(20, 20), georef=_georef(west, 20.0, 0.5), tile=8,
                               max_zoom=4)
    for z in range(1, grid.max_zoom + 1):
        last, y = (2 << z) - 1, grid.block(z)[1]
        at_180 = grid.heights(z, last, y, 1)[:, -3:]  # 180 - s, 180, 180 + s
        at_minus_180 = grid.heights(z, 0, y, 1)[:, :3]  # -180 - s, -180, -180 + s
        np.testing.assert_array_equal(at_180, at_minus_180)
        # on the seam, the DEM's edge height, not the far side's taper at 0
        lats = geographic.grid_rows(z, y, grid.tile, 1)
        rows = (lats > 10.5) & (lats < 19.5)
        assert np.abs(at_180[rows, 1]).min() > 50


def test_a_dem_with_a_meridian_twice_is_refused():
    # 37 columns of 10 degrees centred on -180 .. 180: the first and last are one meridian
    with pytest.raises(ValueError, match="more than 360.*one meridian"):
        surface.load(_hills(18, 37), _georef(-185.0, 90.0, 10.0))


def test_each_pole_is_one_height_the_mean_of_the_dems_edge_row(global_layer):
    grid, out = global_layer
    dem = _hills(18, 36).astype(np.float64)
    for z in range(grid.max_zoom + 1):
        x0, y0, x1, y1 = grid.block(z)
        north = np.concatenate([grid.heights(z, x, y1)[0] for x in range(x0, x1 + 1)])
        south = np.concatenate([grid.heights(z, x, y0)[-1] for x in range(x0, x1 + 1)])
        assert (north == np.float32(dem[0].mean())).all()
        assert (south == np.float32(dem[-1].mean())).all()
        # and the layer holds them: one value on each pole row of the .tri tiles
        for x in range(x0, x1 + 1):
            picture = decoder.decode((out / str(z) / str(x) / f"{y1}.tri").read_bytes())
            assert np.ptp(picture[0]) == 0


def test_a_pole_the_taper_reaches_is_one_height_too():
    # 80..88 N: the taper (5 degrees) reaches the pole, 2 degrees away
    grid = terrain.TerrainGrid(_hills(16, 20), georef=_georef(0.0, 88.0, 0.5), tile=8,
                               max_zoom=4)
    pole = grid.footprint.pole_height(90.0)
    assert 0 < pole < _hills(16, 20)[0].mean()
    for z in range(grid.max_zoom + 1):
        row = np.concatenate([grid.heights(z, x, (1 << z) - 1)[0] for x in range(2 << z)])
        assert (row == pole).all()


def test_the_global_layer_is_within_its_bounds(global_layer):
    grid, out = global_layer
    bounds = json.loads((out / "layer.json").read_text())["tri"]["maxError"]
    for z in range(grid.max_zoom + 1):
        for x, y in grid.tiles(z):
            picture = decoder.decode((out / str(z) / str(x) / f"{y}.tri").read_bytes())
            assert np.abs(picture - grid.heights(z, x, y)).max() <= bounds[z]


def test_the_seam_and_the_poles_are_exact_whatever_the_tile_step():
    # T = 39: 78 * (180 / 78) is not 180 in float64 (spacing's rounding)
    for z in (0, 3):
        assert geographic.grid_columns(z, (2 << z) - 1, 39)[-1] == 180.0
        assert geographic.grid_columns(z, 0, 39)[0] == -180.0
        assert geographic.grid_rows(z, 0, 39)[-1] == -90.0
        assert geographic.grid_rows(z, (1 << z) - 1, 39)[0] == 90.0


def test_the_global_layer_as_a_globe_draws_it_is_within_its_bounds(global_layer):
    pytest.importorskip("quantized_mesh_tile.terrain")
    from test_terrain import _check_meshes  # both meshes drawn linearly, u, v rounded
    _check_meshes(*global_layer)


def test_a_grid_point_on_a_global_dems_last_pixel_centre_samples_it():
    # 64 columns of 5.625 degrees: level 6's tile 126 (T = 8) ends on the last pixel's
    # centre, 177.1875, which takes no weight from the first column across the seam
    dem = _hills(32, 64)
    grid = terrain.TerrainGrid(dem, georef=_georef(-180.0, 90.0, 5.625), tile=8, max_zoom=6)
    assert geographic.grid_columns(6, 126, 8)[-1] == 177.1875
    assert geographic.grid_rows(6, 46, 8)[0] == 90 - 5.625 * 8.5  # and row 8's
    heights = grid.heights(6, 126, 46)
    assert heights[0, -1] == pytest.approx(dem[8, -1], abs=1e-3)
    np.testing.assert_array_equal(heights[:, -1], grid.heights(6, 127, 46)[:, 0])
