#!/usr/bin/env python
"""Benchmark the greedy refinement and reproduce the paper's figures.

Measures `codec.refine.refine` against pydelatin (hmm) at equal point counts, the
Delaunay triangulation against scipy, the numba cache, and reproduces Figs. 3-7 of
da Silva, Santos & Pedrini (2018): points per metric to reach RMSE = 15 / PSNR = 25, the
12 metrics' meshes at RMSE = 15, and AVSS at 1% of the points. Prints the tables and
writes ``bench_refine.md`` and PNG plots into the output folder (``docs/``).

Usage: ``python tools/bench_refine.py [--quick] [--out DIR]``. Each speed case runs in a
fresh subprocess (the script re-invoked with a hidden ``--worker-*`` option) so that its
``ru_maxrss`` belongs to that case alone.
"""
import argparse
import importlib.metadata
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import bench_common as bc
import matplotlib.cbook
import matplotlib.pyplot as plt
import numba
import numpy as np
import pydelatin
import scipy.spatial
import skimage.color
import skimage.data
import skimage.util

from codec.delaunay import triangulate
from codec.metrics import METRICS
from codec.raster import rasterize
from codec.refine import refine

COMMAND = "python tools/bench_refine.py"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TILE = 512  # camera's side: tiled images are whole multiples of it


@dataclass(frozen=True)
class Plan:
    """What one run measures.

    Attributes
    ----------
    name : str
        "full" or "quick".
    speed_cases : tuple of (str, float, int)
        (image, density, repeats) compared with pydelatin, each in a fresh subprocess.
    timing_metrics : tuple of str
        Metrics timed on camera at 5%, as a ratio to MAE.
    n_random : int
        Random pixel positions triangulated from scratch.
    cold_jit : bool
        Run the JIT probes on a fresh copy of codec/ with no numba cache, so the first
        one compiles; otherwise on codec/ and its own cache.
    fig6_images : tuple of str
        Images of the points-per-target table (Fig. 6).
    fig6_metrics : tuple of str
        Metrics of that table and of the mesh grid (Figs. 3-5).
    """
    name: str
    speed_cases: tuple
    timing_metrics: tuple
    n_random: int
    cold_jit: bool
    fig6_images: tuple
    fig6_metrics: tuple


FULL = Plan("full",
            (("camera", 0.01, 3), ("camera", 0.05, 3), ("retina", 0.01, 3),
             ("retina", 0.05, 3), ("camera-tiled-4096", 0.01, 1)),
            METRICS, 100_000, True,
            ("camera", "astronaut", "coffee", "moon", "dem"), METRICS)
QUICK = Plan("quick",
             (("camera", 0.01, 3), ("camera", 0.05, 3), ("camera-tiled-1024", 0.01, 1)),
             ("MAE", "AVS", "LMAE", "AVSS"), 20_000, False,
             ("camera", "dem"), ("MAE", "AVS", "LMAE", "AVSS"))

GRID_SIDE = 16384  # the largest side the exact int64 predicates allow (delaunay.MAX_SIDE)
FIG6_CAP = 0.30  # point budget (fraction of pixels) for metrics that miss a target


# ---- data ---------------------------------------------------------------------------

def load_image(name):
    """A benchmark image by name, as a 2-D array in its coded value domain.

    Parameters
    ----------
    name : str
        camera, moon, astronaut, coffee, retina (RGB ones converted to gray uint8), dem
        (jacksboro fault elevations, float32 metres) or ``camera-tiled-N`` (camera tiled
        to N x N).

    Returns
    -------
    ndarray
    """
    if name.startswith("camera-tiled-"):
        reps = int(name.rsplit("-", 1)[1]) // TILE
        return np.tile(skimage.data.camera(), (reps, reps))
    if name == "dem":
        elevation = matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz")["elevation"]
        return np.asarray(elevation, np.float32)
    image = getattr(skimage.data, name)()
    if image.ndim == 3:
        image = skimage.util.img_as_ubyte(skimage.color.rgb2gray(image))
    return image


def peak_of(image):
    """PSNR peak L: 255 for 8-bit images, the data range for the DEM (as the paper)."""
    if image.dtype == np.uint8:
        return 255.0
    return float(image.max() - image.min())


