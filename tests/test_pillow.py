"""The Pillow plugin, through Pillow's own API (and imageio's)."""
import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageCms, ImageFile, ImageOps

import codec
import codec.pillow  # noqa: F401  (registers the plugin)
from codec.format import read_header

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def astronaut():
    return np.asarray(Image.open(DATA / "astronaut-rgb-64.png").convert("RGB"))


@pytest.fixture(scope="module")
def rgb_file(astronaut):
    return codec.encode(astronaut, density=0.05, effort=0)


class _CountingReader(io.BytesIO):
    """A file that remembers how far it has been read."""
    furthest = 0

    def read(self, n=-1):
        out = super().read(n)
        self.furthest = max(self.furthest, self.tell())
        return out


def test_open_reads_only_the_header_then_load_decodes(rgb_file):
    fp = _CountingReader(rgb_file)
    with Image.open(fp) as im:
        assert (im.format, im.mode, im.size) == ("TRI", "RGB", (64, 64))
        assert fp.furthest < len(rgb_file) // 4  # the header, not the vertices
        im.load()
        np.testing.assert_array_equal(np.asarray(im), codec.decode(rgb_file))


def test_open_from_a_path_and_imageio(tmp_path, rgb_file):
    import imageio.v3 as iio
    path = tmp_path / "x.tri"
    path.write_bytes(rgb_file)
    with Image.open(path) as im:
        assert im.get_format_mimetype() == "image/x-tri"
        np.testing.assert_array_equal(np.asarray(im), codec.decode(rgb_file))
    np.testing.assert_array_equal(iio.imread(path), codec.decode(rgb_file))


def test_save_takes_the_encoder_options(tmp_path, astronaut):
    path = tmp_path / "x.tri"
    Image.fromarray(astronaut).save(path, psnr=25, effort=0)
    decoded = codec.decode(path.read_bytes())
    mse = np.mean((decoded.astype(float) - astronaut) ** 2)
    assert 10 * np.log10(255 ** 2 / mse) >= 25
    Image.fromarray(astronaut).save(path, points=200, levels=1, effort=0)
    header = read_header(path.read_bytes())
    assert header.n_points == 200 and len(header.level_points) == 2


@pytest.mark.parametrize("mode, array", [
    ("L", np.add.outer(np.arange(40), np.arange(30)).astype(np.uint8)),
    ("I;16", (np.add.outer(np.arange(40), np.arange(30)) * 1000).astype(np.uint16)),
    ("I", (np.add.outer(np.arange(40), np.arange(30)) * 100 - 3000).astype(np.int16)),
    ("F", np.load(DATA / "jacksboro-dem-48.npy").astype(np.float32)),
])
def test_modes_round_trip_within_the_bound(tmp_path, mode, array):
    path = tmp_path / "x.tri"
    source = Image.fromarray(array.astype(np.int32) if mode == "I" else array)
    assert source.mode == mode
    source.save(path, max_error=2)
    with Image.open(path) as im:
        assert im.mode == mode
        back = np.asarray(im)
    assert back.shape == array.shape
    assert np.abs(back.astype(np.float64) - array).max() <= 2
    assert read_header(path.read_bytes()).dtype == array.dtype


def test_draft_and_reduce_decode_a_coarser_level(astronaut):
    data = codec.encode(astronaut, density=0.2, effort=0)
    levels = read_header(data).levels
    assert len(levels) >= 3
    with Image.open(io.BytesIO(data)) as im:
        mode, box = im.draft(None, (16, 16))
        assert (mode, box) == ("RGB", (0, 0, 64, 64))
        coarse = im.tri_level
        assert 0 < coarse < len(levels) - 1
        np.testing.assert_array_equal(np.asarray(im), codec.decode(data, level=coarse))
    with Image.open(io.BytesIO(data)) as im:
        small = im.reduce(4)
        assert small.size == (16, 16) and im.tri_level == coarse
        expected = Image.fromarray(codec.decode(data, level=coarse)).reduce(4)
        np.testing.assert_array_equal(np.asarray(small), np.asarray(expected))
    with Image.open(io.BytesIO(data)) as im:
        im.draft(None, (64, 64))
        assert im.tri_level == len(levels) - 1
    with Image.open(io.BytesIO(data)) as im:
        im.thumbnail((16, 16))  # drafts at twice the size (Pillow's reducing_gap)
        assert im.size == (16, 16)
        assert im.tri_level == codec.pillow.level_for(read_header(data), (32, 32))


