#!/usr/bin/env python3
"""Regenerate the conformance files in tests/data/conformance (never run by the tests).

Each case is a small .tri file; md5.txt records, per file, the MD5 of the decoded samples
(C-order bytes of the decoded array), its shape and dtype. ``invalid/`` holds files that
break exactly one rule of the spec each, named in ``invalid/rules.txt``; the tool checks
that the reference decoder rejects each for that rule. Run it only after a deliberate
format change, and say so in the commit.
"""
import hashlib
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import codec  # noqa: E402
from codec import encoder, entropy, format as fmt  # noqa: E402
from codec.refine import refine  # noqa: E402

DATA = ROOT / "tests" / "data"
OUT = DATA / "conformance"
INVALID = OUT / "invalid"


def grid_ties():
    """A regular grid of vertices (every cell cocircular): pins the Delaunay tie rule."""
    width, height = 17, 13
    xy = [(x, y) for y in range(0, height, 3) for x in range(0, width, 4)]
    corners = fmt.corners(width, height)
    rest = [p for p in xy if p not in corners]
    points = np.array(corners + rest, np.int64)
    values = (points[:, :1] * 7 + points[:, 1:] * 13) % 251
    header = fmt.Header(width, height, 1, np.dtype(np.uint8), 0, 0, 1.0, 0.0,
                        encoder.level_sizes(len(points), 4))
    return encoder.write(points, values, header)


def single_level(moon):
    """Every point in one level: the best non-progressive file."""
    return codec.encode(moon, points=200, levels=1)


def with_chunks(moon):
    """Ancillary chunks, known and unknown, which decoders skip."""
    return codec.encode(moon[:20, :24], points=30, chunks=[(b"zzzz", b"skip me"),
                                                           (b"abcd", bytes(range(40)))])


def grid2(moon):
    """New points on a 2-pixel grid, as small byte budgets make them."""
    res = refine(moon, "SVS", points=120, grid=2)
    header = fmt.Header(64, 64, 1, np.dtype(np.uint8), 0, 2, 1.0, 0.0,
                        encoder.level_sizes(len(res.points), 4), grid=2)
    return encoder.write(res.points, res.values, header)


def cases():
    moon = np.asarray(Image.open(DATA / "moon-64.png"))
    rgb = np.asarray(Image.open(DATA / "astronaut-rgb-64.png"))
    dem = np.load(DATA / "jacksboro-dem-48.npy")
    rng = np.random.default_rng(3)
    return {
        "gray8-moon": codec.encode(moon, points=300),
        "rgb8-astronaut": codec.encode(rgb, points=400),
        "gray16-moon": codec.encode(moon.astype(np.uint16) * 257, max_error=300),
        "f32-dem": codec.encode(dem, max_error=2.0),
        "line-1x50": codec.encode(rng.integers(0, 256, (1, 50)).astype(np.uint8), points=12),
        "column-30x1": codec.encode(rng.integers(0, 256, (30, 1)).astype(np.uint8), points=9),
        "single-1x1": codec.encode(np.array([[200]], np.uint8)),
        "grid-ties": grid_ties(),
        "grid2-moon": grid2(moon),
        "single-level": single_level(moon),
        "chunks-skipped": with_chunks(moon),
    }


# ---- files that break one rule each ----------------------------------------------------

def raw_header(width=16, height=12, layout=0, metric=0, grid=1, step=b"\x01\x00",
               levels=(3,), chunks=b""):
    """Header field bytes written by hand, so that they can break the rules."""
    v = fmt.pack_varint
    return (v(width) + v(height) + bytes([layout, metric]) + v(grid) + step + v(len(levels))
            + b"".join(v(n) for n in levels) + chunks)


def assemble(fields, stream, version=fmt.VERSION, length=None):
    """Signature, version, fields, stream length (the stream's, or ``length``), both CRCs."""
    head = (fmt.SIGNATURE + bytes([version]) + fields
            + fmt.pack_varint(len(stream) if length is None else length))
    return (head + struct.pack(">I", zlib.crc32(head)) + stream
            + struct.pack(">I", zlib.crc32(stream)))


def tokens(corner_values, *levels):
    """A gray stream: corner residuals, then per level (gap, residual) pairs."""
    banks = [1] * len(corner_values)
    values = [fmt.zigzag(v) for v in corner_values]
    for level in levels:
        for gap, residual in level:
            banks += [0, 1]
            values += [gap, fmt.zigzag(residual)]
    return entropy.encode_stream(banks, values, 1)


GOOD_STREAM = tokens([10, 20, 30, 40], [(5, 1), (40, -2), (60, 3)])


