from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import codec
from codec import cli, cli_output

DATA = Path(__file__).parent / "data"


@pytest.fixture
def runner():
    return CliRunner()


def test_encode_decode_info_round_trip(runner, tmp_path):
    src = DATA / "moon-64.png"
    tri = tmp_path / "moon.tri"
    out = tmp_path / "moon.png"
    result = runner.invoke(cli.encode, [str(src), "-o", str(tri), "--points", "150"])
    assert result.exit_code == 0, result.output
    assert codec.read_info(tri.read_bytes())["points"] == 150
    result = runner.invoke(cli.decode, [str(tri), "-o", str(out)])
    assert result.exit_code == 0, result.output
    np.testing.assert_array_equal(np.asarray(Image.open(out)), codec.decode(tri.read_bytes()))
    result = runner.invoke(cli.info, [str(tri), "--compare", str(src)])
    assert result.exit_code == 0 and "PSNR" in result.output and "level" in result.output


@pytest.mark.parametrize("rule", [["--density", "0.05"], ["--rmse", "4"], ["--psnr", "35"],
                                  ["--max-error", "12"], ["--bytes", "600"],
                                  ["--bytes", "600", "--effort", "0"]])
def test_every_stop_rule_from_the_command_line(runner, tmp_path, rule):
    src = DATA / "moon-64.png"
    tri = tmp_path / "m.tri"
    result = runner.invoke(cli.encode, [str(src), "-o", str(tri), "--quiet", *rule])
    assert result.exit_code == 0, result.output
    original = np.asarray(Image.open(src)).astype(float)
    err = codec.decode(tri.read_bytes()).astype(float) - original
    value = float(rule[1])
    if rule[0] == "--rmse":
        assert np.sqrt(np.mean(err ** 2)) <= value
    elif rule[0] == "--psnr":
        assert 10 * np.log10(255 ** 2 / np.mean(err ** 2)) >= value
    elif rule[0] == "--max-error":
        assert np.abs(err).max() <= value
    elif rule[0] == "--bytes":
        assert tri.stat().st_size <= value
    else:
        assert codec.read_info(tri.read_bytes())["points"] == round(0.05 * 64 * 64)


def test_sixteen_bit_png_and_npy_outputs(runner, tmp_path):
    y, x = np.mgrid[0:20, 0:24]
    img = (x * 2500 + y * 30).astype(np.uint16)
    src = tmp_path / "ramp16.png"
    Image.fromarray(img).save(src)
    tri = tmp_path / "r.tri"
    assert runner.invoke(cli.encode, [str(src), "-o", str(tri), "--quiet"]).exit_code == 0
    out = tmp_path / "r.png"
    assert runner.invoke(cli.decode, [str(tri), "-o", str(out)]).exit_code == 0
    back = np.asarray(Image.open(out))
    assert back.dtype in (np.uint16, np.int32) and back.shape == img.shape
    np.testing.assert_array_equal(back.astype(np.uint16), codec.decode(tri.read_bytes()))
    npy = tmp_path / "r.npy"
    assert runner.invoke(cli.decode, [str(tri), "-o", str(npy)]).exit_code == 0
    assert np.load(npy).dtype == np.uint16


def test_elevation_grid_from_npy(runner, tmp_path):
    tri = tmp_path / "dem.tri"
    result = runner.invoke(cli.encode, [str(DATA / "jacksboro-dem-48.npy"), "-o", str(tri),
                                        "--max-error", "5", "--quiet"])
    assert result.exit_code == 0, result.output
    out = tmp_path / "dem.npy"
    assert runner.invoke(cli.decode, [str(tri), "-o", str(out)]).exit_code == 0
    dem = np.load(DATA / "jacksboro-dem-48.npy")
    assert np.abs(np.load(out) - dem).max() <= 5
    tif = tmp_path / "dem.tif"
    assert runner.invoke(cli.decode, [str(tri), "-o", str(tif)]).exit_code == 0
    np.testing.assert_array_equal(np.asarray(Image.open(tif)), np.load(out))


def test_stdin_and_stdout(runner):
    src = (DATA / "moon-64.png").read_bytes()
    result = runner.invoke(cli.encode, ["-", "-o", "-", "--points", "40", "--quiet"], input=src)
    assert result.exit_code == 0
    tri = result.stdout_bytes
    assert codec.read_info(tri)["points"] == 40
    result = runner.invoke(cli.decode, ["-", "-o", "-", "--format", "npy"], input=tri)
    assert result.exit_code == 0
    import io
    np.testing.assert_array_equal(np.load(io.BytesIO(result.stdout_bytes)), codec.decode(tri))


