"""Terrain layers (codec.tiles.terrain): Cesium's geographic tiles, layer.json, each level
within its bound, identical shared edges at every level, normals, gzip, sources in other
CRSs, Dask runs equal to the serial one, bad input."""
import dataclasses
import gzip
import io
import json
import os

import numpy as np
import pytest

from codec import decoder, metadata
from codec.metadata import MODEL_GEOGRAPHIC, Georef
from codec.options import TileOptions
from codec.tiles import geographic, terrain
from codec.tiles.encode import encode_tile, make_targets


WEST, NORTH, N = 7.0, 46.1, 65
STEP = 0.05 / (N - 1)
LONLAT = Georef((STEP, 0, WEST - STEP / 2, 0, -STEP, NORTH + STEP / 2), epsg=4326,
                model=MODEL_GEOGRAPHIC)


def _dem(n=N, seed=3):
    yy, xx = np.mgrid[0:n, 0:n]
    rng = np.random.default_rng(seed)
    return (700 + 250 * np.sin(xx / 9.0) * np.cos(yy / 11.0) + 2.0 * xx
            + rng.normal(0, 0.5, xx.shape)).astype(np.float32)


@pytest.fixture(scope="module")
def dem():
    return _dem()


@pytest.fixture(scope="module")
def layer(dem, tmp_path_factory):
    out = tmp_path_factory.mktemp("layer") / "dem"
    grid = terrain.write_terrain(dem, out, max_error=1.0, georef=LONLAT, tile=16,
                                 normals=True)
    return grid, out


def _read(out, z, x, y):
    """A tile as quantized-mesh-tile reads it (with its normals if the layer has them)."""
    reader = pytest.importorskip("quantized_mesh_tile.terrain")  # only the tests reading .terrain skip
    lighting = "extensions" in json.loads((out / "layer.json").read_text())
    west, south, east, north = geographic.rectangle(z, x, y)
    tile = reader.TerrainTile(west=west, south=south, east=east, north=north)
    tile.fromBytesIO(io.BytesIO(gzip.decompress((out / str(z) / str(x) / f"{y}.terrain")
                                                .read_bytes())), hasLighting=lighting)
    return tile


# ---- the tiling scheme ------------------------------------------------------------------

def test_tile_ranges_and_tms_y_are_cesiums():
    # level z: 2**(z+1) x 2**z tiles of 180 / 2**z degrees; y counted from the south
    assert geographic.rectangle(0, 1, 0) == (0.0, -90.0, 180.0, 90.0)
    assert geographic.rectangle(1, 2, 1) == (0.0, 0.0, 90.0, 90.0)
    assert geographic.rectangle(3, 0, 0) == (-180.0, -90.0, -157.5, -67.5)
    bounds = (7.0, 46.0, 7.1, 46.1)  # 187 / (180 / 4096) = 4255.3, 187.1 / ... = 4257.6
    assert geographic.tile_block(bounds, 12) == (4255, 3094, 4257, 3097)
    assert geographic.tile_block(bounds, 1) == (2, 1, 2, 1)
    assert geographic.tile_block(bounds, 0) == (0, 0, 1, 0)  # both roots, always
    assert geographic.tile_block((-70.5, -33.6, -70.4, -33.4), 3) == (4, 2, 4, 2)
    # an edge on a tile border does not reach into the next tile
    assert geographic.tile_block((0.0, 0.0, 90.0, 45.0), 1) == (2, 1, 2, 1)
    assert geographic.tile_block((0.0, 0.0, 90.0, 45.0), 2) == (4, 2, 5, 2)
    # the DEM's resolution picks the finest level: spacing 180 / (2**z * T) <= resolution
    assert geographic.zoom_for(180 / (64 * 2 ** 10), 64) == 10
    assert geographic.zoom_for(180 / (64 * 2 ** 10) * 0.99, 64) == 11
    # grid points from integers: a shared column is the same float in both tiles
    assert geographic.grid_columns(9, 5, 16)[-1] == geographic.grid_columns(9, 6, 16)[0]
    assert geographic.grid_rows(9, 5, 16)[0] == geographic.grid_rows(9, 6, 16)[-1]


