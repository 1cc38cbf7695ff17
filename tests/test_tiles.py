"""Tile sets (codec.tiles): crack-free shared borders, targets over the whole, window
reads, sources read by windows, Dask runs equal to the serial one (terrain layers:
tests/test_terrain.py)."""
import hashlib
import io
import json
import os
import struct

import numpy as np
import pytest

import codec
from codec import metadata, tiles
from codec.format import TriFormatError
from codec.tiles import layout as tl

DATA = os.path.join(os.path.dirname(__file__), "data", "tiles")


def _dem(h=90, w=101, seed=1):
    yy, xx = np.mgrid[0:h, 0:w]
    rng = np.random.default_rng(seed)
    return (80 * np.sin(xx / 13.0) * np.cos(yy / 17.0) + 0.4 * xx
            + rng.normal(0, 0.4, xx.shape)).astype(np.float32)


def _encode(raster, **options):
    buf = io.BytesIO()
    tiles.encode_tiles(raster, buf, **options)
    return buf.getvalue()


@pytest.fixture(scope="module")
def dem():
    return _dem()


@pytest.fixture(scope="module")
def dem_set(dem):
    return _encode(dem, tile=32, max_error=1.0)


def _open(data):
    return tiles.TileSet(io.BytesIO(data))


def test_shared_borders_carry_the_same_vertices_and_samples(dem_set):
    ts = _open(dem_set)
    lay = ts.layout
    assert lay.levels == 3 and ts.shape(0) == (90, 101)
    checked = 0
    for level in range(lay.levels):
        rows, cols = lay.grid(level)
        meshes = {(r, c): ts.tile_mesh(level, r, c) for r in range(len(rows))
                  for c in range(len(cols))}
        images = {key: ts.decode_tile(level, *key) for key in meshes}

        def on_line(key, axis, at):
            points, values, _ = meshes[key]
            keep = points[:, axis] == at
            order = np.argsort(points[keep, 1 - axis])
            return points[keep][order], values[keep][order]

        for (r, c) in meshes:
            if (r, c + 1) in meshes:  # the column both hold
                x = cols[c][1]
                pa, va = on_line((r, c), 0, x)
                pb, vb = on_line((r, c + 1), 0, x)
                assert np.array_equal(pa, pb) and np.array_equal(va, vb)
                assert np.array_equal(images[r, c][:, -1], images[r, c + 1][:, 0])
                checked += 1
            if (r + 1, c) in meshes:  # the row both hold
                y = rows[r][1]
                pa, va = on_line((r, c), 1, y)
                pb, vb = on_line((r + 1, c), 1, y)
                assert np.array_equal(pa, pb) and np.array_equal(va, vb)
                assert np.array_equal(images[r, c][-1], images[r + 1, c][0])
                checked += 1
    assert checked == (3 * 3 + 2 * 4) + (2 * 1 + 1 * 2)  # 3x4 tiles, then 2x2, then 1


def test_each_tile_decodes_alone_to_the_whole(dem, dem_set):
    ts = _open(dem_set)
    whole = ts.read()
    assert whole.dtype == np.float32
    assert np.abs(whole.astype(np.float64) - dem).max() <= 1.0
    rows, cols = ts.layout.grid(0)
    for r, (y0, y1) in enumerate(rows):
        for c, (x0, x1) in enumerate(cols):
            assert np.array_equal(ts.decode_tile(0, r, c), whole[y0:y1 + 1, x0:x1 + 1])