def psnr(sse, n_samples, peak):
    """PSNR (dB) of a reconstruction with squared-error sum ``sse`` over ``n_samples``."""
    return 10.0 * math.log10(peak * peak * n_samples / sse) if sse > 0 else math.inf


def rmse(sse, n_samples):
    """Root mean squared error from a squared-error sum over ``n_samples``."""
    return math.sqrt(sse / n_samples)


# ---- measuring ----------------------------------------------------------------------

def maxrss_mb():
    """High-water resident set size of this process in MB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def warm_jit():
    """Load (or compile) the refinement kernels on a tiny image, outside any timing."""
    refine(skimage.data.camera()[:64, :64], "MAE", density=0.05)


def run_delatin(image, n_points):
    """pydelatin's (hmm's) greedy max-error mesh with ``n_points`` vertices.

    Returns
    -------
    vertices, triangles : ndarray
        As pydelatin gives them (x, y up, z) and (m, 3).
    """
    tin = pydelatin.Delatin(image.astype(float), max_points=n_points, max_error=0.0)
    return tin.vertices, tin.triangles


def delatin_mesh(vertices, triangles, height):
    """pydelatin's mesh in our conventions, as ``(points, triangles)``.

    Points are ``(x, row)`` pixel positions (pydelatin's y axis points up) and triangles
    are turned to the positive orientation `codec.raster.rasterize` expects.
    """
    triangles = triangles.astype(np.int64)
    points = np.stack([vertices[:, 0], height - 1 - vertices[:, 1]], axis=1)
    points = np.rint(points).astype(np.int64)
    a, b, c = (points[triangles[:, i]] for i in range(3))
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    flip = area2 < 0
    triangles[flip] = triangles[flip][:, [0, 2, 1]]
    return points, triangles


def mesh_psnr(image, points, triangles, peak):
    """PSNR of the planes through ``points`` (valued from ``image``) drawn by our raster."""
    h, w = image.shape
    values = np.rint(image[points[:, 1], points[:, 0]]).astype(np.int64)[:, None]
    drawn = rasterize(points, values, triangles, w, h)[:, :, 0]
    return bc.psnr(image, drawn, peak)


def speed_case(name, density, repeats):
    """Time ours and pydelatin (metric MAE) at the same point count; run in a subprocess.

    Returns
    -------
    dict
        Image, size, points, best times, PSNRs, peak RSS and the RSS added by ``refine``.
    """
    image = load_image(name)
    peak = peak_of(image)
    warm_jit()
    rss_before = maxrss_mb()
    t_ours = t_hmm = math.inf
    rss_peak = None
    for _ in range(repeats):  # taking turns, as in `best_of`
        res = tin = None  # drop the last round's results so they do not add to memory
        seconds, res = bc.timed(lambda: refine(image, "MAE", density=density))
        t_ours = min(t_ours, seconds)
        rss_peak = rss_peak or maxrss_mb()  # first round, before pydelatin ever ran
        n = len(res.points)
        seconds, tin = bc.timed(lambda: run_delatin(image, n))
        t_hmm = min(t_hmm, seconds)
    points, triangles = delatin_mesh(*tin, image.shape[0])
    return dict(image=name, shape=list(image.shape), density=density, repeats=repeats,
                points=n, hmm_points=len(points), t_ours=t_ours, t_hmm=t_hmm,
                psnr_ours=psnr(res.sse, image.size, peak),
                psnr_hmm=mesh_psnr(image, points, triangles, peak),
                rss_peak=rss_peak, rss_added=rss_peak - rss_before)


def jit_cache_stats():
    """Numba functions of the codec loaded from the cache and compiled, in this process."""
    loaded = compiled = 0
    for module_name, module in list(sys.modules.items()):
        if module_name != "codec" and not module_name.startswith("codec."):
            continue
        for obj in vars(module).values():
            if isinstance(obj, numba.core.dispatcher.Dispatcher):
                loaded += sum(obj.stats.cache_hits.values())
                compiled += sum(obj.stats.cache_misses.values())
    return loaded, compiled


def jit_probe():
    """Time this process's first and second ``refine`` calls; which kernels it compiled."""
    image = skimage.data.camera()[:128, :128]
    first, _ = bc.timed(lambda: refine(image, "AVSS", density=0.05))
    second, _ = bc.timed(lambda: refine(image, "AVSS", density=0.05))
    loaded, compiled = jit_cache_stats()
    return dict(first=first, second=second, loaded=loaded, compiled=compiled,
                codec=os.path.dirname(sys.modules["codec"].__file__))


def run_worker(args, env=None):
    """Run this script with worker ``args`` in a fresh process; its JSON answer."""
    out = subprocess.run([sys.executable, os.path.abspath(__file__), *args], env=env,
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"worker {' '.join(args)} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ---- markdown -----------------------------------------------------------------------

def machine_facts():
    """The machine and library versions, pydelatin's included, as a markdown list."""
    return (bc.machine_facts()
            + f"\n- pydelatin {importlib.metadata.version('pydelatin')}")


def emit(sections, title, body):
    """Print a section and keep it for the markdown file."""
    text = f"### {title}\n\n{body}\n"
    print(text, flush=True)
    sections.append(text)


# ---- 1. speed against pydelatin -----------------------------------------------------

def bench_speed(plan):
    """Table: ours vs pydelatin, MAE, same point count, each case in a fresh process."""
    rows = []
    for name, density, repeats in plan.speed_cases:
        r = run_worker(["--worker-speed", name, str(density), str(repeats)])
        h, w = r["shape"]
        rows.append([f"{name} {w}x{h}", f"{density:.0%}", r["points"],
                     f"{r['t_ours']:.3f}", f"{r['t_hmm']:.3f}",
                     f"{r['t_ours'] / r['t_hmm']:.1f}", f"{r['psnr_ours']:.2f}",
                     f"{r['psnr_hmm']:.2f}", f"{r['rss_peak']:.0f}", f"{r['rss_added']:.0f}",
                     f"best of {repeats}" if repeats > 1 else "once"])
    header = ["image", "density", "points", "ours (s)", "pydelatin (s)", "ours/pydelatin",
              "PSNR ours (dB)", "PSNR pydelatin (dB)", "peak RSS (MB)", "added by refine (MB)",
              "timing"]
    note = ("Metric MAE for both (pydelatin is hmm's greedy max-error insertion); pydelatin "
            "gets `max_points` = our point count. Times are wall clock with warm JIT, ours "
            "and pydelatin's measured in the same process. PSNR of both is of the planes "
            "drawn by `codec.raster.rasterize` (vertex values = the pixel values). Peak RSS "
            "is `resource.getrusage(RUSAGE_SELF).ru_maxrss` of a fresh subprocess per case, "
            "read right after our first run and before pydelatin's first; 'added by refine' is that peak "
            "minus the high-water mark left by imports, image loading and JIT warm-up "
            "(which can include numba compiling, if the cache was stale).")
    return bc.md_table(header, rows) + "\n\n" + note


def bench_metric_times(plan):
    """Table: each metric's refinement time on camera at 5%, as a ratio to MAE."""
    image = load_image("camera")
    warm_jit()
    metrics = plan.timing_metrics
    times, results = bc.best_of([lambda m=m: refine(image, m, density=0.05) for m in metrics], 3)
    base = times[metrics.index("MAE")]
    rows = [[m, len(res.points), f"{t:.3f}", f"{t / base:.2f}",
             f"{psnr(res.sse, image.size, 255.0):.2f}"]
            for m, t, res in zip(metrics, times, results)]
    return (bc.md_table(["metric", "points", "time (s)", "time / MAE", "PSNR (dB)"], rows)
            + "\n\nCamera 512x512, 5% of the pixels, best of 3 rounds (the metrics take "
            "turns in each round), in this process.")


# ---- 2. triangulation from scratch --------------------------------------------------

def random_positions(n, side, seed=0):
    """``n`` distinct random pixel positions in a ``side`` x ``side`` grid, no corners."""
    rng = np.random.default_rng(seed)
    corners = {0, side - 1, (side - 1) * side, side * side - 1}
    flat = rng.choice(side * side, size=n + 4, replace=False)
    flat = flat[~np.isin(flat, list(corners))][:n]
    return np.stack([flat % side, flat // side], axis=1).astype(np.int64)


def bench_triangulation(plan):
    """Table: ours vs scipy.spatial.Delaunay on random positions plus the corners."""
    side = GRID_SIDE
    xy = random_positions(plan.n_random, side)
    triangulate(xy[:100], side, side)  # JIT warm-up outside the timing
    corners = np.array([[0, 0], [side - 1, 0], [0, side - 1], [side - 1, side - 1]])
    all_xy = np.vstack([corners, xy]).astype(np.float64)
    (t_ours, t_scipy), ((_, tris), tin) = bc.best_of(
        [lambda: triangulate(xy, side, side), lambda: scipy.spatial.Delaunay(all_xy)], 3)
    rows = [[f"{plan.n_random:,} + 4 corners", f"{side}x{side}", f"{t_ours:.3f}",
             f"{t_scipy:.3f}", f"{t_ours / t_scipy:.2f}", len(tris), len(tin.simplices)]]
    header = ["points", "grid", "ours (s)", "scipy (s)", "ours/scipy", "triangles ours",
              "triangles scipy"]
    return (bc.md_table(header, rows) + "\n\nBest of 3 rounds taking turns, from scratch. Ours: exact integer "
            "predicates with symbolic tie-breaking (unique result for any insertion order), "
            "Hilbert-ordered incremental insertion; scipy: Qhull, floating point.")


# ---- 3. numba cache -----------------------------------------------------------------

def bench_jit(plan):
    """Table: first ``refine`` call of two fresh processes, one after the other."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as snapshot:
        if plan.cold_jit:
            # A private copy of the codec measured, without its __pycache__: process 1 must
            # compile, and edits others make to codec/ meanwhile cannot invalidate its cache.
            measured = os.path.dirname(bc.codec.__file__)
            shutil.copytree(measured, os.path.join(snapshot, "codec"),
                            ignore=shutil.ignore_patterns("__pycache__"))
            env["PYTHONPATH"] = os.pathsep.join(filter(None, [snapshot,
                                                              env.get("PYTHONPATH")]))
            where = ("a fresh copy of `codec/` with no numba cache, so process 1 compiles "
                     "and writes the cache that process 2 should load")
        else:
            where = ("the project's own numba cache (`codec/__pycache__`), so both processes "
                     "should load it unless the sources changed since it was written")
        runs = [run_worker(["--worker-jit"], env) for _ in range(2)]
    rows = [[f"process {i + 1}", f"{r['first']:.2f}", f"{r['second']:.3f}",
             r["compiled"], r["loaded"]] for i, r in enumerate(runs)]
    header = ["fresh process", "first refine (s)", "second refine (s)",
              "jitted functions compiled", "loaded from cache"]
    return (bc.md_table(header, rows) + "\n\n`refine(camera[:128, :128], 'AVSS', density=0.05)`"
            f", using {where}. The counts are numba cache misses (compiled) and hits "
            "(loaded) of the codec's jitted functions in that process: compiling builds "
            "every kernel, while loading looks up only the entry points called from Python, "
            "which carry the kernels they call.")


# ---- 4. Fig. 6: points to reach RMSE = 15 / PSNR = 25 --------------------------------

def fig6_runs(plan, images):
    """Refine every image with every metric to RMSE = 15 and to PSNR = 25.

    Parameters
    ----------
    plan : Plan
    images : dict
        Image name -> array, for ``plan.fig6_images``.

    Returns
    -------
    dict
        ``{(image, metric, target): (Refinement, reached)}`` with target "rmse" or "psnr";
        ``reached`` is False when the point budget ran out first.
    """
    results = {}
    for name in plan.fig6_images:
        image = images[name]
        peak = peak_of(image)
        cap = int(FIG6_CAP * image.size)
        goals = {"rmse": 15.0, "psnr": peak / 10 ** (25.0 / 20.0)}
        for metric in plan.fig6_metrics:
            for target, kwargs in (("rmse", dict(rmse=15.0)),
                                   ("psnr", dict(psnr=25.0, peak=peak))):
                res = refine(image, metric, points=cap, **kwargs)
                results[name, metric, target] = (res, rmse(res.sse, image.size) <= goals[target])
    return results


def fig6_table(plan, images, results, target):
    """Table metric x image of points needed (">n" when the budget ran out first)."""
    rows = []
    for metric in plan.fig6_metrics:
        row = [metric]
        for name in plan.fig6_images:
            res, reached = results[name, metric, target]
            row.append(f"{len(res.points):,}" if reached else f"> {len(res.points):,}")
        rows.append(row)
    fewest = ["fewest"]
    for name in plan.fig6_images:
        fewest.append(min(plan.fig6_metrics,
                          key=lambda m: len(results[name, m, target][0].points)))
    header = ["metric"] + [f"{n} {images[n].shape[1]}x{images[n].shape[0]}"
                           for n in plan.fig6_images]
    return bc.md_table(header, rows + [fewest])


def fig6_plot(plan, results, path):
    """Points per metric, one marker series per image and a panel per target (Fig. 6)."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), sharey=True)
    x = np.arange(len(plan.fig6_metrics))
    for ax, (target, label) in zip(axes, (("rmse", "RMSE = 15"), ("psnr", "PSNR = 25 dB"))):
        for name in plan.fig6_images:
            counts = [len(results[name, m, target][0].points) for m in plan.fig6_metrics]
            ax.plot(x, counts, "o-", linewidth=0.8, markersize=5, label=name)
        ax.set_yscale("log")
        ax.set_title(f"points needed to reach {label}")
        ax.set_xticks(x, plan.fig6_metrics, rotation=45)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("points")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bench_fig6(plan, images, results, out_dir):
    """Both Fig. 6 tables and the plot."""
    fig6_plot(plan, results, os.path.join(out_dir, "refine-fig6.png"))
    dem_note = ""
    if "dem" in images:
        peak = peak_of(images["dem"])
        dem_note = (f" For the DEM L is its range ({peak:.0f} m), so PSNR = 25 means "
                    f"RMSE = {peak / 10 ** 1.25:.1f} m, a looser target than RMSE = 15 m.")
    return ("Points (corners included) at the first insertion where the drawn mesh reaches "
            "the target: `refine(img, metric, rmse=15)` and `refine(img, metric, psnr=25, "
            f"peak=L)`, with a budget of {FIG6_CAP:.0%} of the pixels. RGB images are "
            f"converted to gray uint8 (`rgb2gray`), L = 255.{dem_note}\n\n"
            "**RMSE = 15**\n\n" + fig6_table(plan, images, results, "rmse")
            + "\n\n**PSNR = 25 dB**\n\n" + fig6_table(plan, images, results, "psnr")
            + "\n\n![points per metric](refine-fig6.png)")


# ---- 5. Figs. 3-5 and 7: pictures ---------------------------------------------------

def draw_mesh(ax, image, res, linewidth=0.15):
    """The image in gray with the mesh's triangles over it."""
    ax.imshow(image, cmap="gray", interpolation="nearest")
    ax.triplot(res.points[:, 0], res.points[:, 1], res.triangles, color="tab:red",
               linewidth=linewidth)
    ax.set_axis_off()


def metrics_grid(plan, image, results, path):
    """Figs. 3-5: every metric's mesh on camera (``image``) at RMSE = 15."""
    cols = 4
    rows = math.ceil(len(plan.fig6_metrics) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.4 * rows), squeeze=False)
    for ax, metric in zip(axes.flat, plan.fig6_metrics):
        res, reached = results["camera", metric, "rmse"]
        draw_mesh(ax, image, res)
        ax.set_title(f"{metric}: {len(res.points):,} points" + ("" if reached else " (cap)"),
                     fontsize=9)
    for ax in axes.flat[len(plan.fig6_metrics):]:
        ax.set_axis_off()
    fig.suptitle("camera, meshes at RMSE = 15", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)  # enough to see the point density; keeps the PNG small
    plt.close(fig)


def avss_figure(path):
    """Fig. 7: AVSS with 1% of the points on camera and the DEM; returns PSNR rows."""
    names = ("camera", "dem")
    fig, axes = plt.subplots(len(names), 3, figsize=(12, 4 * len(names)), squeeze=False)
    rows = []
    for ax_row, name in zip(axes, names):
        image = load_image(name)
        h, w = image.shape
        res = refine(image, "AVSS", density=0.01)
        drawn = rasterize(res.points, res.values, res.triangles, w, h)[:, :, 0]
        error = image.astype(np.float64) - drawn
        quality = psnr(res.sse, image.size, peak_of(image))
        draw_mesh(ax_row[0], image, res, linewidth=0.3)
        ax_row[0].set_title(f"{name}: AVSS mesh, {len(res.points):,} points")
        ax_row[1].imshow(drawn, cmap="gray", vmin=image.min(), vmax=image.max())
        ax_row[1].set_title(f"reconstruction, PSNR {quality:.2f} dB")
        ax_row[1].set_axis_off()
        limit = np.abs(error).max()
        shown = ax_row[2].imshow(error, cmap="RdBu_r", vmin=-limit, vmax=limit)
        ax_row[2].set_title("error f - g")
        ax_row[2].set_axis_off()
        fig.colorbar(shown, ax=ax_row[2], fraction=0.046)
        rows.append([name, f"{w}x{h}", len(res.points), f"{quality:.2f}",
                     f"{rmse(res.sse, image.size):.2f}", f"{np.abs(error).max():.0f}"])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return rows


def bench_pictures(plan, images, results, out_dir):
    """Write the metric grid and the AVSS figure; their markdown."""
    metrics_grid(plan, images["camera"], results, os.path.join(out_dir, "metrics-grid.png"))
    rows = avss_figure(os.path.join(out_dir, "avss-1pct.png"))
    table = bc.md_table(["image", "size", "points", "PSNR (dB)", "RMSE", "max abs error"], rows)
    return ("Figs. 3-5: the meshes on camera at RMSE = 15 (the runs of the table above).\n\n"
            "![meshes per metric](metrics-grid.png)\n\n"
            "Fig. 7: AVSS with 1% of the pixels as points: mesh, reconstruction, error map. "
            "PSNR peak 255 for camera, the data range for the DEM.\n\n"
            + table + "\n\n![AVSS at 1%](avss-1pct.png)")


# ---- driver -------------------------------------------------------------------------

def run_benchmarks(plan, out_dir, argv):
    """Run every section, print it, and write ``bench_refine.md`` into ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    start = time.perf_counter()
    load_start = os.getloadavg()[0]
    sections = []
    emit(sections, "Speed against pydelatin (hmm)", bench_speed(plan))
    emit(sections, "Refinement time per metric", bench_metric_times(plan))
    emit(sections, "Delaunay triangulation from scratch", bench_triangulation(plan))
    emit(sections, "JIT cache", bench_jit(plan))
    images = {name: load_image(name) for name in plan.fig6_images}
    results = fig6_runs(plan, images)
    emit(sections, "Points to reach a target (paper's Fig. 6)",
         bench_fig6(plan, images, results, out_dir))
    emit(sections, "Meshes (paper's Figs. 3-5 and 7)",
         bench_pictures(plan, images, results, out_dir))
    elapsed = time.perf_counter() - start
    command = " ".join([COMMAND] + argv)
    head = ("## Refinement\n\n"
            f"Made by `{command}` ({plan.name} mode; `tools/bench.sh` runs "
            f"`{COMMAND}`) in {elapsed:.0f} s on:\n\n{machine_facts()}\n"
            f"- 1-minute load average {load_start:.1f} at the start, "
            f"{os.getloadavg()[0]:.1f} at the end (the cores are shared with other work)\n\n"
            "Absolute times vary from run to run on this shared machine; compare the ratios, "
            "which are measured in the same run with the contenders taking turns.\n")
    with open(os.path.join(out_dir, "bench_refine.md"), "w") as f:
        f.write("\n".join([head] + sections))
    print(f"total {elapsed:.0f} s; wrote {os.path.join(out_dir, 'bench_refine.md')}")


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="a subset that finishes in about a minute")
    parser.add_argument("--out", default=os.path.join(ROOT, "docs"),
                        help="folder for bench_refine.md and the plots (default: docs/)")
    # Internal: one measurement in this fresh process, answered as JSON on stdout.
    parser.add_argument("--worker-speed", nargs=3, metavar=("IMAGE", "DENSITY", "REPEATS"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--worker-jit", action="store_true", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    if args.worker_speed:
        name, density, repeats = args.worker_speed
        print(json.dumps(speed_case(name, float(density), int(repeats))))
    elif args.worker_jit:
        print(json.dumps(jit_probe()))
    else:
        run_benchmarks(QUICK if args.quick else FULL, args.out, argv)


if __name__ == "__main__":
    main()
