"""A small synthetic georeferenced DEM as a terrain layer, for the terrain browser test
and the screenshot script (run with the project's .venv).

``terrain_layer.py OUTDIR [--max-error E] [--samples N] [--seed S] [--normals]`` writes
the layer with `codec.tiles.terrain.write_terrain` and prints one JSON object: the
layer's ``bounds``, ``maxZoom``, ``tile``, ``maxError`` (metres, the finest level's
bound) and ``samples``: N ``[lon, lat, height]`` of DEM samples drawn at random (seeded).

The DEM's pixel centres are the finest level's tile grid points (its spacing is
180 / (2**Z * T) degrees, its first centre on a grid line), so the layer's heights at
those points are the DEM's own samples, not a resampling: a height sampled there is
within the level's bound of the DEM, with nothing of interpolation to allow for.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from codec.metadata import MODEL_GEOGRAPHIC, Georef  # noqa: E402
from codec.tiles.terrain import write_terrain  # noqa: E402

TILE = 64
MAX_ZOOM = 10
SIZE = 129  # samples a side: about 2 x 2 tiles of the finest level


def synthetic_dem(size):
    """Hills and a ridge, 500..1400 m: smooth enough to mesh, rough enough to need points."""
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    hills = 300 * np.sin(xx / 15.0) * np.cos(yy / 19.0)
    ridge = 250 * np.exp(-((xx - 0.6 * yy - 40) / 12.0) ** 2)
    return (800 + hills + ridge + 20 * np.sin(xx / 3.1 + yy / 4.3)).astype(np.float32)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("out")
    parser.add_argument("--max-error", type=float, default=1.0)
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--seed", type=int, default=24)
    parser.add_argument("--normals", action="store_true")
    args = parser.parse_args()
    dem = synthetic_dem(SIZE)
    step = 180 / (2 ** MAX_ZOOM * TILE)
    # the north-west pixel centre on a grid line near 7 E, 46.1 N
    west = -180 + round((7.0 + 180) / step) * step
    north = -90 + round((46.1 + 90) / step) * step
    georef = Georef((step, 0, west - step / 2, 0, -step, north + step / 2), epsg=4326,
                    model=MODEL_GEOGRAPHIC)
    grid = write_terrain(dem, args.out, max_error=args.max_error, tile=TILE, max_zoom=MAX_ZOOM,
                         normals=args.normals, georef=georef)
    rng = np.random.default_rng(args.seed)
    rows = rng.integers(0, SIZE, args.samples)
    cols = rng.integers(0, SIZE, args.samples)
    print(json.dumps({
        "bounds": list(grid.bounds), "maxZoom": grid.max_zoom, "tile": TILE,
        "maxError": args.max_error,
        "samples": [[west + c * step, north - r * step, float(dem[r, c])]
                    for r, c in zip(rows, cols)],
    }))


if __name__ == "__main__":
    main()
