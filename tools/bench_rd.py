"""Evidence suite for .tri: rate-distortion, progressive display, speed, error bounds, visuals.

Every number is measured in this run through the public `codec` API and Pillow /
imagecodecs; nothing about the .tri format is assumed. Writes ``docs/bench_rd.md`` (a
fragment that ``tools/bench.sh`` folds into ``docs/benchmarks.md``) and the figures
``docs/rd-*.png``, ``docs/progressive-*.png``, ``docs/speed-scaling.png`` and
``docs/visual-*.png``.

Usage: ``python tools/bench_rd.py [--quick] [--images DIR] [--grids DIR]``.
"""
import argparse
import hashlib
import io
import pathlib
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass, field

import matplotlib

matplotlib.use("Agg")
import imagecodecs  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pydelatin  # noqa: E402
from matplotlib import cbook  # noqa: E402
from PIL import Image, ImageFile  # noqa: E402
from skimage import data as skdata  # noqa: E402
from skimage.metrics import structural_similarity  # noqa: E402

import codec  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
TABLE_RATES = (0.03, 0.05, 0.10, 0.15, 0.25, 0.50)
PROBE_BPP = 0.10
VISUAL_BPP = 0.10
TINY_BPP = 0.03
LUMA = np.array([0.299, 0.587, 0.114])
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".webp", ".gif"}
GRID_SUFFIXES = {".npy", ".tif", ".tiff"}

# Truncated progressive JPEGs are part of the test, not an accident.
ImageFile.LOAD_TRUNCATED_IMAGES = True


@dataclass
class Settings:
    """What a run measures; ``--quick`` shrinks every sweep."""
    quick: bool
    images: tuple
    densities: np.ndarray
    peer_sweeps: dict
    bounds: tuple
    speed_sides: tuple
    speed_densities: tuple
    visual_images: tuple
    progressive_images: tuple
    repeats: int


@dataclass
class TestImage:
    """One test picture.

    ``array`` is what .tri codes (uint8 gray, uint8 RGB or a float32 grid); ``raster``
    is what the 8-bit raster codecs code. For grids ``raster`` is the linear map of
    ``[lo, hi]`` onto 0..255 and decoded 8-bit values are mapped back before measuring.
    """
    name: str
    array: np.ndarray
    raster: np.ndarray
    lo: float = 0.0
    hi: float = 255.0

    @property
    def kind(self):
        if self.array.dtype.kind == "f":
            return "grid"
        return "rgb" if self.array.ndim == 3 else "gray"

    @property
    def pixels(self):
        return self.array.shape[0] * self.array.shape[1]

    @property
    def peak(self):
        return self.hi - self.lo if self.kind == "grid" else 255.0


@dataclass
class Curve:
    """One codec's sweep on one image: a point per setting."""
    codec: str
    bpp: list = field(default_factory=list)
    psnr: list = field(default_factory=list)
    ssim: list = field(default_factory=list)
    psnr_rgb: list = field(default_factory=list)

    def add(self, nbytes, item, quality):
        self.bpp.append(8.0 * nbytes / item.pixels)
        self.psnr.append(quality["psnr"])
        self.ssim.append(quality["ssim"])
        self.psnr_rgb.append(quality.get("psnr_rgb", np.nan))


# ----------------------------------------------------------------------------- images

def grid_image(name, grid):
    """A `TestImage` for an elevation grid, coded by .tri as float32."""
    grid = np.asarray(grid, np.float32)
    lo, hi = float(grid.min()), float(grid.max())
    span = hi - lo if hi > lo else 1.0
    raster = np.round((grid - lo) / span * 255.0).astype(np.uint8)
    return TestImage(name, grid, raster, lo, lo + span)


def pixel_image(name, arr):
    """A `TestImage` for an 8-bit gray or RGB picture."""
    arr = np.ascontiguousarray(arr)
    return TestImage(name, arr, arr)


def jacksboro():
    """The jacksboro fault DEM (int16 344x403) from matplotlib's sample data."""
    return cbook.get_sample_data("jacksboro_fault_dem.npz")["elevation"]


def gray(rgb):
    """8-bit gray as Pillow's convert("L") makes it (how the peers' figures were made)."""
    return np.asarray(Image.fromarray(rgb).convert("L"))


def builtin_images(names):
    """The default test set, by name."""
    makers = {"camera": skdata.camera, "astronaut": skdata.astronaut,
              "coffee": skdata.coffee, "moon": skdata.moon,
              "astronaut-gray": lambda: gray(skdata.astronaut()),
              "coffee-gray": lambda: gray(skdata.coffee())}
    out = []
    for name in names:
        if name == "jacksboro":
            out.append(grid_image(name, jacksboro()))
        else:
            out.append(pixel_image(name, makers[name]()))
    return out


def folder_images(folder):
    """Pictures (8-bit gray or RGB) from a folder; other modes are converted to RGB."""
    out = []
    for path in sorted(pathlib.Path(folder).iterdir()):
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        im = Image.open(path)
        im = im.convert("L" if im.mode in ("L", "LA", "1") else "RGB")
        out.append(pixel_image(path.stem, np.asarray(im)))
    return out


def read_grid(path):
    """A 2-D grid from ``.npy`` or TIFF (Pillow reads float and 16-bit TIFF)."""
    if path.suffix.lower() == ".npy":
        arr = np.load(path)
    else:
        arr = np.asarray(Image.open(path))
    if arr.ndim != 2:
        raise ValueError(f"{path}: expected a 2-D grid, got shape {arr.shape}")
    return arr


def folder_grids(folder):
    """Elevation-like grids from a folder of ``.npy`` / TIFF files."""
    return [grid_image(p.stem, read_grid(p)) for p in sorted(pathlib.Path(folder).iterdir())
            if p.suffix.lower() in GRID_SUFFIXES]


# ---------------------------------------------------------------------------- quality