def test_pyramid_levels_are_every_second_sample_within_the_target(dem, dem_set):
    even = _open(_encode(dem, tile=32, max_error=1.0, coarsen=1))
    for ts, coarsen in ((_open(dem_set), 2), (even, 1)):
        errors = []
        for level in (1, 2):
            ys = tl.level_indices(dem.shape[0], level, 0, ts.shape(level)[0])
            xs = tl.level_indices(dem.shape[1], level, 0, ts.shape(level)[1])
            assert ys[-1] == dem.shape[0] - 1 and xs[-1] == dem.shape[1] - 1
            decoded = ts.read(level=level).astype(np.float64)
            errors.append(np.abs(decoded - dem[np.ix_(ys, xs)]).max())
            assert errors[-1] <= 1.0 * coarsen ** level
        assert len(ts.layout.grid(2)[0]) == len(ts.layout.grid(2)[1]) == 1
    assert max(errors) <= 1.0 and len(even.tile_bytes(2, 0, 0)) > len(
        _open(dem_set).tile_bytes(2, 0, 0))
    with pytest.raises(ValueError, match="coarsen"):
        _encode(dem, tile=32, max_error=1.0, coarsen=0.5)


def test_a_window_reads_only_the_tiles_it_touches(dem_set):
    ts = _open(dem_set)
    whole = ts.read()
    ts.tiles_read = 0
    part = ts.read((33, 60), (5, 31))  # inside tile (1, 0)
    assert ts.tiles_read == 1 and np.array_equal(part, whole[33:60, 5:31])
    ts.tiles_read = 0
    part = ts.read((30, 34), (60, 70))  # across rows 0-1, column 1-2 boundary at 64
    assert ts.tiles_read == 4 and np.array_equal(part, whole[30:34, 60:70])
    with pytest.raises(ValueError, match="not inside"):
        ts.read((0, 91), (0, 5))


def test_rmse_target_holds_over_the_whole():
    image = (np.add.outer(np.arange(70), np.arange(75)) % 37 * 6).astype(np.uint8)
    data = _encode(image, tile=24, rmse=3.0, levels=1)
    decoded = _open(data).read().astype(np.float64)
    assert np.sqrt(np.mean((decoded - image) ** 2)) <= 3.0


def test_colour_tiles_meet_psnr():
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:50, 0:60]
    image = np.stack([xx * 4, yy * 5, (xx + yy) * 2], axis=-1) + rng.integers(0, 6, (50, 60, 3))
    image = image.clip(0, 255).astype(np.uint8)
    ts = _open(_encode(image, tile=20, psnr=38, levels=1))
    decoded = ts.read().astype(np.float64)
    assert decoded.shape == (50, 60, 3)
    mse = np.mean((decoded - image) ** 2)
    assert 10 * np.log10(255 ** 2 / mse) >= 38


def test_psnr_on_a_type_of_no_fixed_peak_takes_the_rasters_range():
    dem = (_dem(40, 45) * 10).astype(np.int16)  # peak: the range, 1,338
    ts = _open(_encode(dem, tile=16, psnr=45, levels=1))
    err = ts.read().astype(np.float64) - dem
    peak = float(dem.max()) - float(dem.min())
    assert 10 * np.log10(peak ** 2 / np.mean(err ** 2)) >= 45
    assert np.sqrt(np.mean(err ** 2)) > 255 / 10 ** (45 / 20)  # not held to a peak of 255


