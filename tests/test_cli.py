from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import codec
from codec import cli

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
    result = runner.invoke(cli.encode, [str(src), "-o", str(tri), "-q", *rule])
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
    assert runner.invoke(cli.encode, [str(src), "-o", str(tri), "-q"]).exit_code == 0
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
                                        "--max-error", "5", "-q"])
    assert result.exit_code == 0, result.output
    out = tmp_path / "dem.npy"
    assert runner.invoke(cli.decode, [str(tri), "-o", str(out)]).exit_code == 0
    dem = np.load(DATA / "jacksboro-dem-48.npy")
    assert np.abs(np.load(out) - dem).max() <= 5
    tif = tmp_path / "dem.tif"
    assert runner.invoke(cli.decode, [str(tri), "-o", str(tif)]).exit_code == 0


def test_stdin_and_stdout(runner):
    src = (DATA / "moon-64.png").read_bytes()
    result = runner.invoke(cli.encode, ["-", "-o", "-", "--points", "40", "-q"], input=src)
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
    assert result.exit_code == 0 and "truncated" in result.output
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
    result = runner.invoke(cli.encode, [*srcs, "-o", str(outdir), "-j", "2", "-q"])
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
    assert runner.invoke(cli.encode, [str(p), "-o", str(tri), "-q"]).exit_code == 0
    assert codec.decode(tri.read_bytes()).shape == (8, 8, 3)
    pal = tmp_path / "pal.png"
    Image.fromarray(arr[..., :3]).convert("P").save(pal)
    assert runner.invoke(cli.encode, [str(pal), "-o", str(tri), "-q"]).exit_code == 0


def test_help_works():
    result = CliRunner().invoke(cli.encode, ["--help"])
    assert result.exit_code == 0 and "--max-error" in result.output
