#!/usr/bin/env python3
"""Write the tile-set conformance files (format_spec/tiles.md, section 6).

tests/data/tiles/*.tts and md5.json (the MD5 of every level's decoded samples); run
after a deliberate change of the tile set or core format, and commit the result.

    .venv/bin/python tools/regen_tiles_golden.py
"""
import hashlib
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from codec import tiles  # noqa: E402

OUT = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "tiles")


def _dem(h, w):
    yy, xx = np.mgrid[0:h, 0:w]
    return (300 + 40 * np.sin(xx / 9.0) * np.cos(yy / 11.0) + 0.5 * yy).astype(np.float32)


def cases():
    """Name -> (raster, options): a float DEM of 3 levels with narrow last tiles, 16-bit
    heights, and 8-bit RGB (YCoCg-R tiles)."""
    yy, xx = np.mgrid[0:37, 0:45]
    rgb = np.stack([xx * 5, yy * 6, (xx + yy) * 3], axis=-1).clip(0, 255).astype(np.uint8)
    return {
        "dem-f32-3levels.tts": (_dem(41, 50), dict(tile=16, max_error=0.5)),
        "heights-u16.tts": ((_dem(30, 34) * 10).astype(np.uint16),
                            dict(tile=12, max_error=4, levels=2)),
        "rgb-u8.tts": (rgb, dict(tile=16, psnr=40, levels=1)),
    }


def main():
    os.makedirs(OUT, exist_ok=True)
    md5 = {}
    for name, (raster, options) in cases().items():
        path = os.path.join(OUT, name)
        tiles.encode_tiles(raster, path, **options)
        with tiles.TileSet(path) as ts:
            md5[name] = [hashlib.md5(np.ascontiguousarray(ts.read(level=k)).astype(
                ts.layout.dtype.newbyteorder("<")).tobytes()).hexdigest()
                for k in range(ts.layout.levels)]
        print(f"{name}: {os.path.getsize(path)} bytes, {len(md5[name])} levels")
    with open(os.path.join(OUT, "md5.json"), "w") as f:
        json.dump(md5, f, indent=1, sort_keys=True)
        f.write("\n")


if __name__ == "__main__":
    main()
