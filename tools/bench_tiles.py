#!/usr/bin/env python3
"""Tiled encoding of a large synthetic float32 DEM: time and peak memory against size,
serially and on a 2-worker Dask LocalCluster; writes docs/bench_tiles.md and
docs/tiles-scaling.png.

    nice .venv/bin/python tools/bench_tiles.py                 # 2048^2 .. 8192^2
    nice .venv/bin/python tools/bench_tiles.py --sizes 4096 16384 --tile 1024

The DEM is written block by block to a .npy file and read back memory-mapped, one window
per task, so the encoder's memory follows the tiles in flight, not the raster. Each
serial run is a fresh process (its peak RSS is its own); a Dask run reports the largest
worker's peak RSS and the client's.
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

MAX_ERROR = 1.0  # metres, on a DEM of about 1500 m of relief


def make_dem(path, size, block=1024):
    """A ``size``-square float32 DEM in ``path``: long ridges and valleys (sines) and
    rough detail at spacings of 512 down to 8 samples (bilinear value noise), written a
    block of rows at a time."""
    out = np.lib.format.open_memmap(path, mode="w+", dtype=np.float32, shape=(size, size))
    x = np.arange(size, dtype=np.float64) / 1000.0
    rng = np.random.default_rng(0)
    waves = [(rng.uniform(0.5, 8), rng.uniform(0.5, 8), rng.uniform(0, 6.3),
              400 / (1 + k)) for k in range(8)]
    octaves = [(s, a, rng.standard_normal((size // s + 2, size // s + 2)).astype(np.float32))
               for s, a in ((512, 150.0), (128, 40.0), (32, 10.0), (8, 2.5))]
    cols = np.arange(size)
    for y0 in range(0, size, block):
        rows = np.arange(y0, min(size, y0 + block))
        z = np.zeros((len(rows), size))
        for fx, fy, ph, amp in waves:
            z += amp * np.sin(fx * x[None] + ph) * np.cos(fy * rows[:, None] / 1000.0 + ph / 2)
        for spacing, amp, lattice in octaves:
            i, fi = np.divmod(rows, spacing)
            j, fj = np.divmod(cols, spacing)
            u, v = (fi / spacing)[:, None], (fj / spacing)[None]
            z += amp * ((1 - u) * ((1 - v) * lattice[np.ix_(i, j)] + v * lattice[np.ix_(i, j + 1)])
                        + u * ((1 - v) * lattice[np.ix_(i + 1, j)]
                               + v * lattice[np.ix_(i + 1, j + 1)]))
        out[y0:y0 + len(rows)] = z + 800
    out.flush()
    del out


def _serial(path, tile, out):
    """Run in a fresh process: ``{seconds, rss_mb, bytes}``."""
    from codec import tiles
    start, cpu = time.perf_counter(), _cpu()
    tiles.encode_tiles(path, out, tile=tile, max_error=MAX_ERROR)
    seconds, cpu = time.perf_counter() - start, _cpu() - cpu
    rss = _peak_rss()
    with tiles.TileSet(out) as ts:
        level0 = ts.offsets[len(ts.layout.grid(0)[0]) * len(ts.layout.grid(0)[1])]
        level0 -= ts.offsets[0]
    return {"seconds": seconds, "cpu_seconds": cpu, "rss_mb": rss,
            "bytes": os.path.getsize(out), "level0_bytes": level0}


def _dask(path, tile, out, workers):
    from dask.distributed import Client, LocalCluster

    from codec import tiles
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        # warm: every worker has compiled its kernels before the clock starts
        client.run(_warm)
        start, cpu = time.perf_counter(), sum(client.run(_cpu).values()) + _cpu()
        tiles.encode_tiles(path, out, tile=tile, max_error=MAX_ERROR, scheduler=client)
        seconds = time.perf_counter() - start
        cpu = sum(client.run(_cpu).values()) + _cpu() - cpu
        worker_rss = max(client.run(_peak_rss).values())
    return {"seconds": seconds, "cpu_seconds": cpu, "rss_mb": worker_rss,
            "bytes": os.path.getsize(out),
            "client_rss_mb": _peak_rss()}


def _cpu():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _peak_rss():
    """This process's peak RSS in MB: VmHWM, which starts afresh at exec (ru_maxrss keeps
    the forking parent's)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _warm():
    from codec import tiles
    dem = np.add.outer(np.arange(40.0), np.arange(40.0)).astype(np.float32)
    tiles.encode_tiles(dem, tempfile.mktemp(suffix=".tts"), tile=16, max_error=1.0)