def test_bad_options_and_files():
    dem = _dem(20, 20)
    with pytest.raises(ValueError, match="error target"):
        _encode(dem, tile=8)
    with pytest.raises(ValueError, match="tile must be"):
        _encode(dem, tile=0, max_error=1)
    with pytest.raises(ValueError, match="2 .."):
        _encode(dem[:1], tile=8, max_error=1)
    with pytest.raises(TypeError):
        tiles.encode_tiles(object(), io.BytesIO(), max_error=1)
    with pytest.raises(ValueError, match="cannot read"):
        tiles.encode_tiles("dem.png", io.BytesIO(), max_error=1)
    data = bytearray(_encode(dem, tile=8, max_error=1))
    with pytest.raises(TriFormatError, match="signature"):
        _open(b"\x89TRI" + bytes(data[4:]))
    with pytest.raises(TriFormatError, match="ends inside"):
        _open(bytes(data[:20]))
    huge = tl.Layout(2 ** 32 - 1, 2 ** 32 - 1, 1, 1, np.dtype(np.uint8), 2)
    with pytest.raises(ValueError, match="tiles: more than"):
        huge.validate()
    head = b"".join([tl.SIGNATURE, b"\x01", codec.format.pack_varint(2 ** 32 - 1) * 2,
                     b"\x01\x00\x02"])  # 2^32 samples a side in tiles of 2: refused
    with pytest.raises(TriFormatError, match="more than") as err:
        _open(head + bytes(64))
    assert err.value.rule == "header-range"
    broken = bytearray(data)
    broken[7] ^= 1  # a header byte: the header CRC no longer matches
    with pytest.raises(TriFormatError) as err:
        _open(bytes(broken))
    assert err.value.rule in ("header-crc", "header-range")
    with pytest.raises(TriFormatError, match="cut short"):
        _open(bytes(data[:-3]))
    with pytest.raises(TriFormatError, match="after the last tile") as err:
        _open(bytes(data) + b"\0")
    assert err.value.rule == "trailing-data"


def _swap_tile(data, k, tile):
    """``data`` with tile ``k`` replaced by the core file ``tile``, offsets rewritten."""
    lay, offsets = tl.parse_header(data)
    pieces = [data[a:b] for a, b in zip(offsets, offsets[1:])]
    pieces[k] = tile
    ends = np.cumsum([offsets[0]] + [len(p) for p in pieces]).tolist()
    return lay.pack_header(ends) + b"".join(pieces)


def test_a_tile_of_the_wrong_shape_is_named_with_its_channels(dem, dem_set):
    colour = codec.encode(np.repeat(dem[:33, :33, None], 3, axis=2), max_error=1.0)
    with pytest.raises(TriFormatError, match="3-channel float32 image; the tile set needs "
                                             "33x33 1-channel float32") as err:
        _open(_swap_tile(dem_set, 0, colour)).read()
    assert err.value.rule == "tile-shape"


def test_a_tile_swapped_for_one_of_other_values_breaks_a_seam(dem, dem_set):
    other = _encode(dem + 5, tile=32, max_error=1.0)
    _, offsets = tl.parse_header(other)
    swapped = _swap_tile(dem_set, 5, other[offsets[5]:offsets[6]])  # level 0, tile (1, 1)
    assert _open(swapped).read().shape == dem.shape  # valid tiles: read as they are...
    for check in (lambda ts: ts.verify(), lambda ts: ts.read(),
                  lambda ts: ts.read((30, 40), (60, 70))):  # a window across the tile
        with pytest.raises(TriFormatError, match=r"tile \(0, 1, [12]\)") as err:
            check(tiles.TileSet(io.BytesIO(swapped), verify=True))
        assert err.value.rule == "seam"
    ts = tiles.TileSet(io.BytesIO(dem_set), verify=True)
    ts.verify()  # ...and a sound set passes
    assert np.array_equal(ts.read(), _open(dem_set).read())


def test_a_failed_write_leaves_no_file(tmp_path):
    out = tmp_path / "x.tts"
    with pytest.raises(ValueError):
        tiles.encode_tiles(_dem(10, 10), out, tile=4)
    assert not out.exists() and not list(tmp_path.iterdir())


# ---- sources read by windows ------------------------------------------------------

def test_npy_tiff_and_zarr_sources_give_the_bytes_of_the_array(tmp_path, dem, dem_set):
    import tifffile
    import zarr
    np.save(tmp_path / "dem.npy", dem)
    tifffile.imwrite(tmp_path / "dem.tif", dem, tile=(32, 32))
    z = zarr.create_array(str(tmp_path / "dem.zarr"), shape=dem.shape, chunks=(40, 40),
                          dtype=dem.dtype)
    z[:] = dem
    for name in ("dem.npy", "dem.tif", "dem.zarr"):
        assert _encode(str(tmp_path / name), tile=32, max_error=1.0) == dem_set, name
    assert _encode(np.load(tmp_path / "dem.npy", mmap_mode="r"), tile=32,
                   max_error=1.0) == dem_set


