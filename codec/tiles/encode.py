"""Tiled encoding: each border refined as a line from its samples alone, each tile's
inside refined around its borders.

Tiles are ``T + 1`` samples a side and overlap by one row or column. A border between
two tiles (and the raster's own edge) is refined alone as a one-row image, a function of
its samples and the targets only: both tiles compute it, get the same vertices, insert
exactly those (`codec.refine.Refiner.insert`) and refine only their inside. So tiles need
nothing from each other: one task a tile. No border pixel can become a vertex of a tile:
the refiner is given, on the border, what the border vertices draw there, so its error
is zero and no pixel of it is ever a candidate. The border's pixels are drawn from its vertices alone (on a hull edge
every triangle's plane is the line between its two ends, section 9 of the spec), so both
tiles draw them alike: the same vertices, the same values, no crack and no T-junction.

Every task is a plain function of its inputs (`encode_edge`, `encode_tile`): the serial
loop calls them in turn and `codec.tiles.cluster` runs the same calls as Dask tasks, so
both give the same bytes.
"""
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .. import encoder, quantize, raster, targets as target_rules, voids
from .. import format as fmt
from ..format import metric_id
from ..options import metric_for
from ..quantize import Quantizer
from ..refine import Refiner
from .layout import Layout


@dataclass(frozen=True)
class Targets:
    """One level's error targets in sample units, the quantizer shared by every tile and
    the metric.

    ``rmse`` holds a PSNR target too, converted with the raster's peak: all must hold
    (`codec.targets.strictest_rmse`).
    """
    max_error: float
    rmse: float
    metric: int
    quantizer: Quantizer

    def coded(self, n_samples):
        """Refinement targets ``(sse, max error)`` in coded units (-1: none)."""
        return target_rules.coded_stops(self.rmse, self.max_error, self.quantizer.step,
                                        n_samples)

    def met(self, original, decoded, owned):
        """Targets met by ``decoded``, its squared error counted against ``owned`` pixels'
        worth of budget (the pixels no earlier tile holds)."""
        return target_rules.meets_share(original, decoded, self.rmse, self.max_error, owned,
                                        self.quantizer.channels)


def minmax(pixels, nodata=None):
    """``(lowest, highest)`` valid sample of a window (voids left out, `codec.voids`;
    ``(inf, -inf)`` if it has none), for the shared quantizer."""
    arr = np.asarray(pixels)
    valid = arr[~voids.mask_of(arr, nodata)]
    return (float(valid.min()), float(valid.max())) if valid.size else (math.inf, -math.inf)


def make_targets(dtype, channels, ranges, options, level=0):
    """The `Targets` of level ``level`` of a raster whose windows span ``ranges`` (`minmax`
    of each; only read for float samples and for PSNR on types other than 8/16-bit): the
    level-0 targets of ``options`` (`codec.TileOptions`) times ``coarsen ** level``."""
    dtype = np.dtype(dtype)
    lo = min((r[0] for r in ranges), default=0.0)
    hi = max((r[1] for r in ranges), default=0.0)
    if not lo <= hi:  # every sample a void
        lo = hi = 0.0
    rmse = target_rules.strictest_rmse(options.rmse, options.psnr,
                                       target_rules.peak(dtype, (lo, hi)))
    scale = float(options.coarsen) ** level
    max_error = None if options.max_error is None else options.max_error * scale
    rmse = None if rmse is None else rmse * scale
    if dtype.kind == "f" and 0 in (max_error, rmse):
        raise ValueError("an error of 0 cannot be asked of a tiled float grid: give "
                         "max_error or rmse > 0")
    probe = np.zeros((1, 2, channels), dtype)  # a window of the raster's range
    probe[0, 0], probe[0, 1] = lo, hi
    quantizer = quantize.choose(probe if channels > 1 else probe[:, :, 0], max_error, rmse)
    metric = metric_id(metric_for(options.metric, options.max_error))
    return Targets(max_error, rmse, metric, quantizer)


def _refine(refiner, original, draw, targets, owned, sse, err):
    """Refine until the decoded output (``draw`` of a `Refinement`) meets the targets."""
    return target_rules.refine_until_met(
        refiner, refiner.width * refiner.height, sse, err,
        lambda res: targets.met(original, draw(res), owned))


def encode_edge(line, targets):
    """Vertex positions inside a border of ``n`` samples (its two ends are vertices
    anyway), sorted: the line refined alone to the targets."""
    arr = np.asarray(line)
    n = max(arr.shape[:2])
    arr = arr.reshape((1, n) + arr.shape[2:])
    q = targets.quantizer
    refiner = Refiner(q.forward(arr), fmt.METRICS[targets.metric], 1)
    sse, err = targets.coded(n * q.channels)

    def draw(res):
        return encoder.decoded_image(res.points, res.values, q, n, 1)

    res = _refine(refiner, arr, draw, targets, n, sse, err)
    return np.sort(res.points[:, 0])[1:-1]


