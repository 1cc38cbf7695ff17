"""Rate-distortion of whole files: .tri against JPEG, WebP, JPEG 2000, AVIF and downscaling.

Every number is measured in this run through the public `codec` API and Pillow; nothing
about the .tri format is assumed. At every rate tabled, the downscale strategy of web
pages (`bench_common.DownscalePeer`) is a peer beside the full-resolution codecs. Writes
``docs/bench_rd.md`` (a fragment that ``tools/bench.sh`` folds into
``docs/benchmarks.md``) and the figures ``docs/rd-*.png`` and ``docs/visual-*.png``.

Usage: ``python tools/bench_rd.py [--quick] [--images DIR] [--grids DIR]``.
"""
import argparse
import pathlib
import time
from dataclasses import dataclass, field

import matplotlib.pyplot as plt
import numpy as np

import bench_common as bc
from bench_common import codec

TABLE_RATES = (0.03, 0.05, 0.10, 0.15, 0.25, 0.50)
PROBE_BPP = 0.10
VISUAL_BPP = 0.10
TINY_BPP = 0.03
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
DOWNSCALE = "downscale best"


@dataclass
class Settings:
    """What a run measures; ``--quick`` shrinks every sweep."""
    quick: bool
    images: tuple
    densities: np.ndarray
    peer_sweeps: dict
    factors: tuple
    visual_images: tuple


def settings(quick):
    if quick:
        return Settings(True, ("camera",), np.geomspace(0.0008, 0.02, 4),
                        QUICK_SWEEPS, bc.DownscalePeer.QUICK_FACTORS, ("camera",))
    return Settings(False, ("camera", "astronaut", "coffee", "moon", "jacksboro",
                            "astronaut-gray", "coffee-gray"),
                    np.geomspace(0.0005, 0.1, 12), FULL_SWEEPS, bc.DownscalePeer.FACTORS,
                    ("camera", "astronaut"))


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


# ------------------------------------------------------------------- rate-distortion

def tri_curve(item, metric, densities):
    curve = Curve(bc.tri_label(metric))
    for d in densities:
        data, decoded = bc.tri_roundtrip(item, metric=metric, density=float(d))
        curve.add(len(data), item, bc.quality(item, decoded))
    return curve


def peer_curve(item, name, sweep):
    curve = Curve(name)
    for s in sweep:
        data, decoded = bc.peer_roundtrip(item, name, s)
        curve.add(len(data), item, bc.quality(item, decoded))
    return curve


def probe_metrics(item):
    """PSNR of every metric at the same file size (PROBE_BPP), interpolated.

    Each metric is encoded at a point count guessed from about 24 bits a point, then
    once more with the count scaled to the byte budget; PSNR is interpolated linearly in
    bytes between the two files. (``max_bytes`` would hit the budget exactly but costs
    several times as much.)
    """
    budget = bc.bytes_for(item, PROBE_BPP)
    first = max(8, int(budget / 3))
    scores = {}
    for metric in codec.METRICS:  # without relocation, which would cost 24 slow encodes
        data, decoded = bc.tri_roundtrip(item, metric=metric, points=first, effort=0)
        second = max(8, int(first * budget / len(data)))
        data2, decoded2 = bc.tri_roundtrip(item, metric=metric, points=second, effort=0)
        sizes = [len(data), len(data2)]
        values = [bc.quality(item, decoded, ssim=False)["psnr"],
                  bc.quality(item, decoded2, ssim=False)["psnr"]]
        if sizes[0] == sizes[1]:
            scores[metric] = values[1]
        else:
            slope = (values[1] - values[0]) / (sizes[1] - sizes[0])
            scores[metric] = values[1] + slope * (budget - sizes[1])
    return scores


def plot_rd(item, curves, downscale, path):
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
        rates = [r for r, d in downscale.items() if d is not None]
        ax.plot(rates, [downscale[r].get(key, np.nan) for r in rates], "s:", color="k",
                label=DOWNSCALE, ms=4)
        ax.set_xscale("log")
        ax.set_xlabel("bits per pixel (whole file)")
        ax.set_ylabel(label)
    fig.suptitle(f"{item.name} {item.size} ({item.kind})")
    bc.finish_plot(fig, axes[:1], path)