def psnr(ref, test, peak):
    mse = np.mean((np.asarray(ref, np.float64) - np.asarray(test, np.float64)) ** 2)
    return float("inf") if mse == 0 else float(10.0 * np.log10(peak * peak / mse))


def luma(rgb):
    """BT.601 luma as float, computed the same way for every codec's output."""
    return np.asarray(rgb, np.float64) @ LUMA


def quality(item, decoded):
    """PSNR and SSIM of decoded samples (in the units of ``item.array``).

    Gray pictures and grids are measured directly (grids with peak = data range); colour
    pictures on their luma, plus PSNR over all RGB samples.
    """
    if item.kind == "rgb":
        ref, test = luma(item.array), luma(decoded)
        out = {"psnr_rgb": psnr(item.array, decoded, 255.0)}
    else:
        ref, test = np.asarray(item.array, np.float64), np.asarray(decoded, np.float64)
        out = {}
    out["psnr"] = psnr(ref, test, item.peak)
    out["ssim"] = float(structural_similarity(ref, test, data_range=item.peak))
    return out


def from_raster(item, decoded8):
    """Decoded 8-bit raster -> samples in the units of ``item.array``."""
    if item.kind == "grid":
        return item.lo + decoded8.astype(np.float64) * (item.hi - item.lo) / 255.0
    return decoded8


# ----------------------------------------------------------------------- raster codecs

def pil_encode(arr, fmt, **options):
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, fmt, **options)
    return buf.getvalue()


def pil_decode(data, mode):
    """Decode with Pillow to ``mode`` ("L" or "RGB"): the same 8-bit output for all."""
    im = Image.open(io.BytesIO(data))
    im.load()
    return np.asarray(im.convert(mode))


def jpeg_encode(arr, q, progressive=False):
    return pil_encode(arr, "JPEG", quality=int(q), optimize=True, progressive=progressive)


def webp_encode(arr, q):
    return pil_encode(arr, "WEBP", quality=int(q))


def avif_encode(arr, q):
    return pil_encode(arr, "AVIF", quality=int(q))


def j2k_encode(arr, bpp):
    """JPEG 2000 (JP2 file) at a target rate; irreversible 9/7 wavelet, the lossy mode."""
    bits = 8 * (arr.shape[2] if arr.ndim == 3 else 1)
    return pil_encode(arr, "JPEG2000", quality_mode="rates", quality_layers=[bits / bpp],
                      irreversible=True)


PEER_ENCODERS = {"JPEG": jpeg_encode, "WebP": webp_encode, "JPEG 2000": j2k_encode,
                 "AVIF": avif_encode}
FULL_SWEEPS = {
    "JPEG": (1, 3, 5, 8, 12, 20, 30, 45, 60, 75, 90),
    "WebP": (0, 2, 5, 10, 20, 35, 50, 70, 90),
    "JPEG 2000": (0.015, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.25, 0.4, 0.6, 1.0),
    "AVIF": (0, 5, 10, 20, 30, 40, 50, 60, 75, 90),
}
QUICK_SWEEPS = {
    "JPEG": (1, 5, 12, 30, 60, 90),
    "WebP": (0, 5, 20, 50, 90),
    "JPEG 2000": (0.02, 0.05, 0.1, 0.25, 0.6),
    "AVIF": (0, 10, 30, 50, 75),
}
SETTING_NAMES = {"JPEG": "quality", "WebP": "quality", "JPEG 2000": "target bpp",
                 "AVIF": "quality"}


def raster_mode(item):
    return "RGB" if item.raster.ndim == 3 else "L"


def peer_roundtrip(item, name, setting):
    """(file bytes, decoded samples) of one raster codec at one setting."""
    data = PEER_ENCODERS[name](item.raster, setting)
    return data, from_raster(item, pil_decode(data, raster_mode(item)))


# ------------------------------------------------------------------------------ .tri

def quiet_decode(data, level=None):
    """`codec.decode` with the truncation warning silenced (truncation is the point)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", codec.TruncatedFileWarning)
        return codec.decode(data, level=level)


def tri_roundtrip(item, **options):
    data = codec.encode(item.array, **options)
    return data, quiet_decode(data)


def tri_label(metric):
    return f".tri {metric}" + (" (default)" if metric == codec.DEFAULT_METRIC else "")


# ------------------------------------------------------------------- rate-distortion

def pareto(curve_bpp, curve_q):
    """The points of a sweep no other point beats at a lower or equal rate."""
    order = np.argsort(curve_bpp, kind="stable")
    xs, ys, best = [], [], -np.inf
    for i in order:
        if curve_q[i] > best:
            xs.append(curve_bpp[i])
            ys.append(curve_q[i])
            best = curve_q[i]
    return np.array(xs), np.array(ys)


def at_rate(curve_bpp, curve_q, rate):
    """Quality at ``rate`` by linear interpolation on the sweep's front, or None."""
    xs, ys = pareto(np.asarray(curve_bpp), np.asarray(curve_q))
    if len(xs) == 0 or rate < xs[0] or rate > xs[-1]:
        return None
    return float(np.interp(rate, xs, ys))


def tri_curve(item, metric, densities):
    curve = Curve(tri_label(metric))
    for d in densities:
        data, decoded = tri_roundtrip(item, metric=metric, density=float(d))
        curve.add(len(data), item, quality(item, decoded))
    return curve


def peer_curve(item, name, settings):
    curve = Curve(name)
    for s in settings:
        data, decoded = peer_roundtrip(item, name, s)
        curve.add(len(data), item, quality(item, decoded))
    return curve


def bytes_for(item, bpp):
    return int(bpp * item.pixels / 8)