def test_npy_windows_are_unmapped_after_reading(tmp_path):
    np.save(tmp_path / "a.npy", np.arange(64 * 64, dtype=np.uint16).reshape(64, 64))
    src = tiles.as_source(str(tmp_path / "a.npy"))
    window = src.read(1, (2, 5), (3, 9))
    assert window.flags.owndata and window.shape == (4, 7)
    assert window[0, 0] == 4 * 64 + 6


# ---- Dask ----------------------------------------------------------------------------

def test_dask_tiles_equal_the_serial_bytes(client, tmp_path, dem, dem_set):
    import dask.array as da
    assert _encode(dem, tile=32, max_error=1.0, scheduler=client) == dem_set
    np.save(tmp_path / "dem.npy", dem)
    assert _encode(str(tmp_path / "dem.npy"), tile=32, max_error=1.0,
                   scheduler=client) == dem_set
    lazy = da.from_array(dem, chunks=(45, 50))
    assert _encode(lazy, tile=32, max_error=1.0, scheduler=client) == dem_set
    # by scheduler address too
    out = tmp_path / "dem.tts"
    tiles.encode_tiles(lazy, out, tile=32, max_error=1.0,
                       scheduler=client.scheduler.address)
    assert out.read_bytes() == dem_set


def test_dask_batch_of_files_equals_serial(client, tmp_path):
    from PIL import Image
    names = []
    for i in range(3):
        img = (np.add.outer(np.arange(40), np.arange(48) * (i + 1)) % 251).astype(np.uint8)
        names.append(str(tmp_path / f"im{i}.png"))
        Image.fromarray(img).save(names[-1])
    serial = tiles.encode_files(names, tmp_path / "serial", psnr=30, effort=0)
    from codec.tiles import batch  # the batch API's own module, re-exported by codec.tiles
    parallel = batch.encode_files(names, tmp_path / "dask", codec.EncodeOptions(psnr=30, effort=0),
                                  scheduler=client)
    assert [os.path.basename(p) for p in parallel] == ["im0.tri", "im1.tri", "im2.tri"]
    assert tiles.encode_files is batch.encode_files
    for a, b in zip(serial, parallel):
        assert open(a, "rb").read() == open(b, "rb").read()
        assert codec.decode(open(b, "rb").read()).shape == (40, 48)


# ---- voids -------------------------------------------------------------------------------

def test_voids_across_tile_borders_come_back_as_they_were(tmp_path, dem):
    grid = dem.copy()
    yy, xx = np.mgrid[0:grid.shape[0], 0:grid.shape[1]]
    holes = ((yy - 32) ** 2 + (xx - 30) ** 2 < 50) | ((yy - 60) ** 2 + (xx - 64) ** 2 < 30)
    holes |= xx + yy < 8  # a corner of the raster
    holes[64, 90:] = True  # along a shared row
    grid[holes] = np.nan
    ts = _open(_encode(grid, tile=32, max_error=1.0))
    ts.verify()  # shared borders filled alike: no seam
    whole = ts.read()
    assert np.array_equal(np.isnan(whole), holes)
    assert np.abs(whole[~holes].astype(np.float64) - dem[~holes]).max() <= 1.0
    ys, xs = (tl.level_indices(n, 1, 0, m) for n, m in zip(dem.shape, ts.shape(1)))
    assert np.array_equal(np.isnan(ts.read(level=1)), holes[np.ix_(ys, xs)])
    # a GeoTIFF's nodata, in 16-bit heights
    import tifffile
    heights = (dem - dem.min()).astype(np.uint16)
    heights[holes] = 65535
    metadata.write_geotiff(tmp_path / "h.tif", heights, nodata=65535)
    ts = _open(_encode(str(tmp_path / "h.tif"), tile=32, max_error=2))
    assert np.array_equal(ts.read() == 65535, holes)
    assert np.abs(ts.read()[~holes].astype(int) - heights[~holes]).max() <= 2
    assert tifffile.imread(tmp_path / "h.tif").dtype == np.uint16


