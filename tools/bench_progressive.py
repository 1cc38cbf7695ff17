"""Progressive display and tiny files: .tri prefixes against whole files and the peers.

On camera, astronaut-gray, coffee-gray and their 256x256 downscales, measures what a
viewer shows after k bytes of a .tri file, against:

- a whole .tri file of k bytes (``codec.encode(img, max_bytes=k)``), at many k >= 1 KB,
  and whether the picture ever gets worse as more bytes arrive;
- a progressive JPEG of the same final size truncated at 2, 5, 10, 25 and 50% of its
  bytes;
- the downscale strategy (`bench_common.DownscalePeer`) at 200, 400, 800 bytes and at
  rates up to 0.10 bpp;
- the ThumbHash and BlurHash placeholders at their own sizes;

and single-resolution files (``levels=1``) against the default progressive ones. A prefix
too short for any picture (`codec.TriFormatError`) counts as "nothing shown": a
mid-gray image. Prints the tables, writes ``docs/bench_progressive.md``, the closing
table of issue 10's targets ``docs/bench_targets.md`` and ``docs/progressive-prefixes.png``.

Usage: ``python tools/bench_progressive.py [--quick]``.
"""
import argparse
import time

import matplotlib.pyplot as plt
import numpy as np

import bench_common as bc
from bench_common import codec

FULL_IMAGES = ("camera", "astronaut-gray", "coffee-gray",
               "camera-256", "astronaut-gray-256", "coffee-gray-256")
QUICK_IMAGES = ("camera-256",)
JPEG_QUALITY = 75
FRACTIONS = (0.02, 0.05, 0.10, 0.25, 0.50)
TINY_BYTES = (200, 400, 800)
LOW_RATES = (0.02, 0.03, 0.05, 0.075, 0.10)
LEVEL_RATES = (0.03, 0.05, 0.10, 0.15, 0.25)
PREFIX_FLOOR = 1024  # the prefix target holds from 1 KB on
PREFIX_MARGIN = 1.0  # dB a prefix may be below a whole file of its size
JPEG_MARGIN = 3.0  # dB a .tri prefix should lead a progressive JPEG prefix by


class Run:
    """One image's files and the pictures shown after k bytes, computed once each."""

    def __init__(self, item, factors):
        self.item = item
        self.peer = bc.DownscalePeer(item, factors)
        self.jpeg = bc.jpeg_encode(item.raster, JPEG_QUALITY, progressive=True)
        self.tri = codec.encode(item.array, max_bytes=len(self.jpeg))
        # the largest file that fits len(jpeg) bytes is the one that fits len(tri)
        self._whole = {(len(self.tri), ()): (len(self.tri), self.shown(
            bc.quiet_decode(self.tri), ssim=True))}

    def shown(self, picture, ssim=False):
        """Quality of what a viewer shows: mid-gray when nothing could be decoded."""
        return bc.quality(self.item, bc.blank(self.item) if picture is None else picture,
                          ssim)

    def prefix(self, k, ssim=False):
        return self.shown(bc.tri_prefix(self.tri, k), ssim)

    def jpeg_prefix(self, k):
        return self.shown(bc.truncated_pil(self.jpeg, k, "L"))

    def whole(self, k, **options):
        """``(bytes, quality)`` of a whole .tri file made for a budget of ``k`` bytes, or
        None when the codec cannot make one that small (its ValueError says so)."""
        key = k, tuple(sorted(options.items()))
        if key not in self._whole:
            try:
                data = codec.encode(self.item.array, max_bytes=k, **options)
            except ValueError as err:
                if "max_bytes" not in str(err):
                    raise
                self._whole[key] = None
            else:
                self._whole[key] = len(data), self.shown(bc.quiet_decode(data), ssim=True)
        return self._whole[key]


def dense_counts(total, n):
    """About ``n`` byte counts from 16 to ``total``, geometrically spaced."""
    return sorted({int(round(c)) for c in np.geomspace(16, total, n)} | {total})