def probe_metrics(item):
    """PSNR of every metric at the same file size (PROBE_BPP), interpolated.

    Each metric is encoded at a density guessed from the default metric's bits per
    point, then once more with the point count scaled to the byte budget; PSNR is
    interpolated linearly in bytes between the two files. (``max_bytes`` would hit the
    budget exactly but costs several times as much.)
    """
    budget = bytes_for(item, PROBE_BPP)
    first = max(8, int(budget / 3))  # about 24 bits a point as a first guess
    scores = {}
    for metric in codec.METRICS:  # without relocation, which would cost 24 slow encodes
        data, decoded = tri_roundtrip(item, metric=metric, points=first, effort=0)
        second = max(8, int(first * budget / len(data)))
        data2, decoded2 = tri_roundtrip(item, metric=metric, points=second, effort=0)
        sizes = [len(data), len(data2)]
        values = [quality(item, decoded)["psnr"], quality(item, decoded2)["psnr"]]
        if sizes[0] == sizes[1]:
            scores[metric] = values[1]
        else:
            slope = (values[1] - values[0]) / (sizes[1] - sizes[0])
            scores[metric] = values[1] + slope * (budget - sizes[1])
    return scores


def plot_rd(item, curves, path):
    panels = [("psnr", "PSNR (dB)" + (" luma" if item.kind == "rgb" else "")),
              ("ssim", "SSIM" + (" luma" if item.kind == "rgb" else ""))]
    if item.kind == "rgb":
        panels.append(("psnr_rgb", "PSNR (dB) RGB"))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.2))
    for ax, (key, label) in zip(axes, panels):
        for c in curves:
            style = "o-" if c.codec.startswith(".tri") else ".--"
            order = np.argsort(c.bpp)
            ax.plot(np.array(c.bpp)[order], np.array(getattr(c, key))[order], style,
                    label=c.codec, ms=4)
        ax.set_xscale("log")
        ax.set_xlabel("bits per pixel (whole file)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    h, w = item.array.shape[:2]
    fig.suptitle(f"{item.name} {w}x{h} ({item.kind})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def smallest_peer_files(item):
    """Each raster codec's smallest file over its sweep range (lowest setting)."""
    lowest = {"JPEG": 1, "WebP": 0, "JPEG 2000": 0.001, "AVIF": 0}
    out = {}
    for name, setting in lowest.items():
        data, decoded = peer_roundtrip(item, name, setting)
        out[name] = (len(data), quality(item, decoded)["psnr"])
    return out


def run_rd(images, cfg, log):
    """Sweep every codec on every image; returns per-image results for the report."""
    results = []
    for item in images:
        t0 = time.perf_counter()
        scores = probe_metrics(item)
        best = max(scores, key=scores.get)
        curves = [tri_curve(item, codec.DEFAULT_METRIC, cfg.densities)]
        if best != codec.DEFAULT_METRIC:
            curves.append(tri_curve(item, best, cfg.densities))
        curves += [peer_curve(item, name, s) for name, s in cfg.peer_sweeps.items()]
        tiny_budget = bytes_for(item, TINY_BPP)
        tiny, tiny_dec = tri_roundtrip(item, metric=best, max_bytes=tiny_budget)
        if len(tiny) > tiny_budget:
            log.append(f"`max_bytes={tiny_budget}` returned {len(tiny)} bytes ({item.name})")
        results.append({"item": item, "curves": curves, "best": best, "scores": scores,
                        "tiny": (len(tiny), quality(item, tiny_dec)["psnr"]),
                        "smallest": smallest_peer_files(item)})
        plot_rd(item, curves, DOCS / f"rd-{item.name}.png")
        print(f"  rd {item.name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return results


# ------------------------------------------------------------------------ progressive

def tri_header_end(data):
    """Bytes before the first level chunk: the shortest prefix whose header parses."""
    def has_header(n):
        dec = codec.Decoder(draw_levels=False)
        dec.feed(data[:n])
        return dec.header is not None

    lo, hi = 0, len(data)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if has_header(mid) else (mid, hi)
    return hi


def tri_level_prefixes(data, log):
    """Byte counts after each complete level, checked against `codec.read_info`."""
    sizes = codec.read_info(data)["level_bytes"]
    ends = tri_header_end(data) + np.cumsum(sizes)
    for k, end in enumerate(ends):
        got = len(codec.read_info(data[:int(end)])["level_bytes"])
        if got != k + 1:
            log.append(f"a prefix of {end} bytes holds {got} levels, expected {k + 1}")
    return [int(e) for e in ends]


def truncated_pil(data, n, mode):
    """Pillow's picture from the first ``n`` bytes, or None if it shows nothing."""
    try:
        return pil_decode(data[:n], mode)
    except (OSError, SyntaxError, ValueError):
        return None


def truncated_openjpeg(data, n):
    try:
        return imagecodecs.jpeg2k_decode(data[:n])
    except imagecodecs.Jpeg2kError:
        return None


def progressive_psnr(item, decode_prefix, counts):
    """PSNR per byte count: None if the decoder raised, negative if it drew a blank
    (constant) picture, so the table can say so; plots use the absolute value."""
    out = []
    for n in counts:
        img = decode_prefix(n)
        if img is None:
            out.append(None)
            continue
        value = quality(item, from_raster(item, img))["psnr"]
        out.append(-value if np.ptp(img) == 0 else value)
    return out


def run_progressive(item, log):
    """PSNR against bytes received for .tri, progressive JPEG and layered JPEG 2000.

    All three files have about the size of a progressive JPEG at quality 75; the
    truncation points are the .tri level boundaries.
    """
    mode = raster_mode(item)
    jpeg = jpeg_encode(item.raster, 75, progressive=True)
    tri = codec.encode(item.array, max_bytes=len(jpeg))
    bits = 8 * (3 if mode == "RGB" else 1) * item.pixels
    j2k = pil_encode(item.raster, "JPEG2000", quality_mode="rates", irreversible=True,
                     quality_layers=[bits / (8 * len(jpeg) * f) for f in
                                     (1 / 32, 1 / 16, 1 / 8, 1 / 4, 1 / 2, 1)])
    counts = tri_level_prefixes(tri, log)
    files = {"progressive JPEG q75": (jpeg, lambda n: truncated_pil(jpeg, n, mode)),
             "JPEG 2000, 6 layers (Pillow)": (j2k, lambda n: truncated_pil(j2k, n, mode)),
             "JPEG 2000, 6 layers (OpenJPEG via imagecodecs)":
                 (j2k, lambda n: truncated_openjpeg(j2k, n))}
    rows = {".tri": [quality(item, quiet_decode(tri[:n]))["psnr"] for n in counts]}
    rows.update({k: progressive_psnr(item, dec, counts) for k, (_, dec) in files.items()})
    sizes = {".tri": len(tri)} | {k: len(f) for k, (f, _) in files.items()}
    whole = {".tri": quality(item, quiet_decode(tri))["psnr"]}
    whole.update({k: progressive_psnr(item, dec, [len(f)])[0]
                  for k, (f, dec) in files.items()})
    tri_psnr = rows[".tri"]
    drops = [f"{counts[k - 1]}->{counts[k]} B: {tri_psnr[k - 1]:.1f}->{tri_psnr[k]:.1f} dB"
             for k in range(1, len(counts)) if tri_psnr[k] < tri_psnr[k - 1]]
    if drops:
        log.append(f".tri PSNR falls when a level is added ({item.name}, default metric): "
                   + "; ".join(drops))
    plot_progressive(item, counts, rows, DOCS / f"progressive-{item.name}.png")
    return {"item": item, "counts": counts, "rows": rows, "sizes": sizes, "whole": whole}


def plot_progressive(item, counts, rows, path):
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for label, values in rows.items():
        ys = [np.nan if v is None else abs(v) for v in values]
        ax.plot(counts, ys, "o-" if label == ".tri" else ".--", label=label, ms=4)
    ax.set_xscale("log")
    ax.set_xlabel("bytes received")
    ax.set_ylabel("PSNR (dB)" + (" luma" if item.kind == "rgb" else ""))
    ax.set_title(f"{item.name}: decoding a truncated file")
    finish_plot(fig, [ax], path)


def finish_plot(fig, axes, path):
    """Grid and legend on each of ``axes``, then save ``fig`` to ``path`` and close it."""
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------ speed

def best_time(fn, repeats):
    """Fastest of ``repeats`` calls (the machine is shared) and the last result."""
    best, result = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def codec_speeds(item, repeats):
    """Encode/decode seconds of every codec on one picture, at settings near 0.2 bpp."""
    mode = raster_mode(item)
    jobs = {
        ".tri (1% of pixels)": (lambda: codec.encode(item.array, density=0.01), quiet_decode),
        ".tri (1%, effort 0)": (lambda: codec.encode(item.array, density=0.01, effort=0),
                                quiet_decode),
        "JPEG q30": (lambda: jpeg_encode(item.raster, 30), lambda d: pil_decode(d, mode)),
        "WebP q30": (lambda: webp_encode(item.raster, 30), lambda d: pil_decode(d, mode)),
        "JPEG 2000 0.2 bpp": (lambda: j2k_encode(item.raster, 0.2),
                              lambda d: pil_decode(d, mode)),
        "AVIF q30": (lambda: avif_encode(item.raster, 30), lambda d: pil_decode(d, mode)),
    }
    out = {}
    for name, (enc, dec) in jobs.items():
        t_enc, data = best_time(enc, repeats)
        t_dec, _ = best_time(lambda: dec(data), repeats)
        out[name] = (t_enc, t_dec, 8.0 * len(data) / item.pixels)
    return out


def delatin_vs_tri(img, n_points, repeats):
    """Seconds of `codec.encode(points=n, effort=0)` and of pydelatin at ``2n`` triangles."""
    t_tri, data = best_time(lambda: codec.encode(img, points=n_points, effort=0), repeats)
    t_del, mesh = best_time(
        lambda: pydelatin.Delatin(img.astype(float), max_triangles=2 * n_points), repeats)
    t_dec, _ = best_time(lambda: quiet_decode(data), repeats)
    return {"tri_enc": t_tri, "tri_dec": t_dec, "delatin": t_del,
            "tri_points": codec.read_info(data)["points"],
            "delatin_points": len(mesh.vertices)}


def tiled_camera(side):
    cam = skdata.camera()
    reps = -(-side // cam.shape[0])
    return np.ascontiguousarray(np.tile(cam, (reps, reps))[:side, :side])


def run_speed(cfg):
    """Codec speed ratios, and .tri vs pydelatin scaling with size and point count."""
    cam = skdata.camera()
    speeds = codec_speeds(pixel_image("camera", cam), cfg.repeats)
    by_size = []
    for side in cfg.speed_sides:
        img = tiled_camera(side)
        row = delatin_vs_tri(img, int(round(0.01 * img.size)), 1 if side > 1024 else
                             cfg.repeats)
        row["jpeg_enc"], _ = best_time(lambda: jpeg_encode(img, 30), cfg.repeats)
        by_size.append((side, row))
        print(f"  speed {side}: {row}", file=sys.stderr)
    count_side = cfg.speed_sides[min(1, len(cfg.speed_sides) - 1)]
    img = tiled_camera(count_side)
    by_count = [(d, delatin_vs_tri(img, int(round(d * img.size)), cfg.repeats))
                for d in cfg.speed_densities]
    plot_speed(by_size, by_count, count_side, DOCS / "speed-scaling.png")
    return {"codecs": speeds, "by_size": by_size, "by_count": by_count,
            "count_side": count_side}


def plot_speed(by_size, by_count, count_side, path):
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    px = [s * s for s, _ in by_size]
    for key, label in (("tri_enc", ".tri encode"), ("tri_dec", ".tri decode"),
                       ("delatin", "pydelatin refine"), ("jpeg_enc", "JPEG q30 encode")):
        a.plot(px, [r[key] for _, r in by_size], "o-", label=label)
    a.set_title("1% of the pixels, camera tiled (512..4096 a side)")
    a.set_xlabel("pixels")
    pts = [r["tri_points"] for _, r in by_count]
    for key, label in (("tri_enc", ".tri encode"), ("tri_dec", ".tri decode"),
                       ("delatin", "pydelatin refine")):
        b.plot(pts, [r[key] for _, r in by_count], "o-", label=label)
    b.set_title(f"camera tiled to {count_side}x{count_side}")
    b.set_xlabel("points")
    for ax in (a, b):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylabel("seconds")
    finish_plot(fig, (a, b), path)


# ------------------------------------------------------------------- error-bounded

def lerc_codec(grid, e):
    data = imagecodecs.lerc_encode(grid, level=e)
    return data, imagecodecs.lerc_decode(data)


def sz3_codec(grid, e):
    data = imagecodecs.sz3_encode(grid, mode="abs", abs=e)
    return data, imagecodecs.sz3_decode(data, shape=grid.shape, dtype=grid.dtype)


def zfp_codec(grid, e):
    data = imagecodecs.zfp_encode(grid, level=e, mode="accuracy")
    return data, imagecodecs.zfp_decode(data)


def jpegls_codec(grid, e):
    """Near-lossless JPEG-LS on integer grids, shifted to uint16 (``near`` = floor(E))."""
    if not np.array_equal(grid, np.round(grid)) or grid.max() - grid.min() > 65535:
        return None, None
    lo = grid.min()
    shifted = (grid - lo).astype(np.uint16)
    data = imagecodecs.jpegls_encode(shifted, level=int(e))
    return data, imagecodecs.jpegls_decode(data).astype(np.float64) + lo


BOUNDED_PEERS = {"LERC": (lerc_codec, imagecodecs.LERC),
                 "SZ3": (sz3_codec, imagecodecs.SZ3),
                 "ZFP (accuracy)": (zfp_codec, imagecodecs.ZFP),
                 "JPEG-LS near": (jpegls_codec, imagecodecs.JPEGLS)}


def bounded_entry(data, decoded, grid, e, seconds=None, points=None):
    if data is None:
        return {"bytes": None, "note": "n/a (non-integer grid)"}
    err = float(np.abs(np.asarray(decoded, np.float64) - grid).max())
    return {"bytes": len(data), "max_err": err, "ok": err <= e, "seconds": seconds,
            "points": points}


def run_bounded(grids, bounds, log):
    """Bytes to keep every sample within E, with the bound checked on the decoded data."""
    rows = []
    for item in grids:
        grid = item.array.astype(np.float64)
        for e in bounds:
            entry = {"item": item, "E": e, "codecs": {}}
            for metric in (codec.DEFAULT_METRIC, "MAE"):
                t0 = time.perf_counter()
                data, decoded = tri_roundtrip(item, metric=metric, max_error=e)
                entry["codecs"][tri_label(metric)] = bounded_entry(
                    data, decoded, grid, e, time.perf_counter() - t0,
                    codec.read_info(data)["points"])
            for name, (fn, available) in BOUNDED_PEERS.items():
                if not available.available:
                    entry["codecs"][name] = {"bytes": None, "note": "not available"}
                    continue
                data, decoded = fn(item.array, e)
                entry["codecs"][name] = bounded_entry(data, decoded, grid, e)
            for name, c in entry["codecs"].items():
                if c.get("ok") is False:
                    log.append(f"{name} violated the bound E={e} on {item.name}: "
                               f"max error {c['max_err']:g}")
            rows.append(entry)
            print(f"  bounded {item.name} E={e}", file=sys.stderr)
        check_monotone_points(rows, item, log)
    return rows


def check_monotone_points(rows, item, log):
    """A looser bound should never need more points; log where it does."""
    entries = sorted((r for r in rows if r["item"] is item), key=lambda r: r["E"])
    for name in entries[0]["codecs"] if entries else ():
        points = [(r["E"], r["codecs"][name].get("points")) for r in entries]
        for (e1, p1), (e2, p2) in zip(points, points[1:]):
            if p1 is not None and p2 is not None and p2 > p1:
                log.append(f"{name} on {item.name}: `max_error={e2:g}` needs more points "
                           f"({p2}) than `max_error={e1:g}` ({p1})")


# ----------------------------------------------------------------------------- visual

def fit_quality(item, name, budget, settings):
    """The highest setting whose file fits ``budget`` bytes, by bisection on settings.

    Falls back to the lowest setting (the codec's smallest file) when nothing fits.
    """
    lo, hi = 0, len(settings) - 1
    best = None
    while lo <= hi:
        mid = (lo + hi) // 2
        data, decoded = peer_roundtrip(item, name, settings[mid])
        if len(data) <= budget:
            best, lo = (data, decoded, settings[mid]), mid + 1
        else:
            hi = mid - 1
    if best is None:
        data, decoded = peer_roundtrip(item, name, settings[0])
        best = (data, decoded, settings[0])
    return best


def run_visual(item, metric):
    """Centre crops at equal file size, and the .tri mesh over the whole picture."""
    budget = bytes_for(item, VISUAL_BPP)
    tri, tri_dec = tri_roundtrip(item, metric=metric, max_bytes=budget)
    panels = [("original", item.array, None), (tri_label(metric), tri_dec, len(tri))]
    for name, settings in (("JPEG", range(1, 101)), ("WebP", range(0, 101)),
                           ("AVIF", range(0, 101))):
        data, decoded, s = fit_quality(item, name, budget, list(settings))
        panels.append((f"{name} q{s}", decoded, len(data)))
    h, w = item.array.shape[:2]
    y0, x0 = h // 4, w // 4
    fig, axes = plt.subplots(2, 3, figsize=(12, 8.4))
    cmap = "gray" if item.kind != "rgb" else None
    for ax, (label, img, nbytes) in zip(axes.flat, panels):
        ax.imshow(img[y0:y0 + h // 2, x0:x0 + w // 2], cmap=cmap, vmin=0, vmax=255)
        if nbytes is not None:
            label += (f"\n{nbytes} B, {8 * nbytes / item.pixels:.3f} bpp, "
                      f"{quality(item, img)['psnr']:.2f} dB")
        ax.set_title(label, fontsize=9)
        ax.axis("off")
    points, _, triangles = codec.decode_mesh(tri)
    ax = axes.flat[-1]
    ax.imshow(item.array, cmap=cmap, vmin=0, vmax=255)
    ax.triplot(points[:, 0], points[:, 1], triangles, lw=0.25, color="yellow")
    ax.set_title(f".tri mesh: {len(points)} points", fontsize=9)
    ax.axis("off")
    fig.suptitle(f"{item.name}: centre crop at {VISUAL_BPP} bpp (budget {budget} bytes)")
    fig.tight_layout()
    fig.savefig(DOCS / f"visual-{item.name}.png", dpi=110)
    plt.close(fig)
    return [(label, nbytes) for label, _, nbytes in panels[1:]]


# ----------------------------------------------------------------------------- report

def fmt_db(value):
    return "-" if value is None or not np.isfinite(value) else f"{value:.2f}"


def md_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def rate_table(results):
    rows = []
    for res in results:
        item = res["item"]
        measures = [("psnr", "luma" if item.kind == "rgb" else "gray")]
        if item.kind == "grid":
            measures = [("psnr", "grid, peak = range")]
        if item.kind == "rgb":
            measures.append(("psnr_rgb", "RGB"))
        for key, label in measures:
            for c in res["curves"]:
                vals = [at_rate(c.bpp, getattr(c, key), r) for r in TABLE_RATES]
                rows.append([item.name, c.codec, label] + [fmt_db(v) for v in vals])
    return md_table(["image", "codec", "PSNR on"] + [f"{r:.2f}" for r in TABLE_RATES], rows)


def probe_table(results):
    header = ["image"] + list(codec.METRICS) + ["best"]
    rows = [[r["item"].name] + [f"{r['scores'][m]:.2f}" for m in codec.METRICS]
            + [r["best"]] for r in results]
    return md_table(header, rows)


def tiny_table(results):
    rows = []
    for r in results:
        item = r["item"]
        nbytes, q = r["tiny"]
        row = [item.name, f"{nbytes} B = {8 * nbytes / item.pixels:.3f} bpp, {q:.2f} dB"]
        for name in PEER_ENCODERS:
            b, q2 = r["smallest"][name]
            row.append(f"{b} B = {8 * b / item.pixels:.3f} bpp, {q2:.2f} dB")
        rows.append(row)
    return md_table(["image", f".tri best metric, max_bytes at {TINY_BPP} bpp"]
                    + [f"{n} smallest file" for n in PEER_ENCODERS], rows)


def progressive_cell(value):
    if value is None:
        return "error"
    return f"blank ({-value:.1f})" if value < 0 else f"{value:.1f}"


def progressive_table(prog):
    header = ["codec (whole file)"] + [str(n) for n in prog["counts"]] + ["whole file"]
    rows = [[f"{k} ({prog['sizes'][k]} B)"] + [progressive_cell(v) for v in vals]
            + [progressive_cell(prog["whole"][k])] for k, vals in prog["rows"].items()]
    return md_table(header, rows)


def speed_tables(speed):
    jpeg_enc, jpeg_dec, _ = speed["codecs"]["JPEG q30"]
    rows = [[name, f"{e * 1e3:.1f}", f"{e / jpeg_enc:.1f}", f"{d * 1e3:.1f}",
             f"{d / jpeg_dec:.1f}", f"{bpp:.3f}"] for name, (e, d, bpp) in speed["codecs"].items()]
    t1 = md_table(["codec", "encode ms", "encode / JPEG", "decode ms", "decode / JPEG",
                   "bpp"], rows)
    rows = [[f"{s}x{s}", r["tri_points"], r["delatin_points"], f"{r['tri_enc']:.3f}",
             f"{r['delatin']:.3f}", f"{r['tri_enc'] / r['delatin']:.1f}",
             f"{r['tri_dec']:.3f}", f"{r['jpeg_enc']:.3f}"] for s, r in speed["by_size"]]
    t2 = md_table(["size", ".tri points", "pydelatin vertices", ".tri encode s",
                   "pydelatin s", "ratio", ".tri decode s", "JPEG encode s"], rows)
    rows = [[f"{d:.2%}", r["tri_points"], r["delatin_points"], f"{r['tri_enc']:.3f}",
             f"{r['delatin']:.3f}", f"{r['tri_enc'] / r['delatin']:.1f}",
             f"{r['tri_dec']:.3f}"] for d, r in speed["by_count"]]
    t3 = md_table(["density", ".tri points", "pydelatin vertices", ".tri encode s",
                   "pydelatin s", "ratio", ".tri decode s"], rows)
    return t1, t2, t3


def bounded_table(rows):
    names = list(rows[0]["codecs"]) if rows else []
    out = []
    for entry in rows:
        item = entry["item"]
        cells = [item.name, f"{entry['E']:g}"]
        for name in names:
            c = entry["codecs"][name]
            if c["bytes"] is None:
                cells.append(c["note"])
                continue
            cell = f"{c['bytes'] / 1000:.1f} KB"
            if c.get("points") is not None:
                cell += f", {c['points'] / item.pixels:.1%} pts, {c['seconds']:.1f} s"
            cell += "" if c["ok"] else f" **bound violated ({c['max_err']:g})**"
            cells.append(cell)
        out.append(cells)
    return md_table(["grid", "E"] + names, out)


def wins_losses(results, bounded, prog):
    """Sentences computed from the tables: where .tri is ahead and where it is behind."""
    lines = []
    for rate in TABLE_RATES:
        parts = []
        for peer in PEER_ENCODERS:
            gaps = []
            for r in results:
                tri = max(filter(None, (at_rate(c.bpp, c.psnr, rate) for c in r["curves"]
                                        if c.codec.startswith(".tri"))), default=None)
                other = [at_rate(c.bpp, c.psnr, rate) for c in r["curves"] if c.codec == peer]
                if tri is not None and other and other[0] is not None:
                    gaps.append(tri - other[0])
            unreachable = sum(1 for r in results for c in r["curves"]
                              if c.codec == peer and at_rate(c.bpp, c.psnr, rate) is None)
            if gaps:
                wins = sum(g > 0 for g in gaps)
                parts.append(f"{peer}: ahead on {wins}/{len(gaps)} (mean {np.mean(gaps):+.2f}"
                             f" dB, range {min(gaps):+.2f}..{max(gaps):+.2f})")
            if unreachable:
                parts.append(f"{peer} cannot reach it on {unreachable} image(s)")
        lines.append(f"- **{rate:.2f} bpp** (.tri = better of its two curves): "
                     + "; ".join(parts) + ".")
    for entry in bounded:
        tri = {k: v for k, v in entry["codecs"].items() if k.startswith(".tri")}
        peers = {k: v for k, v in entry["codecs"].items()
                 if not k.startswith(".tri") and v["bytes"] is not None and v["ok"]}
        if not peers:
            continue
        best_tri = min(tri, key=lambda k: tri[k]["bytes"])
        best_peer = min(peers, key=lambda k: peers[k]["bytes"])
        ratio = tri[best_tri]["bytes"] / peers[best_peer]["bytes"]
        lines.append(f"- **{entry['item'].name}, E = {entry['E']:g}**: smallest .tri "
                     f"({best_tri}) is {ratio:.2f}x the smallest peer ({best_peer}, "
                     f"{peers[best_peer]['bytes']} B); .tri is "
                     f"{'smaller' if ratio < 1 else 'larger'}.")
    for p in prog:
        ahead = [n for n, t, j in zip(p["counts"], p["rows"][".tri"],
                                      p["rows"]["progressive JPEG q75"])
                 if j is None or j < 0 or t > j]
        lines.append(f"- **progressive, {p['item'].name}**: .tri shows the better picture "
                     f"at {len(ahead)} of {len(p['counts'])} truncation points "
                     f"(byte counts {', '.join(map(str, ahead)) or 'none'}).")
    return "\n".join(lines)


def write_report(cfg, results, prog, speed, bounded, visual, log, runtime, command):
    """The Markdown fragment; ``runtime`` is (total seconds, JIT warm-up seconds)."""
    t1, t2, t3 = speed_tables(speed)
    sweeps = "; ".join(f"{k} {SETTING_NAMES[k]} {', '.join(map(str, v))}"
                       for k, v in cfg.peer_sweeps.items())
    dens = ", ".join(f"{d:.3%}" for d in cfg.densities)
    sections = [
        "## Rate-distortion and speed",
        f"Generated by `{command}` ({'quick' if cfg.quick else 'full'} mode, "
        f"{runtime[0]:.0f} s, of which {runtime[1]:.0f} s compiling the codec's numba "
        f"kernels). Codec measured: {codec_identity()}. All sizes are whole files, headers included; every "
        "number comes from this run.",
        "### Method",
        "\n".join([
            f"- Images: {', '.join(r['item'].name for r in results)}. Colour pictures are "
            "coded in RGB by every codec (Pillow defaults, i.e. 4:2:0 chroma for JPEG, "
            "WebP, AVIF); quality is measured on BT.601 luma (float, unrounded) and over "
            "all RGB samples. Every codec's output is 8-bit.",
            "- Elevation grids: .tri codes the float32 grid; the raster codecs get the "
            "linear map of [min, max] onto 8-bit gray (rounded) and their output is mapped "
            "back. PSNR uses peak = data range, SSIM data_range = range. The 8-bit map "
            "alone caps the raster codecs near 59 dB on jacksboro, far above the rates "
            "tabled.",
            f"- .tri: `codec.encode(density=d)` for d in {dens} (extended below 0.2% so the "
            "curve reaches 0.03 bpp), with the default metric and with the best metric. "
            f"Best = highest PSNR over all {len(codec.METRICS)} metrics at equal size "
            f"({PROBE_BPP} bpp, interpolated between two encodes per metric, made without "
            "vertex relocation: `effort=0`). The curves use the default "
            f"`effort={codec.encoder.DEFAULT_EFFORT}`.",
            f"- Peers: {sweeps}. JPEG with `optimize=True`; JPEG 2000 is a JP2 file with "
            "the irreversible 9/7 wavelet and `quality_mode=\"rates\"`; WebP and AVIF "
            "Pillow defaults otherwise.",
            "- PSNR at a rate is linear interpolation on each codec's sweep, keeping only "
            "points no lower-rate point beats; \"-\" = the sweep does not reach that rate.",
        ]),
        "### PSNR (dB) at fixed rates (bits per pixel)",
        rate_table(results),
        "Plots: " + ", ".join(f"`docs/rd-{r['item'].name}.png`" for r in results) + ".",
        f"### Tiny files: .tri at {TINY_BPP} bpp vs each raster codec's smallest file",
        "Smallest file = lowest setting (JPEG q1, WebP q0, AVIF q0, JPEG 2000 at "
        "0.001 bpp target); PSNR as above (luma for colour).",
        tiny_table(results),
        f"### Metric probe (PSNR at {PROBE_BPP} bpp, interpolated in bytes)",
        probe_table(results),
        "### Progressive: PSNR (dB) after the first N bytes",
        "Truncation points are the .tri level boundaries. The .tri file is encoded with "
        "`max_bytes` = the size of the progressive JPEG (q75, `optimize=True`); JPEG "
        "2000 has 6 quality layers at 1/32..1 of that size. \"error\" = the decoder "
        "raised an error; \"blank\" = it returned a constant picture (PSNR in brackets).",
    ]
    for p in prog:
        sections += [f"**{p['item'].name}**", progressive_table(p)]
    sections += [
        "### Speed",
        f"Fastest of {cfg.repeats} runs, camera 512x512, one process. Ratios are to JPEG "
        "in the same run; absolute times vary with the machine's load.",
        t1,
        "Refinement against pydelatin at equal point counts "
        "(`pydelatin.Delatin(img, max_triangles=2n)`; the .tri time is the whole "
        "`codec.encode(points=n, effort=0)`, i.e. refinement plus writing the file, "
        "without vertex relocation, so it overstates .tri's refinement). Size scaling, "
        "1% of the pixels:",
        t2,
        f"Point-count scaling, camera tiled to {speed['count_side']}x"
        f"{speed['count_side']}:",
        t3,
        "Plot: `docs/speed-scaling.png`.",
        "### Error-bounded coding of elevation grids",
        "Bytes to keep every sample within E of the original; the bound is checked on the "
        "decoded data for every codec. .tri uses `max_error=E` with the default metric "
        "and with MAE (pts = points as a share of the pixels, s = encode+decode time). "
        "LERC `level=E`, SZ3 `mode=\"abs\"`, ZFP fixed-accuracy `level=E`, JPEG-LS "
        "`level=floor(E)` (near) on the integer grid shifted to uint16. SZ3's stream does "
        "not store shape or dtype (needed to decode); the other sizes are whole files.",
        bounded_table(bounded),
        "### Visual comparison at equal file size",
        f"Centre crop (half the width and height) at {VISUAL_BPP} bpp: each raster codec "
        "at the highest quality whose file fits the budget (its smallest file if none "
        "fits); .tri with the image's best metric and `max_bytes`.",
        "\n".join(f"- `docs/visual-{name}.png`: " + ", ".join(
            f"{label} {nbytes} B" for label, nbytes in entries)
            for name, entries in visual.items()),
        "### Where .tri wins / loses",
        "Computed from the tables above (difference in PSNR, .tri minus peer, over the "
        "images where both reach the rate):",
        wins_losses(results, bounded, prog),
        "### Checks on the codec",
        "Checked in every run: files from `max_bytes` fit; each level prefix decodes to "
        "exactly its level count; every codec's decoded grid is within E; a looser "
        "`max_error` never needs more points; adding a level never lowers PSNR. "
        "Findings:",
        "\n".join(f"- {line}" for line in log) if log else "- none.",
    ]
    return "\n\n".join(sections) + "\n"


# ------------------------------------------------------------------------------- main

def settings(quick):
    if quick:
        return Settings(True, ("camera", "jacksboro"), np.geomspace(0.0007, 0.04, 5),
                        QUICK_SWEEPS, (20,), (256, 512), (0.003, 0.01, 0.03),
                        ("camera",), ("camera",), 2)
    return Settings(False, ("camera", "astronaut", "coffee", "moon", "jacksboro",
                            "astronaut-gray", "coffee-gray"),
                    np.geomspace(0.0005, 0.1, 12), FULL_SWEEPS, (1, 5, 20),
                    (512, 1024, 2048, 4096), (0.001, 0.003, 0.01, 0.03, 0.1),
                    ("camera", "astronaut"), ("camera", "astronaut"), 3)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="fewer images, rates and sizes (under 2 minutes on 2 cores)")
    parser.add_argument("--images", type=pathlib.Path,
                        help="folder of extra pictures (PNG, JPEG, ...) for the RD sweeps")
    parser.add_argument("--grids", type=pathlib.Path,
                        help="folder of extra elevation grids (.npy, TIFF)")
    parser.add_argument("--output", type=pathlib.Path, default=DOCS / "bench_rd.md",
                        help="where to write the Markdown fragment")
    return parser.parse_args(argv)


def codec_identity():
    """Which codec was measured: its folder, a hash of its sources, and the repo state."""
    src = pathlib.Path(codec.__file__).resolve().parent
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(src.glob("*.py"))))
    text = f"`{src}` (sha256 of its .py files {digest.hexdigest()[:12]})"
    if src.parent == ROOT:
        git = ["git", "-C", str(ROOT)]
        head = subprocess.run(git + ["rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
        dirty = subprocess.run(git + ["status", "--porcelain", "codec"], capture_output=True,
                               text=True).stdout.strip()
        text += f", commit {head}" + (" with uncommitted changes" if dirty else "")
    return text


def warm_up():
    """Compile the codec's numba kernels (recompiled whenever codec/ changes) so that no
    measurement below pays for it; returns the seconds it took."""
    t0 = time.perf_counter()
    tiny = skdata.astronaut()[:64, :64]
    for arr in (tiny[:, :, 0], tiny, tiny[:, :, 0].astype(np.float32)):
        quiet_decode(codec.encode(arr, density=0.05, max_error=40.0))
        quiet_decode(codec.encode(arr, density=0.05, max_bytes=200))
    return time.perf_counter() - t0


def main(argv=None):
    args = parse_args(argv)
    cfg = settings(args.quick)
    command = "python tools/bench_rd.py" + (" --quick" if args.quick else "")
    DOCS.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    warm = warm_up()
    print(f"  JIT warm-up {warm:.1f} s", file=sys.stderr)
    log = []
    images = builtin_images(cfg.images)
    if args.images:
        images += folder_images(args.images)
    grids = [i for i in images if i.kind == "grid"]
    if args.grids:
        extra = folder_grids(args.grids)
        images += extra
        grids += extra
    by_name = {i.name: i for i in images}
    results = run_rd(images, cfg, log)
    best = {r["item"].name: r["best"] for r in results}
    prog = [run_progressive(by_name[n], log) for n in cfg.progressive_images]
    print("  progressive done", file=sys.stderr)
    speed = run_speed(cfg)
    bounded = run_bounded(grids, cfg.bounds, log)
    visual = {n: run_visual(by_name[n], best[n]) for n in cfg.visual_images}
    report = write_report(cfg, results, prog, speed, bounded, visual, log,
                          (time.perf_counter() - t0, warm), command)
    args.output.write_text(report)
    print(f"wrote {args.output} in {time.perf_counter() - t0:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