def _child(args):
    """The measured run, in its own process: prints one JSON line."""
    mode, path, tile, out = args[:4]
    if mode == "serial":
        _warm()
        result = _serial(path, int(tile), out)
    else:
        result = _dask(path, int(tile), out, int(mode))
    print(json.dumps(result))


def measure(mode, path, tile, out):
    proc = subprocess.run([sys.executable, __file__, "--child", mode, path, str(tile), out],
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


SCHEDULER_S = 0.001  # distributed's cost a task, as its documentation gives it
READ_MB_S = 300.0  # a shared disk or network store serving every worker


def n_tasks(size, tile):
    """Tasks of a size-square float raster: one a tile, and the range pass over level 0."""
    from codec.tiles.layout import Layout
    lay = Layout(size, size, tile, 1, np.dtype(np.float32), 1)
    levels = 1
    while max(lay.shape(levels - 1)) > tile + 1:
        levels += 1
    lay = Layout(size, size, tile, 1, np.dtype(np.float32), levels)
    rows, cols = lay.grid(0)
    return lay.count() + len(rows) * len(cols)


def model(pixels, workers, per_pixel, tile):
    """Seconds on ``workers``: the work split, the scheduler's share, and the reads (two
    passes over the raw float32 samples) as a floor."""
    size = int(np.sqrt(pixels))
    work = per_pixel * pixels / workers + SCHEDULER_S * n_tasks(size, tile)
    return max(work, 2 * 4 * pixels / 2 ** 20 / READ_MB_S)


def plot(rows, path, per_pixel, tile):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for key, label in (("serial", "1 worker (serial), wall"), ("dask2", "2 Dask workers, wall")):
        px = [r["pixels"] for r in rows if key in r]
        ax.loglog(px, [r[key]["seconds"] for r in rows if key in r], "o-", label=label)
    px = [r["pixels"] for r in rows if "cpu_seconds" in r["serial"]]
    ax.loglog(px, [r["serial"]["cpu_seconds"] for r in rows if "cpu_seconds" in r["serial"]],
              "s--", label="1 worker, CPU seconds (uncontended work)")
    big = np.geomspace(16e6, 32768 ** 2, 12)
    for n, style in ((1, "--"), (2, "-."), (64, ":")):
        ax.loglog(big, [model(p, n, per_pixel, tile) for p in big], style, color="gray",
                  label=f"model, {n} worker{'s' if n > 1 else ''}")
    ax.set_xlabel("pixels")
    ax.set_ylabel("seconds")
    ax.set_title(f"tiled encode of a float32 DEM, max_error {MAX_ERROR} m, tile {tile}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        return _child(sys.argv[2:])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[2048, 4096, 8192])
    parser.add_argument("--tile", type=int, default=512)
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--dir", default=tempfile.gettempdir())
    parser.add_argument("--from-log", help="rebuild the report from the JSON rows a run "
                        "printed (one a line), measuring nothing")
    args = parser.parse_args()
    if args.from_log:
        with open(args.from_log) as f:
            rows = [json.loads(line) for line in f if line.startswith("{")]
        return write_report(rows, args)
    rows = []
    for size in args.sizes:
        path = os.path.join(args.dir, f"bench-dem-{size}.npy")
        if not os.path.exists(path):
            make_dem(path, size)
        row = {"size": size, "pixels": size * size, "raw_mb": size * size * 4 / 2 ** 20}
        out = os.path.join(args.dir, f"bench-dem-{size}.tts")
        row["serial"] = measure("serial", path, args.tile, out)
        if not args.no_dask:
            serial_bytes = open(out, "rb").read()
            row["dask2"] = measure("2", path, args.tile, out + ".dask")
            row["dask2"]["same_bytes"] = open(out + ".dask", "rb").read() == serial_bytes
            os.remove(out + ".dask")
        os.remove(out)
        print(json.dumps(row), flush=True)
        rows.append(row)
    write_report(rows, args)


def write_report(rows, args):
    timed = [r for r in rows if "cpu_seconds" in r["serial"]] or rows
    ref = timed[-1]["serial"]
    per_pixel = ref.get("cpu_seconds", ref["seconds"]) / timed[-1]["pixels"]
    lines = ["# Tiled encoding (codec.tiles): time and peak memory", "",
             f"Synthetic float32 DEM (sines and value noise, about 1500 m of relief), "
             f"`max_error={MAX_ERROR}` m at level 0 (doubling each level up, the default "
             f"`coarsen=2`), tile step {args.tile} (tiles of {args.tile + 1} "
             "samples), every pyramid level down to one tile; the raster is a memory-mapped "
             "`.npy` read one window per task. Command: `nice .venv/bin/python "
             "tools/bench_tiles.py --sizes " + " ".join(str(r["size"]) for r in rows)
             + f" --tile {args.tile}` (rebuilt from its rows with `--from-log`), on the shared 2-core machine with other engineers' "
             "jobs running un-niced: wall times are upper bounds and the 2-worker speed-up "
             "is mostly a measure of what the other jobs left; CPU seconds are the work.", "",
             "| size | raw MB | tile set KB | level 0 KB | bits/sample (level 0) | serial s "
             "| serial CPU s | serial peak RSS MB | 2 workers s | 2 workers CPU s | worker peak "
             "RSS MB | client peak RSS MB | same bytes |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def cell(d, key, fmt="{:.1f}"):
        return fmt.format(d[key]) if d and key in d else "-"

    for r in rows:
        s, d = r["serial"], r.get("dask2")
        level0 = s.get("level0_bytes")
        lines.append(" | ".join([
            f"| {r['size']}^2", f"{r['raw_mb']:.0f}", f"{s['bytes'] / 1024:.0f}",
            f"{level0 / 1024:.0f}" if level0 else "-",
            f"{8 * level0 / r['pixels']:.3f}" if level0 else "-",
            cell(s, "seconds"), cell(s, "cpu_seconds"), cell(s, "rss_mb", "{:.0f}"),
            cell(d, "seconds"), cell(d, "cpu_seconds"), cell(d, "rss_mb", "{:.0f}"),
            cell(d, "client_rss_mb", "{:.0f}"),
            ("yes" if d["same_bytes"] else "NO") if d else "-"]) + " |")
    full = 32768 ** 2
    t1, t2, t64 = (model(full, n, per_pixel, args.tile) for n in (1, 2, 64))
    lines += ["", "## Extrapolation (on paper)", "",
              f"The work grows with the pixels: {per_pixel * 1e6:.2f} CPU s a megapixel at "
              f"{timed[-1]['size']}^2, and peak memory hardly grows with the raster "
              f"(serially {rows[0]['serial']['rss_mb']:.0f} MB at {rows[0]['size']}^2, "
              f"{rows[-1]['serial']['rss_mb']:.0f} MB at {rows[-1]['size']}^2: one tile's "
              "window, its float64 coded copies and the refiner's arrays on top of the "
              "~200 MB of numpy and numba; what grows is the coarse levels' strided reads, "
              "whose pages span more of the raster's width, and on the Dask client the "
              "graph). So 32768^2 (4 GB raw, 1.07 GP) would take "
              f"about {t1 / 60:.0f} min on one uncontended worker, {t2 / 60:.0f} min on 2, "
              f"and {t64 / 60:.1f} min on 64, in the peak RSS of the rows above.", "",
              f"The model of the plot: CPU work / workers + {SCHEDULER_S * 1000:.0f} ms of "
              f"scheduling a task ({n_tasks(32768, args.tile)} tasks at 32768^2: "
              f"{SCHEDULER_S * n_tasks(32768, args.tile):.0f} s), never below reading the "
              f"samples twice (range pass and tiles) at {READ_MB_S:.0f} MB/s "
              f"({2 * 4 * full / 2 ** 20 / READ_MB_S:.0f} s). At 64 workers: "
              + ", ".join(f"{name} {sec:.0f} s" for sec, name in sorted([
                  (per_pixel * full / 64, "work"),
                  (SCHEDULER_S * n_tasks(32768, args.tile), "scheduling"),
                  (2 * 4 * full / 2 ** 20 / READ_MB_S, "reads")], reverse=True))
              + ": scaling stops on the largest. Larger tiles cut the scheduling (at tile "
              f"step 1024, {n_tasks(32768, 1024)} tasks) and the work's own limit is near "
              f"one worker per tile ({(32768 // args.tile) ** 2} full-resolution tiles at "
              f"step {args.tile}); the pyramid's top levels are a few tiles, a small share "
              "of the work, which run beside level 0's (no tile waits for another). The "
              "client writes the tiles in index order, megabytes in all.", "",
              "![time against pixels](tiles-scaling.png)", ""]
    with open(os.path.join(ROOT, "docs", "bench_tiles.md"), "w") as f:
        f.write("\n".join(lines))
    plot(rows, os.path.join(ROOT, "docs", "tiles-scaling.png"), per_pixel, args.tile)


if __name__ == "__main__":
    main()
