"""Metadata chunks: layouts, round trips through .tri files, GeoTIFF in and out."""
import io
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageCms

import codec
from codec import metadata
from codec.format import read_header
from codec.metadata import (MODEL_GEOGRAPHIC, MODEL_PROJECTED, Georef, MetadataWarning,
                            Metadata, georef_chunk, icc_chunk, metadata_of,
                            orientation_chunk, read_metadata)

DEM = np.load(Path(__file__).parent / "data" / "jacksboro-dem-48.npy")
UTM = Georef((30.0, 0.0, 600000.0, 0.0, -30.0, 3680000.0), epsg=32614, model=MODEL_PROJECTED)
PROFILE = ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()


def _tiny():
    return np.add.outer(np.arange(8), np.arange(8)).astype(np.uint8)


def test_payload_layouts_byte_by_byte():
    assert orientation_chunk(6) == (b"ornt", b"\x06")
    kind, payload = icc_chunk(PROFILE)
    assert kind == b"iccp" and payload[0] == 0 and zlib.decompress(payload[1:]) == PROFILE
    kind, payload = georef_chunk(UTM)
    assert kind == b"geor" and len(payload) == 48 + 2 + 4
    assert struct.unpack(">6dBBI", payload) == (*UTM.transform, MODEL_PROJECTED, 1, 32614)
    wkt = 'GEOGCRS["WGS 84 (my copy)",DATUM["World Geodetic System 1984"]]'
    _, payload = georef_chunk(Georef((1, 0, 0, 0, -1, 0), wkt=wkt, model=MODEL_GEOGRAPHIC))
    assert payload[48:50] == bytes([MODEL_GEOGRAPHIC, 2]) and payload[50:] == wkt.encode()
    _, payload = georef_chunk(Georef((1, 0, 0, 0, -1, 0)))
    assert payload[48:] == b"\x00\x00"


@pytest.mark.parametrize("georef", [
    UTM,
    Georef((0.001, 0.0, -98.2, 0.0, -0.001, 33.3), epsg=4326, model=MODEL_GEOGRAPHIC),
    Georef((2.0, 0.5, 10.0, 0.5, -2.0, 20.0), wkt="LOCAL_CS[\"site grid\"]"),
    Georef((1.0, 0.0, 0.0, 0.0, 1.0, 0.0)),
])
def test_round_trip_through_a_tri_file(georef):
    chunks = [icc_chunk(PROFILE), orientation_chunk(8), georef_chunk(georef)]
    data = codec.encode(DEM, max_error=5, chunks=chunks)
    assert read_header(data).chunks == chunks
    assert metadata_of(data) == Metadata(PROFILE, 8, georef)
    assert np.abs(codec.decode(data) - DEM).max() <= 5  # the pixels do not notice


def test_malformed_and_unknown_chunks_are_skipped_not_fatal():
    bomb = b"\x00" + zlib.compress(bytes(metadata.MAX_ICC + 10))
    cases = [
        (b"ornt", b"\x09"), (b"ornt", b""), (b"iccp", b"\x01" + PROFILE),
        (b"iccp", b"\x00not deflate"), (b"iccp", bomb),
        (b"iccp", b"\x00" + zlib.compress(bytes(200))),  # inflates, but no 'acsp'
        (b"geor", bytes(20)), (b"geor", struct.pack(">6dBB", 1, 0, 0, 0, 0, 0, 0, 0)),
        (b"geor", struct.pack(">6dBBI", 1, 0, 0, 0, -1, 0, 1, 1, 7) + b"x"),
        (b"geor", struct.pack(">6dBB", 1, 0, 0, 0, -1, 0, 0, 2) + b"\xff\xfe"),
        (b"geor", struct.pack(">6dBB", 1, 0, 0, 0, -1, 0, 0, 9)),
        (b"geor", struct.pack(">6dBB", 1, 0, 0, 0, -1, 0, 0, 2) + b'LOCAL_CS["x"]\0'),
        (b"geor", struct.pack(">6dBB", 1, 0, 0, 0, -1, 0, 0, 2) + b'LOCAL_CS\0["x"]'),
    ]
    for chunk in cases:
        data = codec.encode(_tiny(), points=4, chunks=[chunk, (b"zzzz", b"anything")])
        with pytest.warns(MetadataWarning):
            assert metadata_of(data) == Metadata()
        assert codec.decode(data).shape == (8, 8)
    with pytest.warns(MetadataWarning, match="second"):
        found = read_metadata([orientation_chunk(3), orientation_chunk(4)])
    assert found.orientation == 3


def test_bad_values_are_refused_when_building():
    with pytest.raises(ValueError, match="1..8"):
        orientation_chunk(0)
    with pytest.raises(ValueError, match="acsp"):
        icc_chunk(b"not a profile" * 20)
    with pytest.raises(ValueError, match="singular"):
        Georef((0, 0, 1, 0, 0, 1))
    with pytest.raises(ValueError, match="6 finite"):
        Georef((1, 0, float("nan"), 0, -1, 0))
    with pytest.raises(ValueError, match="NUL"):
        Georef((1, 0, 0, 0, -1, 0), wkt='LOCAL_CS["x"]\0')
    with pytest.raises(ValueError, match="not both"):
        Georef((1, 0, 0, 0, -1, 0), epsg=4326, wkt="GEOGCRS[]")