def test_layer_json_lists_the_levels_tiles(layer):
    grid, out = layer
    doc = json.loads((out / "layer.json").read_text())
    assert doc["format"] == "quantized-mesh-1.0" and doc["scheme"] == "tms"
    assert doc["projection"] == "EPSG:4326" and doc["tilejson"] == "2.1.0"
    assert doc["tiles"] == ["{z}/{x}/{y}.terrain?v={version}"]
    assert doc["extensions"] == ["octvertexnormals"]
    # 0.05 degrees at 16-step tiles: 180 / (2**z * 16) <= 0.05 / 64 first at z = 14
    assert grid.max_zoom == doc["maxzoom"] == 14 and len(doc["available"]) == 15
    assert doc["bounds"] == pytest.approx([WEST - STEP / 2, NORTH - 0.05 - STEP / 2,
                                           WEST + 0.05 + STEP / 2, NORTH + STEP / 2])
    assert doc["available"][0] == [{"startX": 0, "startY": 0, "endX": 1, "endY": 0}]
    for z, ranges in enumerate(doc["available"]):
        (r,) = ranges
        assert (r["startX"], r["startY"], r["endX"], r["endY"]) == grid.block(z)
        on_disk = {(int(p.parent.name), int(p.stem)) for p in (out / str(z)).glob("*/*.tri")}
        assert on_disk == set(grid.tiles(z))
        assert {(int(p.parent.name), int(p.stem))
                for p in (out / str(z)).glob("*/*.terrain")} == on_disk
    tri = doc["tri"]
    assert tri["tiles"] == ["{z}/{x}/{y}.tri"] and tri["samples"] == 17
    assert tri["maxError"] == [2.0 ** (14 - z) for z in range(15)]


# ---- meshes ------------------------------------------------------------------------------

def _drawn_linearly(xy, heights, triangles, t):
    """A mesh's heights at the grid points ``(0..t)^2`` (row 0 north), each the plane of
    the triangle it lies in: what a globe draws (no rounding to the .tri's step)."""
    out = np.full((t + 1, t + 1), np.nan)
    gy, gx = np.mgrid[0:t + 1, 0:t + 1]
    for tri in triangles:
        (x0, y0), (x1, y1), (x2, y2) = xy[tri]
        det = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
        a = ((y1 - y2) * (gx - x2) + (x2 - x1) * (gy - y2)) / det
        b = ((y2 - y0) * (gx - x2) + (x0 - x2) * (gy - y2)) / det
        c = 1 - a - b
        inside = (a >= -1e-9) & (b >= -1e-9) & (c >= -1e-9)
        h = a * heights[tri[0]] + b * heights[tri[1]] + c * heights[tri[2]]
        out[inside] = h[inside]
    assert not np.isnan(out).any()
    return out


def test_every_tile_is_within_its_levels_bound_and_the_terrain_is_the_same_mesh(layer):
    _check_meshes(*layer)


def _check_meshes(grid, out, levels=None):
    bounds = json.loads((out / "layer.json").read_text())["tri"]["maxError"]
    t = grid.tile
    for z in range(grid.max_zoom + 1) if levels is None else levels:
        for x, y in grid.tiles(z):
            data = (out / str(z) / str(x) / f"{y}.tri").read_bytes()
            heights = grid.heights(z, x, y)
            assert heights.shape == (t + 1, t + 1)
            decoded = decoder.decode(data, strict=True)
            assert np.abs(decoded.astype(np.float64) - heights).max() <= bounds[z]
            points, values, triangles = decoder.decode_mesh(data)
            tile = _read(out, z, x, y)
            u, v, h = (np.array(a) for a in (tile.u, tile.v, tile.h))
            # the same vertices: u, v at the grid points, heights the .tri's values
            column, row = np.rint(u * t / 32767).astype(int), t - np.rint(v * t / 32767)
            index = {(int(a), int(b)): k for k, (a, b) in enumerate(points)}
            which = np.array([index[(a, int(b))] for a, b in zip(column, row)])
            assert sorted(which) == list(range(len(points)))
            coords = np.array(tile.getVerticesCoordinates())
            np.testing.assert_allclose(coords[:, 2], values[which, 0], atol=1e-3)
            # drawn linearly, as a globe draws them: the .tri's vertices, and the
            # .terrain's where quantized-mesh puts them (u, v rounded to 1/32767)
            tri_mesh = _drawn_linearly(points.astype(float), values[:, 0], triangles, t)
            assert np.abs(tri_mesh - heights).max() <= bounds[z]
            placed = np.column_stack([u * t / 32767, t - v * t / 32767])
            faces_qm = np.array(tile.indices).reshape(-1, 3)
            qm_mesh = _drawn_linearly(placed, coords[:, 2], faces_qm, t)
            assert np.abs(qm_mesh - heights).max() <= bounds[z]
            faces = which[np.array(tile.indices).reshape(-1, 3)]
            assert {frozenset(f) for f in faces} == {frozenset(f) for f in triangles}
            # counter-clockwise seen from above (Cesium culls back faces)
            a, b, c = (np.stack([u, v], 1)[np.array(tile.indices).reshape(-1, 3)[:, k]]
                       .astype(np.int64) for k in range(3))
            ab, ac = b - a, c - a
            assert (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0] > 0).all()