def smallest_peer_files(item):
    """Each raster codec's smallest file over its sweep range (lowest setting)."""
    lowest = {"JPEG": 1, "WebP": 0, "JPEG 2000": 0.001, "AVIF": 0}
    out = {}
    for name, setting in lowest.items():
        data, decoded = bc.peer_roundtrip(item, name, setting)
        out[name] = (len(data), bc.quality(item, decoded, ssim=False)["psnr"])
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
        peer = bc.DownscalePeer(item, cfg.factors)
        downscale = {r: peer.best(bc.bytes_for(item, r)) for r in TABLE_RATES}
        tiny_budget = bc.bytes_for(item, TINY_BPP)
        tiny, tiny_dec = bc.tri_roundtrip(item, metric=best, max_bytes=tiny_budget)
        if len(tiny) > tiny_budget:
            log.append(f"`max_bytes={tiny_budget}` returned {len(tiny)} bytes ({item.name})")
        results.append({"item": item, "curves": curves, "best": best, "scores": scores,
                        "downscale": downscale, "peer": peer,
                        "tiny": (len(tiny), bc.quality(item, tiny_dec)["psnr"]),
                        "smallest": smallest_peer_files(item)})
        plot_rd(item, curves, downscale, bc.DOCS / f"rd-{item.name}.png")
        bc.log(f"rd {item.name}: {time.perf_counter() - t0:.1f} s")
    return results


def tri_at(result, rate, key="psnr"):
    """The better of the .tri curves at ``rate``, or None."""
    return max(filter(None, (bc.at_rate(c.bpp, getattr(c, key), rate)
                             for c in result["curves"] if c.codec.startswith(".tri"))),
               default=None)


# ----------------------------------------------------------------------------- visual

