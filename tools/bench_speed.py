"""Speed of .tri against Pillow's codecs and pydelatin: encode and decode, size scaling.

Every time is the fastest of a few runs in this process, reported beside a peer timed in
the same run (the machine is shared). Writes ``docs/bench_speed.md`` (a fragment of
``docs/benchmarks.md``) and ``docs/speed-scaling.png``.

Usage: ``python tools/bench_speed.py [--quick]``.
"""
import argparse
import time

import matplotlib.pyplot as plt
import pydelatin

import bench_common as bc
from bench_common import codec


def codec_speeds(item, repeats):
    """Encode/decode seconds of every codec on one picture, at settings near 0.2 bpp."""
    mode = bc.raster_mode(item)

    def pil(enc, setting):
        return lambda: enc(item.raster, setting), lambda d: bc.pil_decode(d, mode)

    jobs = {
        ".tri (1% of pixels)": (lambda: codec.encode(item.array, density=0.01),
                                bc.quiet_decode),
        ".tri (1%, effort 0)": (lambda: codec.encode(item.array, density=0.01, effort=0),
                                bc.quiet_decode),
        "JPEG q30": pil(bc.jpeg_encode, 30),
        "WebP q30": pil(bc.webp_encode, 30),
        "JPEG 2000 0.2 bpp": pil(bc.j2k_encode, 0.2),
        "AVIF q30": pil(bc.avif_encode, 30),
    }
    out = {}
    for name, (enc, dec) in jobs.items():
        t_enc, data = bc.best_time(enc, repeats)
        t_dec, _ = bc.best_time(lambda: dec(data), repeats)
        out[name] = (t_enc, t_dec, 8.0 * len(data) / item.pixels)
    return out


def delatin_vs_tri(img, n_points, repeats):
    """Seconds of `codec.encode(points=n, effort=0)` and of pydelatin at ``2n`` triangles."""
    (t_tri, t_del), (data, mesh) = bc.best_of(
        [lambda: codec.encode(img, points=n_points, effort=0),
         lambda: pydelatin.Delatin(img.astype(float), max_triangles=2 * n_points)], repeats)
    t_dec, _ = bc.best_time(lambda: bc.quiet_decode(data), repeats)
    return {"tri_enc": t_tri, "tri_dec": t_dec, "delatin": t_del,
            "tri_points": codec.read_info(data)["points"],
            "delatin_points": len(mesh.vertices)}


def run_speed(sides, densities, repeats):
    """Codec speed ratios, and .tri vs pydelatin scaling with size and point count."""
    speeds = codec_speeds(bc.builtin_image("camera"), repeats)
    by_size = []
    for side in sides:
        img = bc.tiled_camera(side)
        row = delatin_vs_tri(img, int(round(0.01 * img.size)), 1 if side > 1024 else repeats)
        row["jpeg_enc"], _ = bc.best_time(lambda: bc.jpeg_encode(img, 30), repeats)
        by_size.append((side, row))
        bc.log(f"speed {side}: {row}")
    count_side = sides[min(1, len(sides) - 1)]
    img = bc.tiled_camera(count_side)
    by_count = [(d, delatin_vs_tri(img, int(round(d * img.size)), repeats))
                for d in densities]
    plot_speed(by_size, by_count, count_side, bc.DOCS / "speed-scaling.png")
    return {"codecs": speeds, "by_size": by_size, "by_count": by_count,
            "count_side": count_side}


def plot_speed(by_size, by_count, count_side, path):
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    px = [s * s for s, _ in by_size]
    for key, label in (("tri_enc", ".tri encode"), ("tri_dec", ".tri decode"),
                       ("delatin", "pydelatin refine"), ("jpeg_enc", "JPEG q30 encode")):
        a.plot(px, [r[key] for _, r in by_size], "o-", label=label)
    a.set_title(f"1% of the pixels, camera tiled ({by_size[0][0]}..{by_size[-1][0]} a side)")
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
    bc.finish_plot(fig, (a, b), path)


def speed_tables(speed):
    jpeg_enc, jpeg_dec, _ = speed["codecs"]["JPEG q30"]
    rows = [[name, f"{e * 1e3:.1f}", f"{e / jpeg_enc:.1f}", f"{d * 1e3:.1f}",
             f"{d / jpeg_dec:.1f}", f"{bpp:.3f}"] for name, (e, d, bpp) in speed["codecs"].items()]
    t1 = bc.md_table(["codec", "encode ms", "encode / JPEG", "decode ms", "decode / JPEG",
                      "bpp"], rows)
    rows = [[f"{s}x{s}", r["tri_points"], r["delatin_points"], f"{r['tri_enc']:.3f}",
             f"{r['delatin']:.3f}", f"{r['tri_enc'] / r['delatin']:.1f}",
             f"{r['tri_dec']:.3f}", f"{r['jpeg_enc']:.3f}"] for s, r in speed["by_size"]]
    t2 = bc.md_table(["size", ".tri points", "pydelatin vertices", ".tri encode s",
                      "pydelatin s", "ratio", ".tri decode s", "JPEG encode s"], rows)
    rows = [[f"{d:.2%}", r["tri_points"], r["delatin_points"], f"{r['tri_enc']:.3f}",
             f"{r['delatin']:.3f}", f"{r['tri_enc'] / r['delatin']:.1f}",
             f"{r['tri_dec']:.3f}"] for d, r in speed["by_count"]]
    t3 = bc.md_table(["density", ".tri points", "pydelatin vertices", ".tri encode s",
                      "pydelatin s", "ratio", ".tri decode s"], rows)
    return t1, t2, t3


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="sizes up to 512, 2 repeats")
    args = parser.parse_args()
    if args.quick:
        sides, densities, repeats = (256, 512), (0.003, 0.01, 0.03), 2
    else:
        sides, densities, repeats = (512, 1024, 2048, 4096), (0.001, 0.003, 0.01, 0.03, 0.1), 3
    t0 = time.perf_counter()
    warm = bc.warm_up()
    speed = run_speed(sides, densities, repeats)
    t1, t2, t3 = speed_tables(speed)
    command = "python tools/bench_speed.py" + (" --quick" if args.quick else "")
    text = "\n\n".join([
        "## Speed",
        f"Generated by `{command}` in {time.perf_counter() - t0:.0f} s ({warm:.0f} s of "
        f"it compiling the codec's kernels); codec {bc.codec_identity()}.",
        f"Fastest of {repeats} runs, camera 512x512, one process. Ratios are to JPEG in "
        "the same run; absolute times vary with the machine's load.",
        t1,
        "Refinement against pydelatin at equal point counts "
        "(`pydelatin.Delatin(img, max_triangles=2n)`; the .tri time is the whole "
        "`codec.encode(points=n, effort=0)`, i.e. refinement plus writing the file, "
        "without vertex relocation, so it overstates .tri's refinement; the two take "
        "turns in each round). Size scaling, 1% of the pixels:",
        t2,
        f"Point-count scaling, camera tiled to {speed['count_side']}x"
        f"{speed['count_side']}:",
        t3,
        "Plot: `docs/speed-scaling.png`.",
    ]) + "\n"
    (bc.DOCS / "bench_speed.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