def _edge(tile, side):
    coords = np.array(tile.getVerticesCoordinates())
    listed = coords[np.array({"west": tile.westI, "east": tile.eastI, "south": tile.southI,
                              "north": tile.northI}[side])]
    along = 1 if side in ("west", "east") else 0
    return listed[np.argsort(listed[:, along])]


def test_neighbours_share_identical_edge_vertices_at_every_level(layer):
    assert _check_edges(*layer) >= 20


def _check_edges(grid, out):
    pairs = 0
    for z in range(grid.max_zoom + 1):
        have = set(grid.tiles(z))
        for x, y in have:
            for (dx, dy), mine, theirs in (((1, 0), "east", "west"),
                                           ((0, 1), "north", "south")):
                if (x + dx, y + dy) not in have:
                    continue
                a = _edge(_read(out, z, x, y), mine)
                b = _edge(_read(out, z, x + dx, y + dy), theirs)
                assert len(a) == len(b) >= 2
                np.testing.assert_allclose(a[:, :2], b[:, :2], rtol=0, atol=1e-12)
                np.testing.assert_allclose(a[:, 2], b[:, 2], rtol=0, atol=1e-3)
                pairs += 1
    return pairs


def test_a_steep_dem_keeps_the_bound_through_quantized_mesh_rounding(tmp_path, dem):
    # slopes up to 3: u, v rounded to 1/32767 of a 64-step tile move heights by ~0.1 m, which
    # the targets leave room for (the check fails with TerrainGrid.uv_shift at 0)
    grid = terrain.TerrainGrid(dem * 3, georef=LONLAT, tile=64)
    assert 0.05 < grid.uv_shift(grid.max_zoom) < 0.5
    terrain.write_terrain(grid, tmp_path / "steep", max_error=1.0)
    _check_meshes(grid, tmp_path / "steep", [grid.max_zoom])


def test_the_quantizer_step_costs_few_vertices():
    # the mesh held to the level's targets against the mesher's own at the full bound with
    # heights unquantized: 1.13x at a step of bound / 8, 1.62x at bound / 2 (the picture
    # held to bound - step/2, vertex heights on a coarse lattice)
    grid = terrain.TerrainGrid(_dem(129), georef=LONLAT, tile=64)
    z, bound = grid.max_zoom, 2.0
    held = own = 0
    for x, y in grid.tiles(z):
        heights = grid.heights(z, x, y)
        targets = terrain.level_targets(bound, grid.height_range, float(np.ptp(heights)),
                                        grid.uv_shift(z))
        unquantized = dataclasses.replace(make_targets(
            np.float32, 1, [grid.height_range], TileOptions(max_error=bound / 1000)),
            max_error=bound)
        held += len(decoder.decode_mesh(encode_tile(heights, targets, 64 * 64))[0])
        own += len(decoder.decode_mesh(encode_tile(heights, unquantized, 64 * 64))[0])
    assert held <= 1.2 * own