def run_visual(item, metric, peer):
    """Centre crops at equal file size, and the .tri mesh over the whole picture."""
    budget = bc.bytes_for(item, VISUAL_BPP)
    tri, tri_dec = bc.tri_roundtrip(item, metric=metric, max_bytes=budget)
    panels = [("original", item.array, None), (bc.tri_label(metric), tri_dec, len(tri))]
    for name in ("JPEG", "WebP", "AVIF"):
        fit = bc.best_fit(lambda q: bc.PEER_ENCODERS[name](item.raster, q),
                          bc.QUALITIES[name], budget)
        s = fit[0] if fit else bc.QUALITIES[name][0]  # its smallest file if none fits
        data, decoded = bc.peer_roundtrip(item, name, s)
        panels.append((f"{name} q{s}", decoded, len(data)))
    down = peer.best(budget)
    if down is not None:
        panels.append((f"{DOWNSCALE}: {down['label']}", down["shown"], down["bytes"]))
    h, w = item.array.shape[:2]
    y0, x0 = h // 4, w // 4
    fig, axes = plt.subplots(2, 4, figsize=(16, 8.4))
    cmap = "gray" if item.kind != "rgb" else None
    for ax in axes.flat:
        ax.axis("off")
    for ax, (label, img, nbytes) in zip(axes.flat, panels):
        ax.imshow(np.asarray(img)[y0:y0 + h // 2, x0:x0 + w // 2].astype(item.array.dtype),
                  cmap=cmap, vmin=0, vmax=255)
        if nbytes is not None:
            label += (f"\n{nbytes} B, {8 * nbytes / item.pixels:.3f} bpp, "
                      f"{bc.quality(item, img, ssim=False)['psnr']:.2f} dB")
        ax.set_title(label, fontsize=9)
    points, _, triangles = codec.decode_mesh(tri)
    ax = axes.flat[-1]
    ax.imshow(item.array, cmap=cmap, vmin=0, vmax=255)
    ax.triplot(points[:, 0], points[:, 1], triangles, lw=0.25, color="yellow")
    ax.set_title(f".tri mesh: {len(points)} points", fontsize=9)
    fig.suptitle(f"{item.name}: centre crop at {VISUAL_BPP} bpp (budget {budget} bytes)")
    fig.tight_layout()
    fig.savefig(bc.DOCS / f"visual-{item.name}.png", dpi=110)
    plt.close(fig)
    return [(label, nbytes) for label, _, nbytes in panels[1:]]


# ----------------------------------------------------------------------------- report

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
                vals = [bc.at_rate(c.bpp, getattr(c, key), r) for r in TABLE_RATES]
                rows.append([item.name, c.codec, label] + [bc.fmt_db(v) for v in vals])
            down = [res["downscale"][r] for r in TABLE_RATES]
            rows.append([item.name, DOWNSCALE, label]
                        + [bc.fmt_db(d and d[key]) for d in down])
    return bc.md_table(["image", "codec", "PSNR on"] + [f"{r:.2f}" for r in TABLE_RATES],
                       rows)


def downscale_table(results):
    """The downscale strategy's winner at each rate, and .tri's lead over it."""
    rows = []
    for res in results:
        cells = [res["item"].name]
        for r in TABLE_RATES:
            d, tri = res["downscale"][r], tri_at(res, r)
            if d is None:
                cells.append("nothing fits")
                continue
            gap = f", .tri {tri - d['psnr']:+.2f}" if tri is not None else ""
            cells.append(f"{d['psnr']:.2f} / {d['ssim']:.3f} ({d['label']}, "
                         f"{d['bytes']} B){gap}")
        rows.append(cells)
    return bc.md_table(["image"] + [f"{r:.2f} bpp" for r in TABLE_RATES], rows)


def probe_table(results):
    header = ["image"] + list(codec.METRICS) + ["best"]
    rows = [[r["item"].name] + [f"{r['scores'][m]:.2f}" for m in codec.METRICS]
            + [r["best"]] for r in results]
    return bc.md_table(header, rows)


def tiny_table(results):
    rows = []
    for r in results:
        item = r["item"]
        nbytes, q = r["tiny"]
        row = [item.name, f"{nbytes} B = {8 * nbytes / item.pixels:.3f} bpp, {q:.2f} dB"]
        d = r["downscale"][TINY_BPP]
        row.append("nothing fits" if d is None else
                   f"{d['bytes']} B, {d['psnr']:.2f} dB ({d['label']})")
        for name in bc.PEER_ENCODERS:
            b, q2 = r["smallest"][name]
            row.append(f"{b} B = {8 * b / item.pixels:.3f} bpp, {q2:.2f} dB")
        rows.append(row)
    return bc.md_table(["image", f".tri best metric, max_bytes at {TINY_BPP} bpp",
                        f"{DOWNSCALE} at {TINY_BPP} bpp"]
                       + [f"{n} smallest file" for n in bc.PEER_ENCODERS], rows)


def wins_losses(results):
    """Sentences computed from the tables: where .tri is ahead and where it is behind."""
    lines = []
    for rate in TABLE_RATES:
        parts = []
        for peer in list(bc.PEER_ENCODERS) + [DOWNSCALE]:
            gaps, unreachable = [], 0
            for r in results:
                if peer == DOWNSCALE:
                    other = r["downscale"][rate] and r["downscale"][rate]["psnr"]
                else:
                    c = next(c for c in r["curves"] if c.codec == peer)
                    other = bc.at_rate(c.bpp, c.psnr, rate)
                tri = tri_at(r, rate)
                if other is None:
                    unreachable += 1
                elif tri is not None:
                    gaps.append(tri - other)
            if gaps:
                wins = sum(g > 0 for g in gaps)
                parts.append(f"{peer}: ahead on {wins}/{len(gaps)} (mean {np.mean(gaps):+.2f}"
                             f" dB, range {min(gaps):+.2f}..{max(gaps):+.2f})")
            if unreachable:
                parts.append(f"{peer} cannot reach it on {unreachable} image(s)")
        lines.append(f"- **{rate:.2f} bpp** (.tri = better of its two curves): "
                     + "; ".join(parts) + ".")
    return "\n".join(lines)


def write_report(cfg, results, visual, log, runtime, command):
    """The Markdown fragment; ``runtime`` is (total seconds, JIT warm-up seconds)."""
    sweeps = "; ".join(f"{k} {SETTING_NAMES[k]} {', '.join(map(str, v))}"
                       for k, v in cfg.peer_sweeps.items())
    dens = ", ".join(f"{d:.3%}" for d in cfg.densities)
    sections = [
        "## Rate-distortion of whole files",
        f"Generated by `{command}` ({'quick' if cfg.quick else 'full'} mode, "
        f"{runtime[0]:.0f} s, of which {runtime[1]:.0f} s compiling the codec's numba "
        f"kernels). Codec measured: {bc.codec_identity()}. All sizes are whole files, "
        "headers included; every number comes from this run.",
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
            "vertex relocation: `effort=0`). The curves use the default effort.",
            f"- Peers: {sweeps}. JPEG with `optimize=True`; JPEG 2000 is a JP2 file with "
            "the irreversible 9/7 wavelet and `quality_mode=\"rates\"`; WebP and AVIF "
            "Pillow defaults otherwise.",
            f"- {DOWNSCALE}: what web pages do for small files. The picture is downscaled "
            f"by each factor of {', '.join(map(str, cfg.factors))} (Lanczos), coded with "
            f"{', '.join(bc.DownscalePeer.CODECS)} at the highest quality whose whole file "
            "fits the budget of the rate, decoded and upscaled back (bicubic and Lanczos); "
            "the best PSNR of all wins, and the tables say which.",
            "- PSNR at a rate is linear interpolation on each codec's sweep, keeping only "
            "points no lower-rate point beats; \"-\" = the sweep does not reach that rate. "
            f"The {DOWNSCALE} rows are measured at the rate's exact byte budget.",
        ]),
        "### PSNR (dB) at fixed rates (bits per pixel)",
        rate_table(results),
        "Plots: " + ", ".join(f"`docs/rd-{r['item'].name}.png`" for r in results) + ".",
        "### The downscale strategy at the same rates",
        "PSNR / SSIM of the winner (codec, quality, factor, upscaler, file size) and .tri's "
        "lead over it (the better .tri curve, interpolated).",
        downscale_table(results),
        f"### Tiny files: .tri at {TINY_BPP} bpp vs each raster codec's smallest file",
        "Smallest file = lowest setting (JPEG q1, WebP q0, AVIF q0, JPEG 2000 at "
        "0.001 bpp target), at full resolution; PSNR as above (luma for colour).",
        tiny_table(results),
        f"### Metric probe (PSNR at {PROBE_BPP} bpp, interpolated in bytes)",
        probe_table(results),
        "### Visual comparison at equal file size",
        f"Centre crop (half the width and height) at {VISUAL_BPP} bpp: each raster codec "
        "at the highest quality whose file fits the budget (its smallest file if none "
        f"fits), the {DOWNSCALE} winner; .tri with the image's best metric and "
        "`max_bytes`.",
        "\n".join(f"- `docs/visual-{name}.png`: " + ", ".join(
            f"{label} {nbytes} B" for label, nbytes in entries)
            for name, entries in visual.items()),
        "### Where .tri wins / loses",
        "Computed from the tables above (difference in PSNR, .tri minus peer, over the "
        "images where both reach the rate):",
        wins_losses(results),
        "### Checks on the codec",
        "Checked in every run: files from `max_bytes` fit. Findings:",
        "\n".join(f"- {line}" for line in log) if log else "- none.",
    ]
    return "\n\n".join(sections) + "\n"