def whole_counts(total, n):
    """``n`` byte counts from 1 KB to ``total`` for the whole-file comparison."""
    return sorted({int(round(c)) for c in np.geomspace(PREFIX_FLOOR, total, n)})


# ------------------------------------------------------------------------ measurements

def measure_prefixes(run, n_dense, n_whole):
    """Prefix PSNR at many byte counts, drops, and the gap to whole files >= 1 KB."""
    counts = dense_counts(len(run.tri), n_dense)
    psnr = [run.prefix(k)["psnr"] for k in counts]
    drops = [(counts[i - 1], counts[i], psnr[i - 1] - psnr[i])
             for i in range(1, len(counts)) if psnr[i] < psnr[i - 1] - 1e-9]
    gaps = []
    for k in whole_counts(len(run.tri), n_whole):
        nbytes, q = run.whole(k)
        gaps.append((k, nbytes, run.prefix(k)["psnr"], q["psnr"]))
    jpeg_counts = counts[::max(1, len(counts) // 60)]
    jpeg = [run.jpeg_prefix(k)["psnr"] for k in jpeg_counts]
    return {"counts": counts, "psnr": psnr, "drops": drops, "gaps": gaps,
            "jpeg_counts": jpeg_counts, "jpeg": jpeg}


def measure_fractions(run):
    """.tri and progressive JPEG prefixes at FRACTIONS of the JPEG's bytes."""
    rows = []
    for f in FRACTIONS:
        k = int(round(f * len(run.jpeg)))
        rows.append((f, k, run.prefix(k)["psnr"], run.jpeg_prefix(k)["psnr"]))
    return rows


def measure_small(run):
    """Whole .tri files, .tri prefixes and the downscale strategy at small budgets."""
    budgets = [(f"{b} B", b) for b in TINY_BYTES]
    budgets += [(f"{r:.3g} bpp", bc.bytes_for(run.item, r)) for r in LOW_RATES]
    rows = []
    for label, k in budgets:
        nbytes, whole = run.whole(k)
        rows.append((label, k, nbytes, whole, run.prefix(k, ssim=True), run.peer.best(k)))
    return rows


def measure_placeholders(run):
    """ThumbHash and BlurHash against a .tri prefix and a whole .tri of the same size."""
    rows = []
    for name, (digest, picture) in bc.placeholders(run.item).items():
        k = len(digest)
        rows.append((name, k, run.shown(picture, ssim=True), run.prefix(k, ssim=True),
                     run.whole(k)))
    return rows


def measure_levels(run):
    """Single-resolution files (``levels=1``) against the default at LEVEL_RATES; None
    when this codec has no ``levels`` option."""
    rows = []
    for r in LEVEL_RATES:
        k = bc.bytes_for(run.item, r)
        try:
            single = run.whole(k, levels=1)
        except TypeError as err:
            if "levels" not in str(err):
                raise
            return None
        rows.append((r, k, run.whole(k), single))
    return rows


def measure(item, cfg):
    t0 = time.perf_counter()
    run = Run(item, cfg["factors"])
    out = {"item": item, "tri_bytes": len(run.tri), "jpeg_bytes": len(run.jpeg),
           "final": (run.prefix(len(run.tri))["psnr"],
                     run.jpeg_prefix(len(run.jpeg))["psnr"]),
           "prefixes": measure_prefixes(run, cfg["n_dense"], cfg["n_whole"]),
           "fractions": measure_fractions(run),
           "small": measure_small(run),
           "placeholders": measure_placeholders(run),
           "levels": measure_levels(run)}
    bc.log(f"progressive {item.name}: {time.perf_counter() - t0:.0f} s")
    return out


# ----------------------------------------------------------------------------- report

def prefix_table(results):
    rows = []
    for r in results:
        p = r["prefixes"]
        gaps = [(k, whole - pre) for k, _, pre, whole in p["gaps"]]
        worst = max(gaps, key=lambda g: g[1])
        late = [d for d in p["drops"] if d[1] >= PREFIX_FLOOR]
        big = max(p["drops"], key=lambda d: d[2], default=None)
        rows.append([
            f"{r['item'].name} {r['item'].size}", r["tri_bytes"],
            ", ".join(f"{k}: {g:+.2f}" for k, g in gaps),
            f"{worst[1]:+.2f} at {worst[0]} B",
            f"{len(p['drops'])} of {len(p['counts']) - 1} ({len(late)} from 1 KB)",
            "-" if big is None else f"{big[2]:.2f} dB ({big[0]}->{big[1]} B)"])
    return bc.md_table(["image", ".tri bytes", "whole minus prefix (dB) at k bytes",
                        "worst", "steps where PSNR drops", "largest drop"], rows)


def fraction_table(results):
    rows = []
    for r in results:
        for f, k, tri, jpeg in r["fractions"]:
            rows.append([r["item"].name, f"{f:.0%}", k, f"{tri:.2f}", f"{jpeg:.2f}",
                         f"{tri - jpeg:+.2f}"])
    return bc.md_table(["image", "share of the JPEG", "bytes", ".tri prefix",
                        "progressive JPEG prefix", ".tri - JPEG"], rows)


def quality_cell(q):
    return f"{q['psnr']:.2f} / {q['ssim']:.3f}"


def small_table(results):
    rows = []
    for r in results:
        for label, k, nbytes, whole, prefix, down in r["small"]:
            over = "" if nbytes <= k else f" (**{nbytes} B**)"
            rows.append([r["item"].name, f"{label} = {k} B", quality_cell(whole) + over,
                         quality_cell(prefix),
                         "nothing fits" if down is None else
                         f"{quality_cell(down)} ({down['label']}, {down['bytes']} B)",
                         "-" if down is None else f"{whole['psnr'] - down['psnr']:+.2f}"])
    return bc.md_table(["image", "budget", "whole .tri PSNR / SSIM", ".tri prefix",
                        "downscale best", "whole .tri - downscale (dB)"], rows)


def placeholder_table(results):
    rows = []
    for r in results:
        for name, k, held, prefix, whole in r["placeholders"]:
            rows.append([r["item"].name, name, k, quality_cell(held), quality_cell(prefix),
                         "cannot be made" if whole is None else
                         f"{whole[0]} B: {quality_cell(whole[1])}"])
    return bc.md_table(["image", "placeholder", "bytes", "placeholder PSNR / SSIM",
                        ".tri prefix of as many bytes", "whole .tri for that budget"], rows)


def levels_table(results):
    if any(r["levels"] is None for r in results):
        return ("Not measured: this codec's `encode` has no `levels` option (it arrives "
                "with format version 4).")
    rows = []
    for r in results:
        for rate, k, (n1, prog), (n2, single) in r["levels"]:
            rows.append([r["item"].name, f"{rate:.2f}", k, f"{n1} B: {prog['psnr']:.2f}",
                         f"{n2} B: {single['psnr']:.2f}",
                         f"{single['psnr'] - prog['psnr']:+.2f}"])
    return bc.md_table(["image", "bpp", "budget", "default (progressive)", "`levels=1`",
                        "gain (dB)"], rows)


def targets(results):
    """Issue 10's targets against this run's measurements: (target, measured, met), met
    None for a figure to report rather than a target."""
    out = []
    gaps = [(w - p, r["item"].name, k) for r in results for k, _, p, w in r["prefixes"]["gaps"]]
    worst = max(gaps)
    out.append((f"every prefix >= 1 KB within {PREFIX_MARGIN} dB of a whole file of its "
                "size", f"worst {worst[0]:+.2f} dB ({worst[1]}, {worst[2]} B)",
                worst[0] <= PREFIX_MARGIN))
    drops = [(d[2], r["item"].name, d[0], d[1]) for r in results for d in r["prefixes"]["drops"]]
    n = sum(len(r["prefixes"]["counts"]) - 1 for r in results)
    big = max(drops, default=None)
    out.append(("PSNR never lower after more bytes",
                f"{len(drops)} drops in {n} steps" + (
                    "" if big is None else f", largest {big[0]:.2f} dB ({big[1]}, "
                                           f"{big[2]}->{big[3]} B)"), not drops))
    leads = [(tri - jpeg, r["item"].name, f) for r in results
             for f, _, tri, jpeg in r["fractions"]]
    low = min(leads)
    out.append((f".tri prefix >= JPEG prefix + {JPEG_MARGIN} dB at "
                + "/".join(f"{f:.0%}" for f in FRACTIONS),
                f"{sum(lead >= JPEG_MARGIN for lead, _, _ in leads)}/{len(leads)} met; "
                f"smallest lead {low[0]:+.2f} dB ({low[1]}, {low[2]:.0%})",
                low[0] >= JPEG_MARGIN))
    for title, labels in ((f"whole files of {'/'.join(map(str, TINY_BYTES))} B >= downscale "
                           "best", {f"{b} B" for b in TINY_BYTES}),
                          ("stretch: >= downscale best at every rate up to 0.10 bpp",
                           {f"{r:.3g} bpp" for r in LOW_RATES})):
        diffs = [(whole["psnr"] - (down["psnr"] if down else -np.inf), r["item"].name, label)
                 for r in results for label, _, _, whole, _, down in r["small"]
                 if label in labels]
        low = min(diffs)
        out.append((title, f"{sum(d >= 0 for d, _, _ in diffs)}/{len(diffs)} met; worst "
                           f"{low[0]:+.2f} dB ({low[1]}, {low[2]})", low[0] >= 0))
    wins = [(p["psnr"] >= h["psnr"] and p["ssim"] >= h["ssim"], r["item"].name, name)
            for r in results for name, _, h, p, _ in r["placeholders"]]
    lost = [f"{img} {name}" for ok, img, name in wins if not ok]
    out.append(("ThumbHash / BlurHash sizes: .tri prefix at least as good (PSNR and SSIM)",
                f"{len(wins) - len(lost)}/{len(wins)} met" + (
                    f"; lost: {', '.join(lost)}" if lost else ""), not lost))
    if all(r["levels"] is not None for r in results):
        gains = [s["psnr"] - p["psnr"] for r in results for _, _, (_, p), (_, s) in r["levels"]]
        out.append((f"report the `levels=1` gain at {LEVEL_RATES[0]}-{LEVEL_RATES[-1]} bpp",
                    f"{min(gains):+.2f} to {max(gains):+.2f} dB (mean {np.mean(gains):+.2f})",
                    None))
    else:
        out.append(("report the `levels=1` gain", "not measured (no `levels` option)", None))
    return out


def plot(results, path):
    cols = min(3, len(results))
    rows = -(-len(results) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.4 * cols, 4.2 * rows), squeeze=False)
    for ax, r in zip(axes.flat, results):
        p = r["prefixes"]
        ax.plot(p["counts"], p["psnr"], "-", lw=1.2, label=".tri prefix")
        ax.plot([g[1] for g in p["gaps"]], [g[3] for g in p["gaps"]], "o", ms=4,
                label="whole .tri")
        small = [(nbytes, whole["psnr"]) for _, _, nbytes, whole, _, _ in r["small"]]
        ax.plot(*zip(*sorted(small)), "o", ms=4, color="C1")
        ax.plot(p["jpeg_counts"], p["jpeg"], "--", lw=1, label="progressive JPEG prefix")
        down = sorted((d["bytes"], d["psnr"]) for *_, d in r["small"] if d is not None)
        if down:
            ax.plot(*zip(*down), "s:", ms=4, color="k", label="downscale best")
        for name, k, held, *_ in r["placeholders"]:
            ax.plot([k], [held["psnr"]], "*", ms=9, label=name)
        ax.set_xscale("log")
        ax.set_xlabel("bytes")
        ax.set_ylabel("PSNR (dB)")
        ax.set_title(f"{r['item'].name} {r['item'].size}", fontsize=10)
    for ax in axes.flat[len(results):]:
        ax.axis("off")
    bc.finish_plot(fig, axes.flat[:1], path)


def report(results, factors, command, seconds):
    tgt = bc.md_table(["target (issue 10)", "measured", "met"],
                      [[t, m, {True: "yes", False: "**no**", None: "(figure)"}[ok]]
                       for t, m, ok in targets(results)])
    names = ", ".join(f"{r['item'].name} ({r['item'].size}: .tri {r['tri_bytes']} B, "
                      f"progressive JPEG q{JPEG_QUALITY} {r['jpeg_bytes']} B)"
                      for r in results)
    body = "\n\n".join([
        "## Progressive display and tiny files",
        f"Generated by `{command}` in {seconds:.0f} s; codec {bc.codec_identity()}.",
        f"Images and files: {names}. The .tri file is `codec.encode(img, max_bytes=J)`, "
        f"J = the size of the progressive JPEG (Pillow, quality {JPEG_QUALITY}, "
        "`optimize=True`); a prefix of k bytes is `codec.decode(data[:k])`, mid-gray when "
        "it raises `TriFormatError`. A whole file of k bytes is `codec.encode(img, "
        "max_bytes=k)`. PSNR / SSIM on the 8-bit gray picture.",
        "### Prefixes against whole files",
        "Whole file minus prefix (dB) at byte counts from 1 KB to the whole file (positive: "
        "the prefix is worse); drops counted over about "
        f"{len(results[0]['prefixes']['counts'])} byte counts from 16 B on, geometrically "
        "spaced.",
        prefix_table(results),
        "### Against a truncated progressive JPEG of the same final size",
        "PSNR (dB) after the same number of bytes of each file; a prefix Pillow cannot "
        "decode counts as mid-gray. (Layered JPEG 2000 is left out: neither Pillow nor "
        "OpenJPEG through imagecodecs decodes a truncated JP2 file.)",
        fraction_table(results),
        "### Tiny files and low rates against the downscale strategy",
        "PSNR / SSIM. Downscale best: the picture downscaled by "
        f"{', '.join(map(str, factors))} (Lanczos), coded with WebP, AVIF "
        "or JPEG at the highest quality whose file fits the budget, upscaled back (bicubic "
        "or Lanczos), best PSNR of all (the winner is named). A whole .tri larger than its "
        "budget is marked in bold (the smallest file the codec makes).",
        small_table(results),
        "### Placeholders: ThumbHash and BlurHash",
        "ThumbHash (`fast-thumbhash`, hashed from a 100-pixel thumbnail) and BlurHash "
        "(`blurhash`, 4x3 and 9x9 components, hashed from a 64-pixel thumbnail) decoded to "
        "32 pixels and upscaled bicubic; their size is the hash itself (BlurHash as ASCII "
        "text). PSNR / SSIM.",
        placeholder_table(results),
        "### Single-resolution files",
        "`codec.encode(img, max_bytes=k, levels=1)` against the default levels, PSNR (dB).",
        levels_table(results),
        "Plot: `docs/progressive-prefixes.png`.",
    ]) + "\n"
    closing = "\n\n".join([
        "## Closing note: issue 10's targets against this run",
        f"From `{command}` (tables in *Progressive display and tiny files*).", tgt]) + "\n"
    return body, closing


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="camera at 256x256 only, fewer byte counts")
    args = parser.parse_args()
    t0 = time.perf_counter()
    bc.warm_up()
    if args.quick:
        cfg = {"images": QUICK_IMAGES, "factors": bc.DownscalePeer.QUICK_FACTORS,
               "n_dense": 80, "n_whole": 4}
    else:
        cfg = {"images": FULL_IMAGES, "factors": bc.DownscalePeer.FACTORS,
               "n_dense": 300, "n_whole": 7}
    results = [measure(bc.builtin_image(name), cfg) for name in cfg["images"]]
    plot(results, bc.DOCS / "progressive-prefixes.png")
    command = "python tools/bench_progressive.py" + (" --quick" if args.quick else "")
    body, closing = report(results, cfg["factors"], command, time.perf_counter() - t0)
    (bc.DOCS / "bench_progressive.md").write_text(body)
    (bc.DOCS / "bench_targets.md").write_text(closing)
    print(body + "\n" + closing)


if __name__ == "__main__":
    main()
