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


def mutate(data, rng):
    kind = rng.integers(6)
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


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    failures = run(args.iterations, args.seed)
    for data, error in failures[:20]:
        print(f"{error}: {data[:60].hex()}...")
    print(f"{args.iterations} mutants, {len(failures)} failures")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