def test_icc_profile_and_orientation_survive(tmp_path, astronaut):
    profile = ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()
    source = Image.fromarray(astronaut[:, :40])  # 40 wide, 64 high
    exif = Image.Exif()
    exif[0x0112] = 6  # stored rotated: turn 90 degrees clockwise to display
    path = tmp_path / "x.tri"
    source.save(path, icc_profile=profile, exif=exif, points=100, effort=0)
    with Image.open(path) as im:
        assert im.info["icc_profile"] == profile
        assert im.getexif()[0x0112] == 6
        assert ImageOps.exif_transpose(im).size == (64, 40)
        # saving the opened image again keeps both without being told
        im.save(tmp_path / "y.tri", points=100, effort=0)
    with Image.open(tmp_path / "y.tri") as again:
        assert again.info["icc_profile"] == profile and again.getexif()[0x0112] == 6


def test_not_a_tri_file_and_a_truncated_one(tmp_path, rgb_file):
    with pytest.raises(Image.UnidentifiedImageError):
        Image.open(io.BytesIO(b"\x89PNG\r\n\x1a\n" + bytes(100)))
    with Image.open(io.BytesIO(rgb_file[:-20])) as im:
        assert im.size == (64, 64)
        with pytest.raises(OSError, match="truncated"):
            im.load()
    ImageFile.LOAD_TRUNCATED_IMAGES = True
    try:
        with pytest.warns(codec.TruncatedFileWarning):
            with Image.open(io.BytesIO(rgb_file[:-20])) as im:
                im.load()
        assert im.size == (64, 64)
    finally:
        ImageFile.LOAD_TRUNCATED_IMAGES = False


def test_unsupported_layouts_are_clear_errors(tmp_path):
    data = codec.encode(np.zeros((8, 8, 3), np.uint16), points=4)
    with pytest.raises(Image.UnidentifiedImageError, match="no Pillow mode"):
        Image.open(io.BytesIO(data))
    with pytest.raises(ValueError, match="cannot write mode"):
        Image.new("CMYK", (8, 8)).save(tmp_path / "x.tri")
    with pytest.raises(ValueError, match="fit neither"):
        Image.fromarray(np.full((8, 8), 70000, np.int32)).save(tmp_path / "x.tri")


def _broken_files(rgb_file):
    """(name, bytes, raised by open, raised by load) for the ways a .tri can be bad."""
    flipped = bytearray(rgb_file)
    flipped[len(rgb_file) // 2] ^= 0x55
    return [
        ("header cut short", rgb_file[:6], Image.UnidentifiedImageError, None),
        ("header CRC", rgb_file[:5] + bytes([rgb_file[5] ^ 1]) + rgb_file[6:],
         Image.UnidentifiedImageError, None),
        ("no Pillow mode", codec.encode(np.zeros((8, 8, 3), np.uint16), points=4),
         Image.UnidentifiedImageError, None),
        ("stream damaged", bytes(flipped), None, OSError),
    ]


def test_broken_files_raise_what_pillow_callers_catch(rgb_file):
    for name, data, on_open, on_load in _broken_files(rgb_file):
        if on_open is not None:
            with pytest.raises(on_open) as info:
                Image.open(io.BytesIO(data))
            assert type(info.value) is on_open, name  # not TriFormatError or ValueError
            continue
        with Image.open(io.BytesIO(data)) as im:
            with pytest.raises(on_load) as info:
                im.load()
            assert not isinstance(info.value, ValueError), name
            assert "broken .tri" in str(info.value), name


def test_quality_gives_larger_better_files_and_unknown_options_are_refused(tmp_path,
                                                                           astronaut):
    source = Image.fromarray(astronaut)
    sizes, errors = [], []
    for quality in (30, 80):
        path = tmp_path / f"q{quality}.tri"
        source.save(path, quality=quality, effort=0)
        decoded = codec.decode(path.read_bytes())
        sizes.append(path.stat().st_size)
        errors.append(np.mean((decoded.astype(float) - astronaut) ** 2))
    assert sizes[1] > sizes[0] and errors[1] < errors[0]
    assert 10 * np.log10(255 ** 2 / errors[1]) >= codec.options.quality_psnr(80)
    for bad in ({"qualty": 80}, {"optimize": True}):
        with pytest.raises(ValueError, match="unknown .tri save option"):
            source.save(tmp_path / "x.tri", **bad)
    with pytest.raises(ValueError, match="quality"):
        source.save(tmp_path / "x.tri", quality=101)