def test_tiles_spanning_more_than_32767_steps_take_a_coarser_step():
    # a tile of 3,000 m of heights at a bound of 0.1 m: steps of 0.0125 m would be 240,000
    targets = terrain.level_targets(0.1, (0.0, 4000.0), 3000.0)
    assert targets.quantizer.step == pytest.approx(3000 / (32767 - 8))
    assert targets.max_error == pytest.approx(0.1 - targets.quantizer.step / 2)
    with pytest.raises(ValueError, match="cannot be held by quantized-mesh"):
        terrain.level_targets(0.1, (0.0, 4000.0), 3000.0, shift=0.06)


def test_normals_are_written_alike_on_shared_edges_and_point_up(layer):
    grid, out = layer
    z = grid.max_zoom
    (x, y), = [(x, y) for x, y in grid.tiles(z) if (x + 1, y) in grid.tiles(z)][:1]
    left, right = _read(out, z, x, y), _read(out, z, x + 1, y)
    for tile in (left, right):
        normals = np.array(tile.vLight)
        assert normals.shape == (len(tile.u), 3)
        coords = np.array(tile.getVerticesCoordinates())
        lam, phi = np.radians(coords[:, 0]), np.radians(coords[:, 1])
        up = np.column_stack([np.cos(phi) * np.cos(lam), np.cos(phi) * np.sin(lam),
                              np.sin(phi)])
        assert ((normals * up).sum(axis=1) > 0.5).all()
    order_a = np.argsort(np.array(left.v)[left.eastI])
    order_b = np.argsort(np.array(right.v)[right.westI])
    np.testing.assert_array_equal(np.array(left.vLight)[np.array(left.eastI)[order_a]],
                                  np.array(right.vLight)[np.array(right.westI)[order_b]])
    # without normals=: no extension, no "extensions" key
    plain = terrain.layer_json(grid, [1.0] * (z + 1), False)
    assert "extensions" not in plain


def test_terrain_tiles_are_gzip_as_cesium_expects(layer):
    _, out = layer
    files = list(out.glob("*/*/*.terrain"))
    assert files and all(f.read_bytes()[:2] == b"\x1f\x8b" for f in files)
    assert all(not f.read_bytes().startswith(b"\x1f\x8b") for f in out.glob("*/*/*.tri"))


# ---- heights -----------------------------------------------------------------------------

def test_heights_outside_the_dem_taper_to_zero_without_a_wall(layer, dem):
    grid, _ = layer
    # inside: the DEM at its pixel centres
    z = grid.max_zoom
    x, y = grid.tiles(z)[0]
    lons = geographic.grid_columns(z, x, grid.tile)
    lats = geographic.grid_rows(z, y, grid.tile)
    heights = grid.heights(z, x, y)
    west, south, east, north = grid.bounds
    inside = (lons > west + STEP) & (lons < east - STEP)
    rows = (lats > south + STEP) & (lats < north - STEP)
    assert inside.any() and rows.any()
    i, j = np.flatnonzero(rows)[0], np.flatnonzero(inside)[0]
    col, row = (lons[j] - WEST) / STEP, (NORTH - lats[i]) / STEP
    c0, r0 = int(col), int(row)
    tx, ty = col - c0, row - r0
    expect = (dem[r0, c0] * (1 - tx) * (1 - ty) + dem[r0, c0 + 1] * tx * (1 - ty)
              + dem[r0 + 1, c0] * (1 - tx) * ty + dem[r0 + 1, c0 + 1] * tx * ty)
    assert heights[i, j] == pytest.approx(expect, abs=1e-3)
    # the root tiles: 0 far away (this DEM is smaller than their spacing: 0 everywhere)
    assert not grid.heights(0, 0, 0).any() and not grid.heights(0, 1, 0).any()
    # a walk east out of the DEM at level z: no step larger than the DEM's own
    line = np.concatenate([grid.heights(z, xx, y)[np.flatnonzero(rows)[0]]
                           for xx, yy in grid.tiles(z) if yy == y])
    assert np.abs(np.diff(line)).max() < np.abs(np.diff(dem, axis=1)).max() + 1