def test_chunks_from_a_pillow_image():
    im = Image.fromarray(_tiny())
    assert metadata.chunks_from_image(im) == []
    im.info["icc_profile"] = PROFILE
    im.getexif()[metadata.EXIF_ORIENTATION] = 3
    assert metadata.chunks_from_image(im) == [icc_chunk(PROFILE), orientation_chunk(3)]


def test_geotiff_in_and_out(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    path = tmp_path / "dem.tif"
    metadata.write_geotiff(path, DEM, UTM)
    with rasterio.open(path) as src:  # GDAL, an independent GeoTIFF reader
        assert tuple(src.transform)[:6] == UTM.transform
        assert src.crs.to_epsg() == 32614
        np.testing.assert_array_equal(src.read(1), DEM)
    for source in (path, io.BytesIO(path.read_bytes())):
        array, chunks = metadata.read_geotiff(source)
        np.testing.assert_array_equal(array, DEM)
        assert chunks == [georef_chunk(UTM)]
    # a rotated grid is written as a matrix, and a geographic CRS in its own key
    turned = Georef((0.001, 0.0002, -98.2, 0.0002, -0.001, 33.3), epsg=4326,
                    model=MODEL_GEOGRAPHIC)
    metadata.write_geotiff(path, DEM, turned)
    with rasterio.open(path) as src:
        np.testing.assert_allclose(tuple(src.transform)[:6], turned.transform, rtol=1e-12)
        assert src.crs.to_epsg() == 4326
    assert metadata.georef_from_geotiff(path) == turned


def test_geotiff_written_by_gdal_pixel_is_point(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine
    path = tmp_path / "point.tif"
    with rasterio.open(path, "w", driver="GTiff", width=48, height=48, count=1,
                       dtype="float32", crs="EPSG:32614",
                       transform=Affine(30, 0, 600000, 0, -30, 3680000)) as dst:
        dst.write(DEM, 1)
        dst.update_tags(AREA_OR_POINT="Point")
    georef = metadata.georef_from_geotiff(path)
    with rasterio.open(path) as src:
        # GDAL reports the corner transform whatever the raster type
        np.testing.assert_allclose(georef.transform, tuple(src.transform)[:6])
    assert georef.epsg == 32614 and georef.model == MODEL_PROJECTED
    plain = tmp_path / "plain.tif"
    Image.fromarray(DEM).save(plain)
    assert metadata.georef_from_geotiff(plain) is None


@pytest.mark.parametrize("dtype, nodata", [("float32", -9999.0), ("float32", float("nan")),
                                           ("int16", -32768), ("float32", -3.4028234663852886e38)])
def test_geotiff_nodata_round_trip(tmp_path, dtype, nodata):
    """A GDAL-written GeoTIFF with nodata, encoded and decoded to a GeoTIFF: the same tag
    text, the same void pixels, every valid pixel within the bound."""
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine
    dem = DEM.astype(dtype)
    yy, xx = np.mgrid[0:48, 0:48]
    holes = ((yy - 20) ** 2 + (xx - 15) ** 2 < 40) | (xx + yy > 88)
    dem[holes] = nodata
    src_path, out_path = tmp_path / "dem.tif", tmp_path / "out.tif"
    with rasterio.open(src_path, "w", driver="GTiff", width=48, height=48, count=1,
                       dtype=dtype, crs="EPSG:32614", nodata=nodata,
                       transform=Affine(30, 0, 600000, 0, -30, 3680000)) as dst:
        dst.write(dem, 1)
    array, chunks = metadata.read_geotiff(src_path)
    data = codec.encode(array, max_error=2, chunks=chunks)
    meta = metadata_of(data)
    assert meta.georef == UTM and (meta.nodata == nodata or np.isnan(nodata))
    metadata.write_geotiff(out_path, codec.decode(data), meta.georef, nodata=meta.nodata)
    import tifffile
    with tifffile.TiffFile(src_path) as a, tifffile.TiffFile(out_path) as b:
        assert a.pages.first.tags[42113].value == b.pages.first.tags[42113].value
    with rasterio.open(src_path) as a, rasterio.open(out_path) as b:
        assert b.crs.to_epsg() == 32614 and tuple(b.transform) == tuple(a.transform)
        assert (b.nodata == a.nodata) or (np.isnan(a.nodata) and np.isnan(b.nodata))
        before, after = a.read(1, masked=True), b.read(1, masked=True)
        assert np.array_equal(np.ma.getmaskarray(before), holes)
        assert np.array_equal(np.ma.getmaskarray(after), holes)
        assert np.abs(after.compressed().astype(float) - DEM[~holes].astype(dtype)).max() <= 2


def test_a_nodata_value_no_sample_has_makes_no_void(tmp_path):
    metadata.write_geotiff(tmp_path / "a.tif", DEM.astype(np.uint16), UTM, nodata=-1)
    array, chunks = metadata.read_geotiff(tmp_path / "a.tif")
    assert chunks == [georef_chunk(UTM)]  # -1 is no uint16: no void, as GDAL reads it
    metadata.write_geotiff(tmp_path / "b.tif", DEM, nodata=float(DEM[0, 0]))
    array, chunks = metadata.read_geotiff(tmp_path / "b.tif")  # no georef, one void
    assert [kind for kind, _ in chunks] == [b"VOID"]
    assert metadata.nodata_text(-9999.0) == "-9999" and metadata.nodata_text(np.nan) == "nan"