def test_level_max_bytes_and_every_level(runner, tmp_path):
    data = codec.encode(np.asarray(Image.open(DATA / "moon-64.png")), points=300)
    tri = tmp_path / "m.tri"
    tri.write_bytes(data)
    out = tmp_path / "l2.npy"
    assert runner.invoke(cli.decode, [str(tri), "-o", str(out), "--level", "2"]).exit_code == 0
    np.testing.assert_array_equal(np.load(out), codec.decode(data, level=2))
    half = tmp_path / "half.npy"
    result = runner.invoke(cli.decode, [str(tri), "-o", str(half), "--max-bytes",
                                        str(len(data) // 2)])
    assert result.exit_code == 0 and result.output == ""  # the prefix asked for: no warning
    with pytest.warns(codec.TruncatedFileWarning):
        np.testing.assert_array_equal(np.load(half), codec.decode(data[:len(data) // 2]))
    cut = tmp_path / "cut.tri"
    cut.write_bytes(data[:len(data) // 2])
    result = runner.invoke(cli.decode, [str(cut), "-o", str(half)])
    assert result.exit_code == 0 and result.output.startswith("warning: truncated")
    result = runner.invoke(cli.decode, [str(tri), "-o", str(half), "--max-bytes",
                                        str(len(data) // 2), "--strict"])
    assert result.exit_code == 1
    folder = tmp_path / "levels"
    result = runner.invoke(cli.decode, [str(tri), "--every-level", str(folder)])
    assert result.exit_code == 0, result.output
    n_levels = len(codec.read_info(data)["levels"])
    assert len(list(folder.glob("level-*.png"))) == n_levels


def test_several_inputs_into_a_folder_with_processes(runner, tmp_path):
    srcs = []
    for k in range(3):
        p = tmp_path / f"img{k}.png"
        Image.fromarray(np.full((16, 16), 40 * k, np.uint8)).save(p)
        srcs.append(str(p))
    outdir = tmp_path / "out"
    outdir.mkdir()
    result = runner.invoke(cli.encode, [*srcs, "-o", str(outdir), "-j", "2", "--quiet"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in outdir.iterdir()) == ["img0.tri", "img1.tri", "img2.tri"]


def test_errors_are_one_line_and_leave_no_partial_file(runner, tmp_path):
    bad = tmp_path / "bad.tri"
    bad.write_bytes(b"not a tri file at all")
    out = tmp_path / "out.png"
    result = runner.invoke(cli.decode, [str(bad), "-o", str(out)])
    assert result.exit_code == 1
    assert result.output.strip().startswith("error:") and "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]
    result = runner.invoke(cli.encode, [str(tmp_path / "missing.png"), "-o", str(out)])
    assert result.exit_code == 1 and result.output.startswith("error:")
    rgba = tmp_path / "a.png"
    arr = np.zeros((8, 8, 4), np.uint8)
    arr[..., 3] = 128
    Image.fromarray(arr, mode="RGBA").save(rgba)
    result = runner.invoke(cli.encode, [str(rgba), "-o", str(tmp_path / "a.tri")])
    assert result.exit_code == 1 and "transparency" in result.output
    assert not (tmp_path / "a.tri").exists()


def test_opaque_rgba_and_palette_are_converted(runner, tmp_path):
    arr = np.zeros((8, 8, 4), np.uint8)
    arr[..., 0] = 200
    arr[..., 3] = 255
    p = tmp_path / "opaque.png"
    Image.fromarray(arr, mode="RGBA").save(p)
    tri = tmp_path / "o.tri"
    assert runner.invoke(cli.encode, [str(p), "-o", str(tri), "--quiet"]).exit_code == 0
    assert codec.decode(tri.read_bytes()).shape == (8, 8, 3)
    pal = tmp_path / "pal.png"
    Image.fromarray(arr[..., :3]).convert("P").save(pal)
    assert runner.invoke(cli.encode, [str(pal), "-o", str(tri), "--quiet"]).exit_code == 0


def test_help_works():
    result = CliRunner().invoke(cli.encode, ["--help"])
    assert result.exit_code == 0 and "--max-error" in result.output


# ---- issue 15: targets, limits and messages; issue 12: metadata, meshes, habits ----

def _moon(tmp_path, points=150, **options):
    tri = tmp_path / "moon.tri"
    tri.write_bytes(codec.encode(np.asarray(Image.open(DATA / "moon-64.png")), points=points,
                                 effort=0, **options))
    return tri


@pytest.mark.parametrize("rule", [["--points", "10", "--max-error", "0"],
                                  ["--points", "10", "--psnr", "60"],
                                  ["--bytes", "200", "--max-error", "0"]])
def test_a_target_a_budget_prevents_fails_and_names_the_budget(runner, tmp_path, rule):
    out = tmp_path / "m.tri"
    result = runner.invoke(cli.encode, [str(DATA / "moon-64.png"), "-o", str(out), "--quiet",
                                        "--effort", "0", *rule])
    assert result.exit_code == 1, result.output
    budget = {"--points": "points", "--bytes": "max_bytes"}[rule[0]]
    assert result.output.startswith("error:") and f"raise {budget}" in result.output
    unit = "dB" if "--psnr" in rule else "sample units"
    assert "(the file gets " in result.output and f" {unit})" in result.output
    assert not out.exists()


def test_empty_inputs_say_so(runner, tmp_path):
    empty = tmp_path / "empty.npy"
    empty.write_bytes(b"")
    result = runner.invoke(cli.encode, [str(empty), "-o", str(tmp_path / "e.tri")])
    assert result.exit_code == 1 and "empty" in result.output and "Aborted" not in result.output
    for command, args in ((cli.encode, ["-", "-o", str(tmp_path / "e.tri")]),
                          (cli.decode, ["-", "-o", str(tmp_path / "e.png")]),
                          (cli.info, ["-"])):
        result = runner.invoke(command, args, input=b"")
        assert result.exit_code == 1 and "stdin is empty" in result.output, result.output
    result = runner.invoke(cli.encode, ["-", "-o", str(tmp_path / "e.tri")], input=b"junk")
    assert result.exit_code == 1 and "BytesIO" not in result.output
    assert list(tmp_path.iterdir()) == [empty]


def test_an_output_into_a_missing_folder_names_the_folder(runner, tmp_path):
    tri = _moon(tmp_path)
    result = runner.invoke(cli.decode, [str(tri), "-o", str(tmp_path / "nowhere" / "m.png")])
    assert result.exit_code == 1 and "nowhere" in result.output and ".tri-" not in result.output


def test_compare_refuses_an_image_of_another_sample_type(runner, tmp_path):
    tri = _moon(tmp_path)
    wide = tmp_path / "moon16.png"
    Image.fromarray(np.asarray(Image.open(DATA / "moon-64.png")).astype(np.uint16) * 257).save(
        wide)
    result = runner.invoke(cli.info, [str(tri), "--compare", str(wide)])
    assert result.exit_code == 1 and "uint16" in result.output and "dB" not in result.output
    result = runner.invoke(cli.info, [str(tri), "--compare", str(DATA / "moon-64.png")])
    assert result.exit_code == 0 and "(peak 255)" in result.output


def test_max_pixels_on_decode_and_info_and_the_encoders_hint(runner, tmp_path, monkeypatch):
    tri = _moon(tmp_path)
    for command, args in ((cli.decode, ["-o", str(tmp_path / "m.png")]), (cli.info, [])):
        result = runner.invoke(command, [str(tri), *args, "--max-pixels", "4000"])
        assert result.exit_code == 1 and "4096 pixels exceeds" in result.output
        for limit in ("4096", "0"):
            result = runner.invoke(command, [str(tri), *args, "--max-pixels", limit])
            assert result.exit_code == 0, result.output
    monkeypatch.setattr(codec.format, "MAX_PIXELS", 4000)
    result = runner.invoke(cli.encode, [str(DATA / "moon-64.png"), "-o", str(tmp_path / "b.tri"),
                                        "--points", "40", "--effort", "0"])
    assert result.exit_code == 0 and "--max-pixels 4096" in result.output


def test_icc_profile_and_orientation_survive_png_to_png(runner, tmp_path):
    from PIL import ImageCms
    icc = ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()
    exif = Image.Exif()
    exif[0x0112] = 6
    src = tmp_path / "in.png"
    Image.open(DATA / "astronaut-rgb-64.png").save(src, icc_profile=icc, exif=exif)
    tri, out = tmp_path / "a.tri", tmp_path / "a.png"
    assert runner.invoke(cli.encode, [str(src), "-o", str(tri), "--quiet", "--points", "100",
                                      "--effort", "0"]).exit_code == 0
    result = runner.invoke(cli.info, [str(tri)])
    assert f"ICC profile: {len(icc)} bytes" in result.output
    assert "EXIF orientation: 6" in result.output and "header " in result.output
    assert runner.invoke(cli.decode, [str(tri), "-o", str(out)]).exit_code == 0
    with Image.open(out) as img:
        assert img.info["icc_profile"] == icc and img.getexif()[0x0112] == 6
    assert runner.invoke(cli.encode, [str(src), "-o", str(tri), "--quiet", "--points", "100",
                                      "--effort", "0", "--no-metadata"]).exit_code == 0
    assert codec.read_header(tri.read_bytes()).chunks == []


def test_geotiff_georeferencing_survives_and_is_shown(runner, tmp_path):
    from codec import metadata
    utm = metadata.Georef((30.0, 0.0, 600000.0, 0.0, -30.0, 3680000.0), epsg=32614,
                          model=metadata.MODEL_PROJECTED)
    dem = np.load(DATA / "jacksboro-dem-48.npy")
    src = tmp_path / "dem.tif"
    metadata.write_geotiff(str(src), dem, utm)
    tri, out = tmp_path / "dem.tri", tmp_path / "back.tif"
    result = runner.invoke(cli.encode, [str(src), "-o", str(tri), "--quiet", "--max-error", "2"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(cli.info, [str(tri)])
    assert "EPSG:32614" in result.output and "pixel size 30 x -30" in result.output
    assert "origin (600000, 3680000)" in result.output
    assert runner.invoke(cli.decode, [str(tri), "-o", str(out)]).exit_code == 0
    assert metadata.georef_from_geotiff(str(out)) == utm
    import tifffile
    assert np.abs(tifffile.imread(out) - dem).max() <= 2


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl"])
def test_mesh_export_from_the_command_line(runner, tmp_path, suffix):
    tri = _moon(tmp_path, points=60)
    out = tmp_path / f"m{suffix}"
    result = runner.invoke(cli.decode, [str(tri), "--mesh", str(out), "--z-scale", "0.5",
                                        "--transform", "2,0,100,0,-2,500", "--level", "0"])
    assert result.exit_code == 0, result.output
    from codec.export import build_mesh
    mesh = build_mesh(tri.read_bytes(), z_scale=0.5, transform=(2, 0, 100, 0, -2, 500),
                      level=0)
    assert len(mesh.vertices) == 4 and mesh.vertices[:, 0].min() >= 100
    if suffix == ".obj":
        lines = out.read_text().splitlines()
        assert sum(line.startswith("v ") for line in lines) == len(mesh.vertices)
    assert out.stat().st_size > 0
    result = runner.invoke(cli.decode, [str(tri), "--mesh", str(out), "--transform", "1,2"])
    assert result.exit_code == 2 and "six numbers" in result.output


def test_mesh_glb_in_pixels(runner, tmp_path):
    pytest.importorskip("trimesh")
    tri = _moon(tmp_path, points=60)
    out = tmp_path / "m.glb"
    result = runner.invoke(cli.decode, [str(tri), "--mesh", str(out), "--pixels"])
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:4] == b"glTF"


@pytest.mark.parametrize("command", [cli.encode, cli.decode, cli.info])
def test_version_and_examples_in_every_help(runner, command):
    result = runner.invoke(command, ["--version"])
    assert result.exit_code == 0 and "0." in result.output
    result = runner.invoke(command, ["--help"])
    assert result.exit_code == 0 and "Examples:" in result.output


def test_sixteen_bit_rgb_png_is_coded_losslessly_at_full_depth(runner, tmp_path):
    imagecodecs = pytest.importorskip("imagecodecs")
    rng = np.random.default_rng(2)
    arr = rng.integers(0, 65536, (12, 10, 3)).astype(np.uint16)
    src, tri = tmp_path / "rgb16.png", tmp_path / "rgb16.tri"
    src.write_bytes(imagecodecs.png_encode(arr))
    result = runner.invoke(cli.encode, [str(src), "-o", str(tri), "--quiet", "--max-error", "0"])
    assert result.exit_code == 0, result.output
    np.testing.assert_array_equal(codec.decode(tri.read_bytes()), arr)
    result = runner.invoke(cli.info, [str(tri), "--compare", str(src)])
    assert "max error 0" in result.output and "(peak 65535)" in result.output


def test_tile_sets_and_batches_on_a_cluster(runner, tmp_path):
    from dask.distributed import LocalCluster
    from codec.tiles import TileSet
    dem = np.load(DATA / "jacksboro-dem-48.npy")
    src = tmp_path / "dem.npy"
    np.save(src, dem)
    out = tmp_path / "dem.tts"
    result = runner.invoke(cli.tile, [str(src), "-o", str(out), "--tile", "16",
                                      "--max-error", "2"])
    assert result.exit_code == 0, result.output
    with TileSet(str(out)) as tiles:
        assert np.abs(tiles.read() - dem).max() <= 2
    folder = tmp_path / "out"
    folder.mkdir()
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        result = runner.invoke(cli.encode, [str(DATA / "moon-64.png"), str(src), "-o",
                                            str(folder), "--points", "60", "--scheduler",
                                            cluster.scheduler_address])
    assert result.exit_code == 0, result.output
    moon = (folder / "moon-64.tri").read_bytes()
    assert moon == codec.encode(np.asarray(Image.open(DATA / "moon-64.png")), points=60)
    assert (folder / "dem.tri").exists()


# ---- issues 20 and 22: every tool writes as cp does; the habits of cwebp and gzip ----

def _small_dem(tmp_path):
    src = tmp_path / "dem.npy"
    np.save(src, np.load(DATA / "jacksboro-dem-48.npy")[:33, :33])
    return src


def test_tile_writes_as_cp_does(runner, tmp_path):
    import os
    import stat
    src = _small_dem(tmp_path)
    args = [str(src), "--tile", "16", "--max-error", "2", "-o"]
    out, part = tmp_path / "dem.tts", tmp_path / "dem.tts.part"
    part.write_bytes(b"the user's own file")
    out.write_bytes(b"old")
    os.chmod(out, 0o640)
    result = runner.invoke(cli.tile, [*args, str(out)])
    assert result.exit_code == 0, result.output
    assert part.read_bytes() == b"the user's own file"  # never written, never removed
    assert stat.S_IMODE(out.stat().st_mode) == 0o640
    written = out.read_bytes()
    link = tmp_path / "link.tts"
    link.symlink_to(tmp_path / "target.tts")
    assert runner.invoke(cli.tile, [*args, str(link)]).exit_code == 0
    assert link.is_symlink() and (tmp_path / "target.tts").read_bytes() == written
    assert runner.invoke(cli.tile, [*args, "/dev/null"]).exit_code == 0
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    result = runner.invoke(cli.tile, [*args, "-"])
    assert result.exit_code == 0 and result.stdout_bytes == written
    assert not (tmp_path / "-").exists() and not os.path.exists("-")
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "dem.npy", "dem.tts", "dem.tts.part", "link.tts", "target.tts"]


def test_tile_of_an_empty_npy_is_a_one_line_error(runner, tmp_path):
    empty = tmp_path / "empty.npy"
    empty.write_bytes(b"")
    result = runner.invoke(cli.tile, [str(empty), "-o", str(tmp_path / "e.tts"),
                                      "--max-error", "1"])
    assert result.exit_code == 1 and "Aborted" not in result.output
    assert result.output.startswith("error:") and "empty" in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == [empty]


def test_a_folder_as_input_and_an_output_folder_made(runner, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    for name, value in (("a.png", 30), ("b.png", 200)):
        Image.fromarray(np.full((12, 12), value, np.uint8)).save(folder / name)
    (folder / "notes.txt").write_text("not an image")
    out = tmp_path / "made" / "here"
    result = runner.invoke(cli.encode, [str(folder), "-o", str(out), "--points", "4",
                                        "--quiet"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["a.tri", "b.tri"]
    result = runner.invoke(cli.encode, [str(tmp_path / "made"), "-o", str(tmp_path / "x")])
    assert result.exit_code == 1 and "holds no images" in result.output


def test_errors_name_the_file_without_errno_text(runner, tmp_path):
    for command, args in ((cli.encode, [str(tmp_path / "missing.png"), "-o",
                                        str(tmp_path / "m.tri")]),
                          (cli.decode, [str(tmp_path / "missing.tri"), "-o",
                                        str(tmp_path / "m.png")]),
                          (cli.decode, [str(tmp_path), "-o", str(tmp_path / "m.png")]),
                          (cli.info, [str(tmp_path / "missing.tri")])):
        result = runner.invoke(command, args)
        assert result.exit_code == 1 and result.output.startswith("error:"), result.output
        assert "[Errno" not in result.output and len(result.output.splitlines()) == 1
        assert str(tmp_path) in result.output
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("rule, unit", [(["--psnr", "-5"], "dB"),
                                        (["--rmse", "-1"], "sample units"),
                                        (["--max-error", "-2"], "sample units"),
                                        (["--density", "2"], "share of the pixels"),
                                        (["--quality", "101"], "0..100"),
                                        (["--quality", "50", "--psnr", "30"], "not both"),
                                        (["--effort", "7"], "0..6")])
def test_targets_are_checked_with_their_units(runner, tmp_path, rule, unit):
    out = tmp_path / "m.tri"
    result = runner.invoke(cli.encode, [str(DATA / "moon-64.png"), "-o", str(out), *rule])
    assert result.exit_code == 1 and result.output.startswith("error:"), result.output
    assert unit in result.output and not out.exists()


def test_quality_gives_larger_better_files_and_the_summary_its_psnr(runner, tmp_path):
    original = np.asarray(Image.open(DATA / "moon-64.png")).astype(float)
    sizes, psnrs = [], []
    for quality in ("30", "80"):
        out = tmp_path / f"q{quality}.tri"
        result = runner.invoke(cli.encode, [str(DATA / "moon-64.png"), "-o", str(out),
                                            "-q", quality, "--effort", "0"])
        assert result.exit_code == 0, result.output
        err = codec.decode(out.read_bytes()).astype(float) - original
        psnr = 10 * np.log10(255 ** 2 / np.mean(err ** 2))
        assert f"PSNR {psnr:.2f} dB" in result.output  # what the file reached
        assert psnr >= codec.options.quality_psnr(float(quality))
        sizes.append(out.stat().st_size)
        psnrs.append(psnr)
    assert sizes[1] > sizes[0] and psnrs[1] > psnrs[0]
    text = " ".join(runner.invoke(cli.encode, ["--help"]).output.split())
    assert "-q, --quality" in text and "(-q 50: 32.25 dB)" in text and "--quiet" in text


class _Recorder:
    """Stands in for cli_output.Progress: what the bar was told."""
    made = []

    def __init__(self, label, length):
        self.length, self.done, self.finished = length, 0, False
        _Recorder.made.append(self)

    def __enter__(self):
        return self

    def update(self, done):
        self.done = max(self.done, done)

    def __exit__(self, kind, *args):
        self.finished = kind is None


def test_progress_reaches_its_end_for_one_file_and_for_jobs(runner, tmp_path, monkeypatch):
    monkeypatch.setattr(cli_output, "show_progress", lambda quiet: not quiet)
    monkeypatch.setattr(cli_output, "Progress", _Recorder)
    _Recorder.made = []
    result = runner.invoke(cli.encode, [str(DATA / "moon-64.png"), "-o",
                                        str(tmp_path / "m.tri"), "--points", "60",
                                        "--effort", "0"])
    assert result.exit_code == 0, result.output
    (bar,) = _Recorder.made
    assert bar.length == 60 and bar.done > 0 and bar.finished
    srcs = []
    for k in range(3):
        srcs.append(tmp_path / f"i{k}.png")
        Image.fromarray(np.full((8, 8), 50 * k, np.uint8)).save(srcs[-1])
    _Recorder.made = []
    result = runner.invoke(cli.encode, [*map(str, srcs), "-o", str(tmp_path / "out"),
                                        "--points", "4", "-j", "2"])
    assert result.exit_code == 0, result.output
    (bar,) = _Recorder.made
    assert bar.length == 3 and bar.done == 3 and bar.finished


def test_binary_output_to_a_terminal_is_refused(tmp_path):
    import os
    import pty
    import subprocess
    import sys
    leader, follower = pty.openpty()
    try:
        for args in (["encode", str(DATA / "moon-64.png"), "-o", "-"],
                     ["decode", str(_moon(tmp_path)), "-o", "-"]):
            run = subprocess.run([sys.executable, "-m", "codec", *args], stdout=follower,
                                 stderr=subprocess.PIPE, timeout=120)
            assert run.returncode == 1 and b"terminal" in run.stderr, run.stderr
    finally:
        os.close(leader)
        os.close(follower)


def test_python_m_codec_has_the_subcommands():
    import subprocess
    import sys
    run = subprocess.run([sys.executable, "-m", "codec", "--help"], capture_output=True,
                         timeout=120, text=True)
    assert run.returncode == 0
    assert all(name in run.stdout for name in ("encode", "decode", "info", "tile"))
    from codec.__main__ import main
    result = CliRunner().invoke(main, ["info", "--help"])
    assert result.exit_code == 0 and "--level-bytes" in result.output


def test_info_reads_the_header_and_decodes_only_when_asked(runner, tmp_path):
    tri = _moon(tmp_path)
    result = runner.invoke(cli.info, [str(tri)])
    assert result.exit_code == 0 and "bits/point\n" not in result.output.split("points")[0]
    assert "level  points  cumulative\n" in result.output
    result = runner.invoke(cli.info, [str(tri), "--level-bytes"])
    assert result.exit_code == 0 and "level  points  cumulative  bytes  bits/point" in \
        result.output
    sizes = codec.read_info(tri.read_bytes())["level_bytes"]
    assert f"  {sizes[-1]:5d}  " in result.output


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_sixteen_bit_rgb_decodes_to_a_sixteen_bit_picture(runner, tmp_path, suffix):
    arr = np.random.default_rng(5).integers(0, 65536, (10, 12, 3)).astype(np.uint16)
    tri = tmp_path / "rgb16.tri"
    tri.write_bytes(codec.encode(arr, points=30, effort=0))
    out = tmp_path / f"rgb16{suffix}"
    result = runner.invoke(cli.decode, [str(tri), "-o", str(out)])
    assert result.exit_code == 0, result.output
    from codec import io
    np.testing.assert_array_equal(io.read_image(str(out))[0], codec.decode(tri.read_bytes()))


@pytest.mark.parametrize("option, keyword", [(["--scale", "2.5"], {"scale": 2.5}),
                                             (["--size", "50x30"], {"size": (30, 50)}),
                                             (["--scale", "0.5"], {"scale": 0.5})])
def test_decode_at_another_size_gives_the_apis_pixels(runner, tmp_path, option, keyword):
    tri = _moon(tmp_path, points=80)
    out = tmp_path / "big.npy"
    result = runner.invoke(cli.decode, [str(tri), "-o", str(out), *option])
    assert result.exit_code == 0, result.output
    expected = codec.decode(tri.read_bytes(), **keyword)
    assert expected.shape != (64, 64)
    np.testing.assert_array_equal(np.load(out), expected)
    folder = tmp_path / "levels"
    result = runner.invoke(cli.decode, [str(tri), "--every-level", str(folder), *option])
    assert result.exit_code == 0, result.output
    last = sorted(folder.glob("level-*.png"))[-1]
    np.testing.assert_array_equal(np.asarray(Image.open(last)), expected)


def test_decode_size_is_checked(runner, tmp_path):
    tri = _moon(tmp_path, points=40)
    result = runner.invoke(cli.decode, [str(tri), "-o", str(tmp_path / "x.png"), "--size",
                                        "12by5"])
    assert result.exit_code == 2 and "WIDTHxHEIGHT" in result.output
    result = runner.invoke(cli.decode, [str(tri), "-o", str(tmp_path / "x.png"), "--size",
                                        "0x5"])
    assert result.exit_code == 1 and result.output.startswith("error:")
    assert not (tmp_path / "x.png").exists()


def test_a_georeferenced_picture_drawn_larger_keeps_its_corners(runner, tmp_path):
    from codec import metadata
    utm = metadata.Georef((30.0, 0.0, 600000.0, 0.0, -30.0, 3680000.0), epsg=32614,
                          model=metadata.MODEL_PROJECTED)
    dem = np.load(DATA / "jacksboro-dem-48.npy")
    tri = tmp_path / "dem.tri"
    tri.write_bytes(codec.encode(dem, max_error=5, chunks=[metadata.georef_chunk(utm)]))
    out = tmp_path / "big.tif"
    result = runner.invoke(cli.decode, [str(tri), "-o", str(out), "--scale", "2"])
    assert result.exit_code == 0, result.output
    assert metadata.georef_from_geotiff(str(out)).transform == (15.0, 0.0, 600000.0, 0.0,
                                                                -15.0, 3680000.0)


def test_tile_verify_checks_the_seams_before_writing(runner, tmp_path, monkeypatch):
    from codec import tiles
    src = _small_dem(tmp_path)
    out = tmp_path / "dem.tts"
    args = [str(src), "-o", str(out), "--tile", "16", "--max-error", "2", "--verify"]
    result = runner.invoke(cli.tile, args)
    assert result.exit_code == 0 and out.exists(), result.output

    def broken(self):
        raise codec.TriFormatError("tile (0, 0, 1) and its left neighbour differ", "seam")
    monkeypatch.setattr(tiles.TileSet, "verify", broken)
    out.unlink()
    result = runner.invoke(cli.tile, args)
    assert result.exit_code == 1 and "[seam]" in result.output and not out.exists()


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")
def test_geotiff_nodata_survives_tri_encode_and_decode(runner, tmp_path):
    rasterio = pytest.importorskip("rasterio")
    dem = np.load(DATA / "jacksboro-dem-48.npy").astype(np.float32)
    dem[5:9, 10:20] = -9999
    src = tmp_path / "dem.tif"
    with rasterio.open(src, "w", driver="GTiff", width=48, height=48, count=1,
                       dtype="float32", nodata=-9999, crs="EPSG:32614",
                       transform=rasterio.Affine(30, 0, 600000, 0, -30, 3680000)) as out:
        out.write(dem, 1)
    for extra in ([], ["--no-metadata"]):  # voids are data: kept without the metadata too
        tri, back = tmp_path / "dem.tri", tmp_path / "back.tif"
        result = runner.invoke(cli.encode, [str(src), "-o", str(tri), "--max-error", "1",
                                            "--quiet", *extra])
        assert result.exit_code == 0, result.output
        assert runner.invoke(cli.decode, [str(tri), "-o", str(back)]).exit_code == 0
        with rasterio.open(src) as a, rasterio.open(back) as b:
            assert b.nodata == a.nodata == -9999
            np.testing.assert_array_equal(b.read_masks(1), a.read_masks(1))
            valid = a.read_masks(1) > 0
            assert np.abs(b.read(1)[valid] - dem[valid]).max() <= 1


def _without_numba(*commands):
    """stdout of ``python -m codec`` running ``commands`` in one fresh process, which
    must exit 0 for each and never import numba."""
    import subprocess
    import sys
    script = ("import runpy, sys\n"
              f"for args in {list(commands)!r}:\n"
              "    sys.argv = ['codec', *args]\n"
              "    try:\n"
              "        runpy.run_module('codec', run_name='__main__')\n"
              "    except SystemExit as exit:\n"
              "        assert exit.code == 0, args\n"
              "assert 'numba' not in sys.modules, 'numba was imported'\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    return run.stdout


def test_help_and_version_load_no_numba():
    out = _without_numba(["--help"], ["--version"], ["encode", "--help"],
                         ["decode", "--help"], ["info", "--help"], ["tile", "--help"])
    assert "Examples:" in out and "0." in out


def test_info_reads_the_header_without_numba(tmp_path):
    from codec import metadata
    utm = metadata.Georef((30.0, 0.0, 600000.0, 0.0, -30.0, 3680000.0), epsg=32614,
                          model=metadata.MODEL_PROJECTED)
    dem = np.load(DATA / "jacksboro-dem-48.npy")
    dem[3:6, 3:6] = np.nan  # a VOID chunk too
    tri = tmp_path / "dem.tri"
    tri.write_bytes(codec.encode(dem, max_error=5, chunks=[metadata.georef_chunk(utm)]))
    out = _without_numba(["info", str(tri)])
    assert "EPSG:32614" in out and "48x48" in out and "voids: decoded as nan" in out


def test_tile_progress_reaches_its_end(runner, tmp_path, monkeypatch):
    monkeypatch.setattr(cli_output, "show_progress", lambda quiet: not quiet)
    monkeypatch.setattr(cli_output, "Progress", _Recorder)
    _Recorder.made = []
    out = tmp_path / "dem.tts"
    result = runner.invoke(cli.tile, [str(_small_dem(tmp_path)), "-o", str(out), "--tile",
                                      "16", "--max-error", "2"])
    assert result.exit_code == 0, result.output
    (bar,) = _Recorder.made
    from codec.tiles import TileSet
    with TileSet(str(out)) as tiles:
        assert bar.length == tiles.layout.count() > 1
    assert bar.done == bar.length and bar.finished