# ------------------------------------------------------------------------------- main

def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="camera only, fewer rates and factors (about a minute)")
    parser.add_argument("--images", type=pathlib.Path,
                        help="folder of extra pictures (PNG, JPEG, ...) for the RD sweeps")
    parser.add_argument("--grids", type=pathlib.Path,
                        help="folder of extra elevation grids (.npy, TIFF)")
    parser.add_argument("--output", type=pathlib.Path, default=bc.DOCS / "bench_rd.md",
                        help="where to write the Markdown fragment")
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    cfg = settings(args.quick)
    command = "python tools/bench_rd.py" + (" --quick" if args.quick else "")
    bc.DOCS.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    warm = bc.warm_up()
    bc.log(f"JIT warm-up {warm:.1f} s")
    images = [bc.builtin_image(n) for n in cfg.images]
    if args.images:
        images += bc.folder_images(args.images)
    if args.grids:
        images += bc.folder_grids(args.grids)
    log = []
    results = run_rd(images, cfg, log)
    by_name = {r["item"].name: r for r in results}
    visual = {n: run_visual(by_name[n]["item"], by_name[n]["best"], by_name[n]["peer"])
              for n in cfg.visual_images}
    report = write_report(cfg, results, visual, log,
                          (time.perf_counter() - t0, warm), command)
    args.output.write_text(report)
    print(report)
    bc.log(f"wrote {args.output} in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
