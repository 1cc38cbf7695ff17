"""The numcodecs / zarr codec, through numcodecs' registry and real zarr arrays."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

zarr = pytest.importorskip("zarr")
numcodecs = pytest.importorskip("numcodecs")

import codec  # noqa: E402
from codec.format import read_header  # noqa: E402
from codec.zarr_codec import Tri, TriZarr3  # noqa: E402

DEM = np.load(Path(__file__).parent / "data" / "jacksboro-dem-48.npy")

pytestmark = pytest.mark.filterwarnings("ignore:Numcodecs codecs are not in the Zarr")


def test_registered_through_the_numcodecs_entry_point():
    found = numcodecs.get_codec({"id": "tri", "max_error": 5})
    assert type(found).__name__ == "Tri" and found.max_error == 5
    assert found.get_config() == {"id": "tri", "max_error": 5, "effort": 3}
    data = found.encode(DEM)
    assert np.abs(found.decode(data) - DEM).max() <= 5
    out = np.empty_like(DEM)
    found.decode(data, out=out)
    np.testing.assert_array_equal(out, codec.decode(data))


@pytest.mark.parametrize("chunks", [(48, 48), (24, 24), (20, 32)])
def test_zarr3_array_of_the_dem_within_max_error(tmp_path, chunks):
    path = tmp_path / "dem.zarr"
    z = zarr.create_array(str(path), shape=DEM.shape, chunks=chunks, dtype=DEM.dtype,
                          serializer=TriZarr3(max_error=5), compressors=None)
    z[:] = DEM
    meta = json.loads((path / "zarr.json").read_text())
    assert meta["codecs"] == [{"name": "numcodecs.tri", "configuration": {"max_error": 5}}]
    # opened again from the store: the codec is found by its name alone
    back = zarr.open_array(str(path), mode="r")[:]
    assert back.dtype == DEM.dtype and back.shape == DEM.shape
    assert np.abs(back.astype(np.float64) - DEM).max() <= 5
    assert not np.array_equal(back, DEM)  # lossy: the bound is what holds


def test_zarr2_array_takes_the_numcodecs_codec_as_compressor(tmp_path):
    path = str(tmp_path / "dem2.zarr")
    z = zarr.create_array(path, shape=DEM.shape, chunks=(24, 24), dtype=DEM.dtype,
                          compressors=Tri(max_error=2), zarr_format=2)
    z[:] = DEM
    back = zarr.open_array(path, mode="r")[:]
    assert np.abs(back.astype(np.float64) - DEM).max() <= 2


def test_stack_of_images_with_psnr_and_points(tmp_path):
    rng = np.random.default_rng(1)
    images = rng.integers(0, 256, (3, 32, 32), dtype=np.uint8)
    for config, check in (({"psnr": 30}, "psnr"), ({"points": 50}, "points")):
        path = str(tmp_path / f"{check}.zarr")
        z = zarr.create_array(path, shape=images.shape, chunks=(1, 32, 32), dtype="uint8",
                              serializer=TriZarr3(effort=0, **config), compressors=None)
        z[:] = images
        back = zarr.open_array(path, mode="r")[:]
        if check == "psnr":
            mse = np.mean((back.astype(float) - images) ** 2, axis=(1, 2))
            assert (10 * np.log10(255 ** 2 / mse) >= 30).all()
        else:  # each stored chunk is a .tri file of 50 points
            for k in range(3):
                chunk = (tmp_path / f"{check}.zarr" / "c" / str(k) / "0" / "0").read_bytes()
                assert read_header(chunk).n_points == 50
                np.testing.assert_array_equal(back[k], codec.decode(chunk))


def test_a_chunk_of_several_images_is_a_clear_error(tmp_path):
    z = zarr.create_array(str(tmp_path / "bad.zarr"), shape=(2, 8, 8), chunks=(2, 8, 8),
                          dtype="uint8", serializer=TriZarr3(), compressors=None)
    with pytest.raises(ValueError, match="chunk the leading axes by 1"):
        z[:] = np.ones((2, 8, 8), np.uint8)  # not the fill value: zarr skips those
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="one .h, w. or .h, w, channels <= 4. image"):
            Tri().encode(np.zeros((2, 8, 8), np.uint8))
