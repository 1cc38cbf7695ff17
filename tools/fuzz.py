#!/usr/bin/env python3
"""Mutation fuzzer for the .tri decoder: every input must decode or raise TriFormatError.

Mutations: truncation, bit flips (with both CRCs repaired half of the time so the damage
reaches the header and stream parsers), random bytes, spans removed or duplicated.
The tests run a short fixed-seed pass; run a long one with, for example,
``python tools/fuzz.py --iterations 20000 --seed 7``.
"""
import argparse
import sys
import time
import warnings
import zlib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import codec  # noqa: E402
from codec import format as fmt  # noqa: E402


def sample_files():
    """A few small valid files: gray, RGB, 16-bit, float, a line and a 1x1 image."""
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:24, 0:32]
    gray = (120 + 60 * np.sin(x / 4.0) * np.cos(y / 5.0)).astype(np.uint8)
    rgb = np.stack([gray, 255 - gray, gray // 2], axis=2)
    return [codec.encode(gray, points=80), codec.encode(rgb, points=60),
            codec.encode(gray.astype(np.uint16) * 200, points=50),
            codec.encode((gray / 3.0 - 20).astype(np.float32), max_error=2.0),
            codec.encode(rng.integers(0, 255, (1, 40)).astype(np.uint8), points=10),
            codec.encode(np.array([[7]], np.uint8))]


def repair_crcs(data):
    """Recompute the header and stream CRCs, so that damage gets past them."""
    try:
        scanned = fmt.scan_layout(data)
    except fmt.TriFormatError:
        scanned = None
    if scanned is None:
        return data
    _, crc_at, length = scanned
    data = bytearray(data)
    data[crc_at:crc_at + 4] = zlib.crc32(bytes(data[:crc_at])).to_bytes(4, "big")
    start, stop = crc_at + 4, crc_at + 4 + length
    if stop + 4 <= len(data):
        data[stop:stop + 4] = zlib.crc32(bytes(data[start:stop])).to_bytes(4, "big")
    return bytes(data)


MUTATIONS = ("truncated", "bits flipped", "bits flipped, CRCs repaired",
             "4 random bytes, CRCs repaired", "span dropped, CRCs repaired",
             "span duplicated, CRCs repaired")


def mutate(data, rng):
    return mutate_as(data, rng, rng.integers(len(MUTATIONS)))


def mutate_as(data, rng, kind):
    """``data`` damaged in the way ``MUTATIONS[kind]`` names."""
    if kind == 0:
        return data[:rng.integers(len(data))]
    if kind in (1, 2):
        buf = bytearray(data)
        for _ in range(rng.integers(1, 4)):
            i = rng.integers(len(buf))
            buf[i] ^= 1 << rng.integers(8)
        return repair_crcs(bytes(buf)) if kind == 2 else bytes(buf)
    if kind == 3:
        buf = bytearray(data)
        i = rng.integers(len(buf))
        buf[i:i + 4] = rng.integers(0, 256, 4, dtype=np.uint8).tobytes()
        return repair_crcs(bytes(buf))
    a, b = sorted(rng.integers(0, len(data), 2))
    if kind == 4:  # drop a span
        return repair_crcs(data[:a] + data[b:])
    return repair_crcs(data[:b] + data[a:b] + data[b:])  # duplicate a span


def run(iterations, seed, slow=2.0):
    """Decode ``iterations`` mutants; returns a list of failures (input, exception)."""
    rng = np.random.default_rng(seed)
    files = sample_files()
    failures = []
    for _ in range(iterations):
        data = mutate(files[rng.integers(len(files))], rng)
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", codec.TruncatedFileWarning)
                codec.decode(data)
        except codec.TriFormatError:
            pass
        except Exception as exc:  # anything else is a decoder bug
            failures.append((data, repr(exc)))
        if time.perf_counter() - start > slow:
            failures.append((data, "slow decode"))
    return failures


def hostile_files():
    """Hand-made files that lie or ask for much: ``(name, bytes)``.

    Headers whose point count or size is all there is, legal files of a large image, the
    most levels the format allows with one point each, random bytes after a valid start.
    """
    from codec.encoder import write
    rng = np.random.default_rng(5)
    out = []

    def header(w, h, levels, dtype=np.uint8, channels=1):
        return fmt.Header(w, h, channels, np.dtype(dtype), 0, 0, 1.0, 0.0,
                          [len(fmt.corners(w, h)), *levels])

    def coded(h, points):
        corners = np.array(fmt.corners(h.width, h.height), np.int64)
        xy = np.concatenate([corners, points]) if len(points) else corners
        return write(xy, np.zeros((len(xy), h.channels), np.int64), h)

    big = header(8192, 8192, [(1 << 26) - 4])
    out.append(("2^26 points announced, no stream", fmt.pack_file(big, b"")))
    out.append(("2^26 points announced, 1 KiB of stream",
                fmt.pack_file(big, rng.integers(0, 256, 1024, dtype=np.uint8).tobytes())))
    out.append(("4096x4096, 4 corners (legal)", coded(header(4096, 4096, []), [])))
    out.append(("4096x4096 RGBA float64, 4 corners (legal)",
                coded(header(4096, 4096, [], np.float64, 4), [])))
    h = header(4096, 4096, [1] * fmt.MAX_LEVELS)
    cells = rng.choice(4094 * 4094, fmt.MAX_LEVELS, replace=False)
    points = np.stack([1 + cells % 4094, 1 + cells // 4094], axis=1)
    out.append((f"4096x4096, {fmt.MAX_LEVELS} one-point levels (legal)", coded(h, points)))
    row = np.stack([np.arange(1, 4095), np.full(4094, 2048)], axis=1)
    h = header(4096, 4096, [4094] + [1] * (fmt.MAX_LEVELS - 1))
    out.append((f"4096x4096, a 4094-point row then {fmt.MAX_LEVELS - 1} one-point levels",
                coded(h, np.concatenate([row, points[:fmt.MAX_LEVELS - 1] // [1, 2] * [1, 2]
                                         + [0, 1]]))))
    start = fmt.SIGNATURE + bytes([fmt.VERSION])
    for n in (16, 64, 1024):
        out.append((f"signature, version, {n} random bytes",
                    start + rng.integers(0, 256, n, dtype=np.uint8).tobytes()))
    return out


def _outcome(data):
    """``(outcome, seconds, peak bytes traced)`` of decoding ``data``."""
    import tracemalloc
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", codec.TruncatedFileWarning)
            codec.decode(data)
        outcome = "truncated, decoded" if caught else "decoded"
    except codec.TriFormatError as exc:
        outcome = f"TriFormatError [{exc.rule}]" if exc.rule else "TriFormatError (limit " \
            "or truncation)"
    except Exception as exc:  # a decoder bug: the report shows it
        outcome = f"BUG {type(exc).__name__}"
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return outcome, seconds, peak


def _measured(data, hostile):
    """`_outcome` of ``data``; a hostile file is decoded once before, so that the time
    is the decode's, not numba's first load of its kernels for that sample type."""
    if hostile:
        _outcome(data)
    return _outcome(data)


def report(per_class, seed, path):
    """Decode ``per_class`` mutants of each kind and the hand-made hostile files; write
    the table of outcomes, slowest and largest decodes to ``path`` (markdown)."""
    from collections import Counter
    from bench_common import machine_facts, md_table
    rng = np.random.default_rng(seed)
    files = sample_files()
    classes = [(name, [mutate_as(files[rng.integers(len(files))], rng, kind)
                       for _ in range(per_class)]) for kind, name in enumerate(MUTATIONS)]
    classes.append(("truncated at every offset", [f[:cut] for f in files
                                                   for cut in range(len(f))]))
    hostile = {name for name, _ in hostile_files()}
    classes += [(name, [data]) for name, data in hostile_files()]
    for data in files:
        _outcome(data)  # numba loads its kernels
    rows = []
    total = 0
    for name, inputs in classes:
        outcomes, slowest, largest = Counter(), (0.0, 0), (0, 0)
        for data in inputs:
            outcome, seconds, peak = _measured(data, name in hostile)
            outcomes[outcome] += 1
            slowest = max(slowest, (seconds, len(data)))
            largest = max(largest, (peak, len(data)))
        total += len(inputs)
        rows.append([name, len(inputs), "; ".join(f"{k}: {v}" for k, v in
                                                  outcomes.most_common()),
                     f"{1000 * slowest[0]:.1f} ms ({slowest[1]} B)",
                     f"{largest[0] / 2 ** 20:.1f} MiB ({largest[1]} B)",
                     f"{largest[0] / max(largest[1], 1):,.0f}"])
        print(rows[-1], flush=True)
    text = f"""# Hostile inputs: what the decoder does with them

Written by `python tools/fuzz.py --report --per-class {per_class} --seed {seed}` ({total}
inputs): each input goes through `codec.decode` (default limit of {fmt.MAX_PIXELS} pixels).
Mutants are made from the six small files of `tools/fuzz.py` (gray, RGB, 16-bit, float, a
line, 1x1); the hand-made files are `fuzz.hostile_files()`. Memory is the peak traced by
`tracemalloc` during the decode (numpy's arrays; numba's few temporaries are not traced),
and the last column its ratio to the input's size (a 4096x4096 8-bit picture is 16 MiB, in
RGBA float64 512 MiB). Hand-made files are timed on their second decode. Any outcome other
than a decode or a `TriFormatError` would be listed as BUG. The coverage-guided fuzzer is
`tools/fuzz_atheris.py`.

{md_table(["class", "inputs", "outcomes", "slowest decode (its size)",
           "largest decode memory (its size)", "memory / size"], rows)}

{machine_facts()}
"""
    Path(path).write_text(text)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--report", nargs="?", const=str(
        Path(__file__).resolve().parent.parent / "docs" / "bench_hostile.md"),
        help="write the table of outcomes per input class (default docs/bench_hostile.md)")
    parser.add_argument("--per-class", type=int, default=2000,
                        help="mutants of each kind for --report")
    args = parser.parse_args()
    if args.report:
        report(args.per_class, args.seed, args.report)
        return
    failures = run(args.iterations, args.seed)
    for data, error in failures[:20]:
        print(f"{error}: {data[:60].hex()}...")
    print(f"{args.iterations} mutants, {len(failures)} failures")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