def invalid_cases():
    good = assemble(raw_header(), GOOD_STREAM)
    flipped_crc = bytearray(good)
    flipped_crc[len(good) - len(GOOD_STREAM) - 5] ^= 1
    stream_flip = bytearray(good)
    stream_flip[-6] ^= 0x40
    return {
        "signature": ("signature", b"\x89TX" + good[3:]),
        "version-5": ("version", good[:3] + b"\x05" + good[4:]),
        "version-3": ("version", fmt.V3_SIGNATURE + good[4:]),
        "varint-not-minimal": ("varint", assemble(b"\x90\x00" + raw_header()[1:],
                                                  GOOD_STREAM)),
        "width-0": ("header-range", assemble(raw_header(width=0), GOOD_STREAM)),
        "reserved-bit": ("header-range", assemble(raw_header(layout=0x80), GOOD_STREAM)),
        "sample-type-5": ("header-range", assemble(raw_header(layout=5 << 2), GOOD_STREAM)),
        "metric-12": ("header-range", assemble(raw_header(metric=12), GOOD_STREAM)),
        "grid-0": ("header-range", assemble(raw_header(grid=0), GOOD_STREAM)),
        "ycocg-gray": ("header-range", assemble(raw_header(layout=0x20), GOOD_STREAM)),
        "level-empty": ("header-range", assemble(raw_header(levels=(3, 0)), GOOD_STREAM)),
        "too-many-points": ("too-many-points",
                            assemble(raw_header(width=3, height=3, levels=(6,)), GOOD_STREAM)),
        "step-overflow": ("value-overflow",
                          assemble(raw_header(step=fmt.pack_varint(1 << 32) + b"\x00"),
                                   GOOD_STREAM)),
        "float-step-overflow": ("value-overflow", assemble(raw_header(
            layout=3 << 2, step=struct.pack(">dd", 1e30, 0.0)), GOOD_STREAM)),
        "chunk-not-letters": ("chunk", assemble(raw_header(layout=0x40, chunks=b"\x01ab1d\x00"),
                                                GOOD_STREAM)),
        "chunk-critical": ("chunk", assemble(raw_header(layout=0x40, chunks=b"\x01ABCD\x00"),
                                             GOOD_STREAM)),
        "chunk-count-0": ("chunk", assemble(raw_header(layout=0x40, chunks=b"\x00"),
                                            GOOD_STREAM)),
        "header-crc": ("header-crc", bytes(flipped_crc)),
        "stream-crc": ("stream-crc", bytes(stream_flip)),
        "gap-outside": ("position", assemble(raw_header(), tokens(
            [10, 20, 30, 40], [(5, 1), (40, -2), (400, 3)]))),
        "corner-repeated": ("position", assemble(raw_header(levels=(1,)), tokens(
            [10, 20, 30, 40], [(15, 1)]))),  # grid index 15 is the corner (15, 0)
        "point-repeated": ("position", assemble(raw_header(levels=(2, 1)), tokens(
            [10, 20, 30, 40], [(20, 1), (30, 0)], [(20, 5)]))),
        "value-too-large": ("value-range", assemble(raw_header(), tokens(
            [1 << 31, 20, 30, 40], [(5, 1), (40, -2), (60, 3)]))),
        "stream-extra-bytes": ("stream-length", assemble(raw_header(), GOOD_STREAM + bytes(5))),
        "stream-cut-short": ("stream-length", assemble(raw_header(), GOOD_STREAM[:-6])),
        "stream-length-too-big": ("header-range", assemble(raw_header(), GOOD_STREAM,
                                                           length=1 << 32)),
        "trailing-data": ("trailing-data", good + b"\x00"),
    }


def check_rejected(name, rule, data):
    try:
        codec.decode(data, strict=True)
    except fmt.TriFormatError as exc:
        if exc.rule != rule:
            raise SystemExit(f"invalid/{name}.tri breaks [{exc.rule}], not [{rule}]: {exc}")
        return
    raise SystemExit(f"invalid/{name}.tri decodes: it must break [{rule}]")


def digest(array):
    return hashlib.md5(np.ascontiguousarray(array).tobytes()).hexdigest()


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    lines = []
    for name, data in cases().items():
        (OUT / f"{name}.tri").write_bytes(data)
        decoded = codec.decode(data)
        shape = "x".join(map(str, decoded.shape))
        lines.append(f"{digest(decoded)}  {name}.tri  {shape}  {decoded.dtype}")
    (OUT / "md5.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    INVALID.mkdir(exist_ok=True)
    for old in INVALID.glob("*.tri"):
        old.unlink()
    rules = []
    codec.decode(assemble(raw_header(), GOOD_STREAM), strict=True)  # the base is valid
    for name, (rule, data) in invalid_cases().items():
        check_rejected(name, rule, data)
        (INVALID / f"{name}.tri").write_bytes(data)
        rules.append(f"{name}.tri {rule}")
    (INVALID / "rules.txt").write_text("\n".join(rules) + "\n")
    print(f"{len(rules)} must-reject files in {INVALID.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