# ---- georeferencing ---------------------------------------------------------------------

def test_a_geotiff_source_gives_its_georeferencing_to_the_tile_set(tmp_path, dem):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", width=dem.shape[1], height=dem.shape[0],
                       count=1, dtype="float32", crs="EPSG:32614",
                       transform=Affine(30, 0, 600000, 0, -30, 3680000)) as dst:
        dst.write(dem, 1)
    data = _encode(str(path), tile=32, max_error=1.0)
    ts = _open(data)
    with rasterio.open(path) as src:  # GDAL's reading of the source
        assert ts.georef.transform == tuple(src.transform)[:6]
        assert ts.georef.epsg == src.crs.to_epsg() == 32614
    assert ts.georef.model == metadata.MODEL_PROJECTED
    assert np.array_equal(ts.read(), _open(_encode(dem, tile=32, max_error=1.0)).read())
    # an array takes georef=; the header grows by the geor payload and its length only
    plain = _encode(dem, tile=32, max_error=1.0)
    placed = _encode(dem, tile=32, max_error=1.0, georef=ts.georef)
    assert _open(placed).georef == ts.georef and _open(plain).georef is None
    assert len(placed) - len(plain) == 1 + len(metadata.georef_chunk(ts.georef)[1])


def test_a_malformed_georef_is_ignored_and_the_samples_read(dem):
    lay = tl.Layout(20, 20, 32, 1, np.dtype(np.float32), 1)
    good = _encode(dem[:20, :20], tile=32, max_error=1.0)
    _, offsets = tl.parse_header(good)
    tile = good[offsets[0]:]
    head = b"".join([tl.SIGNATURE, b"\x01", b"\x14\x14\x20", bytes([0x0C | 0x20]), b"\x01",
                     b"\x05", b"short"])  # float32, has_georef, 5 bytes of it
    offsets = [len(head) + 16 + 4, len(head) + 16 + 4 + len(tile)]
    body = head + b"".join(struct.pack(">Q", o) for o in offsets)
    data = body + struct.pack(">I", codec.format.crc32(body)) + tile
    with pytest.warns(metadata.MetadataWarning, match="georeferencing ignored"):
        ts = _open(data)
    assert ts.georef is None and ts.layout == lay
    assert np.array_equal(ts.read(), _open(good).read())


# ---- conformance files -----------------------------------------------------------------

def test_conformance_files():
    with open(os.path.join(DATA, "md5.json")) as f:
        expected = json.load(f)
    assert expected
    for name, levels in expected.items():
        with tiles.TileSet(os.path.join(DATA, name)) as ts:
            assert ts.layout.levels == len(levels)
            for level, md5 in enumerate(levels):
                image = ts.read(level=level)
                assert hashlib.md5(image.astype(image.dtype.newbyteorder("<")).tobytes()
                                   ).hexdigest() == md5, (name, level)
    with tiles.TileSet(os.path.join(DATA, "dem-georef-utm.tts")) as ts:
        assert ts.georef.epsg == 32614 and ts.georef.transform[:3] == (30.0, 0.0, 600000.0)


def test_must_reject_files():
    with open(os.path.join(DATA, "invalid", "rules.txt")) as f:
        rules = dict(line.split() for line in f)
    assert len(rules) >= 10
    for name, rule in rules.items():
        with pytest.raises(TriFormatError) as err:
            with tiles.TileSet(os.path.join(DATA, "invalid", name), verify=True) as ts:
                ts.verify()
        assert err.value.rule == rule, name
