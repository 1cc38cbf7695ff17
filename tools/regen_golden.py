#!/usr/bin/env python3
"""Regenerate the conformance files in tests/data/conformance (never run by the tests).

Each case is a small .tri file; md5.txt records, per file, the MD5 of the decoded samples
(C-order bytes of the decoded array), its shape and dtype. Run it only after a deliberate
format change, and say so in the commit.
"""
import hashlib
import sys
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import codec  # noqa: E402
from codec import encoder, format as fmt  # noqa: E402
from codec.refine import refine  # noqa: E402

DATA = ROOT / "tests" / "data"
OUT = DATA / "conformance"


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
    }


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


if __name__ == "__main__":
    main()