def encode_tile(pixels, targets, owned, nodata=None):
    """The .tri bytes of one tile.

    Its four borders are refined first (`encode_edge`), from their samples alone: the
    neighbour that shares a border refines the same samples to the same vertices. Voids
    (NaN, and samples equal to ``nodata``) go in the tile's ``VOID`` chunk and are filled
    first (`fill_voids`), each border from its own samples, so that both neighbours
    fill a shared border alike.

    Parameters
    ----------
    pixels : ndarray (h, w) or (h, w, channels)
        The tile's samples, borders included.
    targets : Targets
    owned : int
        Pixels whose squared error this tile answers for (its own, less the rows and
        columns an earlier tile holds): the whole raster's budget is the tiles' sum.
    """
    pixels = np.asarray(pixels)
    h, w = pixels.shape[:2]
    q = targets.quantizer
    mask = voids.mask_of(pixels, nodata)
    chunks = []
    if mask.any():
        chunks = [voids.void_chunk(mask, math.nan if nodata is None else nodata, q.dtype)]
        pixels = fill_voids(pixels, mask, q.offset)
    top, bottom = encode_edge(pixels[:1], targets), encode_edge(pixels[-1:], targets)
    left, right = encode_edge(pixels[:, :1], targets), encode_edge(pixels[:, -1:], targets)
    coded = q.forward(pixels)
    shown = coded.copy()
    border = np.zeros((h, w), bool)
    fixed = []
    for positions, fixed_at, n, side in (
            (top, lambda p: (p, 0), w, (0, slice(None))),
            (bottom, lambda p: (p, h - 1), w, (h - 1, slice(None))),
            (left, lambda p: (0, p), h, (slice(None), 0)),
            (right, lambda p: (w - 1, p), h, (slice(None), w - 1))):
        positions = np.asarray(positions, np.int64)
        fixed += [fixed_at(p) for p in positions]
        along = np.concatenate([[0], positions, [n - 1]])
        values = np.floor(coded[side][along] + 0.5).astype(np.int64)
        xy = np.stack([along, np.zeros_like(along)], axis=1)
        shown[side] = raster.rasterize_line(xy, values, n, 1)[0]
        border[side] = True
    # the border's true error counts against the tile's budget; the refiner sees none
    diff = (shown - coded)[border]
    sse, err = targets.coded(owned * q.channels)
    if sse >= 0:
        sse = max(0.0, sse - float(np.sum(diff * diff)))
    refiner = Refiner(shown, fmt.METRICS[targets.metric], 1)
    if fixed:
        refiner.insert(np.array(fixed, np.int64))

    def draw(res):
        return encoder.decoded_image(res.points, res.values, q, w, h)

    res = _refine(refiner, pixels, draw, targets, owned, sse, err)
    n = len(res.points)
    header = fmt.Header(w, h, q.channels, q.dtype, q.transform, targets.metric, q.step,
                        q.offset, encoder.level_sizes(n, 4), 1, chunks)
    return encoder.write(res.points, res.values, header)


def fill_voids(pixels, mask, corner):
    """A tile's samples with its voids filled: a void corner takes ``corner`` (the same
    in the four tiles that share it), each border the line through its valid samples and
    its corners (a function of the border alone, as its neighbour sees it), then the
    inside the harmonic fill of `codec.voids.fill` around the borders."""
    out = np.array(pixels)
    h, w = out.shape[:2]
    for y, x in ((0, 0), (0, w - 1), (h - 1, 0), (h - 1, w - 1)):
        out[y, x] = np.where(mask[y, x], corner, out[y, x])
    holes = mask.copy()
    holes[[0, 0, -1, -1], [0, -1, 0, -1]] = False
    for side in ((0, slice(None)), (h - 1, slice(None)), (slice(None), 0),
                 (slice(None), w - 1)):
        out[side] = _line_filled(out[side], holes[side])
    holes[[0, -1]] = False
    holes[:, [0, -1]] = False
    return voids.fill(out, holes)


def _line_filled(line, holes):
    """A border's samples, each channel's holes linearly interpolated between its valid
    samples (its two ends are)."""
    arr = line.reshape(len(line), -1).astype(np.float64)
    holes = holes.reshape(len(line), -1)
    at = np.arange(len(line))
    for c in range(arr.shape[1]):
        valid = ~holes[:, c]
        arr[:, c] = np.interp(at, at[valid], arr[valid, c])
    if line.dtype.kind != "f":
        arr = np.rint(arr)
    return arr.astype(line.dtype).reshape(line.shape)


def plan(layout, source, options, call, window):
    """Every task of a tile set, as ``call(function, *args)`` results; yields the tiles'
    in index order: the serial loop's calls run as the tiles are asked for (each tile's
    bytes can be written before the next is made), a Dask run's build its graph.

    ``window(level, rows, cols)`` gives a window's samples (or the task reading them).
    """
    dtype = layout.dtype
    ranges = []
    nodata = source.nodata
    # the windows' ranges: a float raster's quantizer, a PSNR's peak on other types than 8/16-bit
    if dtype.kind == "f" or (options.psnr is not None and dtype not in target_rules.FIXED_PEAKS):
        rows, cols = layout.grid(0)
        ranges = [call(minmax, window(0, r, c), nodata) for r in rows for c in cols]
    for level in range(layout.levels):
        targets = call(_targets_of, dtype, layout.channels, options, level, *ranges)
        rows, cols = layout.grid(level)
        for i, r in enumerate(rows):
            for j, c in enumerate(cols):
                owned = (r[1] - r[0] + (i == 0)) * (c[1] - c[0] + (j == 0))
                yield call(encode_tile, window(level, r, c), targets, owned, nodata)


def _targets_of(dtype, channels, options, level, *ranges):
    return make_targets(dtype, channels, ranges, options, level)


def new_layout(source, tile, levels, georef=None):
    """The `Layout` of a source: ``levels`` None gives levels down to one tile; ``georef``
    None gives the source's own (a GeoTIFF's)."""
    shape = source.shape
    channels = 1 if len(shape) == 2 else shape[2]
    layout = Layout(int(shape[1]), int(shape[0]), int(tile), channels, np.dtype(source.dtype),
                    1 if levels is None else int(levels),
                    source.georef if georef is None else georef)
    layout.validate()
    if levels is None:  # down to the level of one tile
        while max(layout.shape(layout.levels - 1)) > tile + 1:
            layout = dataclasses.replace(layout, levels=layout.levels + 1)
    return layout
