"""Error-bounded coding of elevation grids: bytes to keep every sample within E.

.tri (`codec.encode(max_error=E)`, the default metric and MAE) against LERC, SZ3, ZFP and
near-lossless JPEG-LS from `imagecodecs`, with the bound checked on every codec's
decoded grid. Writes ``docs/bench_bounded.md`` (a fragment of ``docs/benchmarks.md``).

Usage: ``python tools/bench_bounded.py [--quick] [--grids DIR]``.
"""
import argparse
import pathlib
import time

import imagecodecs
import numpy as np

import bench_common as bc
from bench_common import codec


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
                data, decoded = bc.tri_roundtrip(item, metric=metric, max_error=e)
                entry["codecs"][bc.tri_label(metric)] = bounded_entry(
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
            bc.log(f"bounded {item.name} E={e}")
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
    return bc.md_table(["grid", "E"] + names, out)


def verdicts(rows):
    """A sentence per row: the smallest .tri against the smallest peer within the bound."""
    lines = []
    for entry in rows:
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
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="jacksboro at E = 20 only")
    parser.add_argument("--grids", type=pathlib.Path,
                        help="folder of extra elevation grids (.npy, TIFF)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    bc.warm_up()
    grids = [bc.builtin_image("jacksboro")]
    if args.grids:
        grids += bc.folder_grids(args.grids)
    log = []
    rows = run_bounded(grids, (20,) if args.quick else (1, 5, 20), log)
    command = "python tools/bench_bounded.py" + (" --quick" if args.quick else "")
    text = "\n\n".join([
        "## Error-bounded coding of elevation grids",
        f"Generated by `{command}` in {time.perf_counter() - t0:.0f} s; codec "
        f"{bc.codec_identity()}.",
        "Bytes to keep every sample within E of the original; the bound is checked on the "
        "decoded data for every codec. .tri uses `max_error=E` with the default metric "
        "and with MAE (pts = points as a share of the pixels, s = encode+decode time). "
        "LERC `level=E`, SZ3 `mode=\"abs\"`, ZFP fixed-accuracy `level=E`, JPEG-LS "
        "`level=floor(E)` (near) on the integer grid shifted to uint16. SZ3's stream does "
        "not store shape or dtype (needed to decode); the other sizes are whole files.",
        bounded_table(rows),
        verdicts(rows),
        "Checked in every run: every codec's decoded grid is within E; a looser "
        "`max_error` never needs more points. Findings:",
        "\n".join(f"- {line}" for line in log) if log else "- none.",
    ]) + "\n"
    (bc.DOCS / "bench_bounded.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