def test_voids_are_filled_and_sources_agree(tmp_path, dem):
    holed = dem.copy()
    holed[20:30, 10:40] = np.nan
    grid = terrain.TerrainGrid(holed, georef=LONLAT, tile=16, max_zoom=12)
    z = 12
    assert all(np.isfinite(grid.heights(z, x, y)).all() for x, y in grid.tiles(z))
    # .npy + georef, a GeoTIFF in EPSG:4326: the heights of the array
    np.save(tmp_path / "dem.npy", dem)
    metadata.write_geotiff(tmp_path / "dem.tif", dem, georef=LONLAT)
    ref = terrain.TerrainGrid(dem, georef=LONLAT, tile=16, max_zoom=12)
    for source, georef in ((str(tmp_path / "dem.npy"), LONLAT),
                           (str(tmp_path / "dem.tif"), None)):
        other = terrain.TerrainGrid(source, georef=georef, tile=16, max_zoom=12)
        assert other.bounds == ref.bounds
        for x, y in ref.tiles(z):
            np.testing.assert_array_equal(other.heights(z, x, y), ref.heights(z, x, y))


def test_a_utm_source_is_reprojected(tmp_path, dem):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine
    path = tmp_path / "utm.tif"
    # 30 m pixels near 7.0 E 46.0 N in UTM zone 32 (EPSG:32632)
    with rasterio.open(path, "w", driver="GTiff", width=N, height=N, count=1,
                       dtype="float32", crs="EPSG:32632",
                       transform=Affine(30, 0, 345000, 0, -30, 5100000)) as dst:
        dst.write(dem, 1)
    grid = terrain.TerrainGrid(str(path), tile=16)
    with rasterio.open(path) as src:
        from rasterio.warp import transform_bounds
        expect = transform_bounds(src.crs, "EPSG:4326", *src.bounds)
    assert grid.bounds == pytest.approx(expect, abs=1e-3)
    # the height at the DEM's centre pixel, placed by PROJ
    from rasterio.warp import transform
    (lon,), (lat,) = transform("EPSG:32632", "EPSG:4326", [345000 + 30 * 32.5],
                               [5100000 - 30 * 32.5])
    z = grid.max_zoom
    x = int((lon + 180) // geographic.tile_degrees(z))
    y = int((lat + 90) // geographic.tile_degrees(z))
    lons = geographic.grid_columns(z, x, 16)
    lats = geographic.grid_rows(z, y, 16)
    j, i = np.argmin(np.abs(lons - lon)), np.argmin(np.abs(lats - lat))
    assert abs(grid.heights(z, x, y)[i, j] - dem[32, 32]) < 15  # within a pixel's slope
    out = tmp_path / "layer"
    terrain.write_terrain(grid, out, max_error=2.0)
    assert (out / "layer.json").exists()


def test_a_crs_that_cannot_be_placed_is_refused(tmp_path, dem):
    pytest.importorskip("rasterio")
    geocentric = Georef(LONLAT.transform, epsg=4978, model=metadata.MODEL_GEOCENTRIC)
    with pytest.raises(ValueError, match="EPSG:4978"):
        terrain.TerrainGrid(dem, georef=geocentric)
    with pytest.raises(ValueError, match="LOCAL_CS"):
        terrain.TerrainGrid(dem, georef=Georef(LONLAT.transform, wkt='LOCAL_CS["site"]'))
    with pytest.raises(ValueError, match="EPSG:99999"):
        terrain.TerrainGrid(dem, georef=Georef((30, 0, 0, 0, -30, 0), epsg=99999))


# ---- Dask --------------------------------------------------------------------------------

def _files(out):
    return {os.path.relpath(p, out): open(p, "rb").read()
            for p in map(str, out.rglob("*")) if os.path.isfile(p)}


def test_dask_layer_equals_the_serial_bytes(client, layer, dem, tmp_path):
    _, serial = layer
    out = tmp_path / "dask"
    terrain.write_terrain(dem, out, max_error=1.0, georef=LONLAT, tile=16, normals=True,
                          scheduler=client)
    assert _files(out) == _files(serial)


# ---- bad input ---------------------------------------------------------------------------

def test_bad_input_is_a_clear_error_and_leaves_no_directory(tmp_path, dem):
    out = tmp_path / "out"
    np.save(tmp_path / "plain.npy", dem)
    cases = [
        (dict(dem=dem), "no georeferencing"),
        (dict(dem=str(tmp_path / "plain.npy")), "plain.npy' has no georeferencing"),
        (dict(dem=np.zeros((0, 5), np.float32), georef=LONLAT), "at least 2x2"),
        (dict(dem=np.full((9, 9), np.nan, np.float32), georef=LONLAT), "every sample is a void"),
        (dict(dem=dem, georef=LONLAT, max_error=0), "max_error"),
        (dict(dem=dem, georef=LONLAT, max_error=float("nan")), "max_error"),
        (dict(dem=dem, georef=LONLAT, tile=0), "tile"),
        (dict(dem=dem, georef=LONLAT, max_zoom=99), "max_zoom"),
        (dict(dem=np.zeros((9, 9, 3), np.float32), georef=LONLAT), "one height"),
        (dict(dem=dem, georef=Georef((STEP, 0, 179.99, 0, -STEP, 46))), "antimeridian"),
        (dict(dem=dem * 3, georef=LONLAT, tile=256, max_error=0.2), "a smaller tile"),
    ]
    for args, message in cases:
        args = dict(dict(max_error=1.0), **args)
        with pytest.raises(ValueError, match=message):
            terrain.write_terrain(args.pop("dem"), out, **args)
        assert sorted(os.listdir(tmp_path)) == ["plain.npy"], message
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(ValueError, match="not an empty directory"):
        terrain.write_terrain(dem, tmp_path / "full", max_error=1.0, georef=LONLAT)

    def stop(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        terrain.write_terrain(dem, out, max_error=1.0, georef=LONLAT, tile=16, progress=stop)
    assert sorted(os.listdir(tmp_path)) == ["full", "plain.npy"]  # nothing half-written


# ---- command line ------------------------------------------------------------------------

def test_tri_tile_terrain_writes_the_layer_of_the_api(tmp_path, dem):
    from click.testing import CliRunner

    from codec.cli import tile
    metadata.write_geotiff(tmp_path / "dem.tif", dem, georef=LONLAT)
    runner = CliRunner()
    result = runner.invoke(tile, [str(tmp_path / "dem.tif"), "-o", str(tmp_path / "cli"),
                                  "--terrain", "--max-error", "1", "--max-zoom", "12",
                                  "--tile", "16", "--normals"])
    assert result.exit_code == 0, result.output
    assert "tiles, levels 0..12" in result.output and "bytes of .tri" in result.output
    terrain.write_terrain(dem, tmp_path / "api", max_error=1.0, georef=LONLAT, tile=16,
                          max_zoom=12, normals=True)
    assert _files(tmp_path / "cli") == _files(tmp_path / "api")
    # TILE is 64 unless given
    result = runner.invoke(tile, [str(tmp_path / "dem.tif"), "-o", str(tmp_path / "t64"),
                                  "--terrain", "--max-error", "2", "--max-zoom", "9"])
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "t64" / "layer.json").read_text())["tri"]["tile"] == 64
    for args, message in ((["--rmse", "1"], "not --rmse"), (["-o", "-"], "a folder"),
                          (["--levels", "3"], "not --levels")):
        result = runner.invoke(tile, [str(tmp_path / "dem.tif"), "-o", str(tmp_path / "x"),
                                      "--terrain", "--max-error", "1"] + args)
        assert result.exit_code == 2 and message in result.output, result.output
    result = runner.invoke(tile, [str(tmp_path / "dem.tif"), "-o", str(tmp_path / "y.tts"),
                                  "--max-error", "1", "--normals"])
    assert result.exit_code == 2 and "go with --terrain" in result.output
    np.save(tmp_path / "plain.npy", dem)  # no georeferencing: one line, exit 1
    result = runner.invoke(tile, [str(tmp_path / "plain.npy"), "-o", str(tmp_path / "z"),
                                  "--terrain", "--max-error", "1"])
    assert result.exit_code == 1 and "no georeferencing" in result.output
    assert not (tmp_path / "x").exists() and not (tmp_path / "z").exists()
