"""Image -> .tri bytes: quantize, refine, check the decoded result, write the levels."""
import collections
import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from . import entropy, fit, quantize, raster, relocate, voids, targets as target_rules
from . import format as fmt
from .mesh import ProgressiveMesh
from .format import metric_id
from .metrics import METRICS
from .decoder import decode, read_info
from .options import DEFAULT_DENSITY, DEFAULT_METRIC, EncodeOptions, metric_for
from .refine import Refiner, point_budget

MIN_BITS_PER_POINT = 6  # no file here has cost less: bounds the points a byte budget buys
GRID_DENSITY = 0.009
"""A point or byte budget expected to give fewer points than this share of the pixels
puts new points on a 2-pixel grid: positions then cost about 2 bits less, which buys
20-25% more points in the same bytes. Measured with relocation
(`codec.options.DEFAULT_EFFORT`) on camera and astronaut (gray), grid 2 against grid 1:
+0.5-1.1 dB at 0.03-0.05 bpp, -0.05..+0.2 dB at 0.1 bpp (0.7% expected), -0.5 dB at
0.15 bpp (1.1%)."""
TYPICAL_BITS_PER_POINT = 14  # to guess the points a byte budget buys (12-16 measured)
LEVEL_GROWTH = 8.0
"""Points grow 8x a level. Finer schedules cost more bytes at equal points (which level a
point is in is information; `tools/bench_format.py` measures it), and since a partial
level draws too they gain little: on camera at 6 KB, x2 cost 0.25 dB on the whole file
for -1.3 to +0.75 dB at prefixes of 17-50% of it."""
FIRST_LEVEL = 16
"""Fewest points of the level after the corners. A level costs bytes of its own (which
level each point is in is information; in format 3 also a chunk and a coder flush, when
this was measured); levels counted down from
the last one, with none smaller than this, gave +0.1-0.3 dB at 0.05 bpp and +0.0-0.04 dB
at 0.1 bpp on camera, astronaut, coffee and moon (`max_bytes`), against levels counted up
from the corners (whose last level held 50-90% of the points)."""
FITS_KEPT = 8  # least-squares fits kept by `_Prefixes._fit` (each level's own, the whole)
RELOCATE_TRIES = 2  # relocations at fewer points when one pushes a file over max_bytes
Relocation = collections.namedtuple("Relocation", "passes radius compass")
"""What an effort level spends on moving points: `codec.relocate.relocate`'s parameters."""
EFFORTS = (None, Relocation(1, 1, False), Relocation(2, 2, True), Relocation(4, 2, True),
           Relocation(3, 2, False), Relocation(5, 2, False), Relocation(8, 3, False))
"""Relocation by effort, 0 (none) to `codec.targets.MAX_EFFORT`, each more work for a
better file. Against effort 4 (3 passes of every candidate within 2 steps: the default
before these levels, the same files) at equal bytes on camera, astronaut and coffee at
0.05 and 0.15 bpp, CPU time of the whole encode (machine shared by ~7 sessions):
1: -0.7..-1.4 dB in 0.27-0.33x; 2: -0.2..-0.5 dB in 0.45-0.7x; 3: -0.11..+0.02 dB in
0.67-0.88x; 5: +0.1-0.25 dB in 1.3-1.9x; 6: +0.2-0.4 dB in 3.1-3.6x."""
LANDING = 0.01  # an RMSE target is met within 1% below it (0.09 dB in PSNR)
RMSE_POWER = 0.5  # RMSE ~ points^-0.5, the first guess of a target's point count


def level_sizes(n_points, n_corners, growth=LEVEL_GROWTH, first=FIRST_LEVEL, most=None):
    """Points per level: the corners, then levels ``growth`` times larger each.

    Counted down from the whole: level ends at ``n_points``, ``n_points / growth``,
    ``n_points / growth**2``... (rounded), down to the last end that leaves at least
    ``first`` points after the corners, and at most ``most`` levels after the corners.
    So the last level holds about ``1 - 1/growth`` of the points, whatever their count,
    and no level is empty.
    """
    ends = [n_points]
    while (ends[-1] / growth - n_corners >= first
           and (most is None or len(ends) < most) and len(ends) < fmt.MAX_LEVELS):
        ends.append(int(round(ends[-1] / growth)))
    bounds = [n_corners] + ends[::-1]
    return [n_corners] + [b - a for a, b in zip(bounds, bounds[1:]) if b > a]


def write(points, values, header, earlier=()):
    """Bytes of a .tri file for points in level order (corners first).

    ``values`` are what the vertices should have at the end, in coded steps of
    ``header.step`` (floats are rounded to each level's value unit, `Header.units`).
    ``earlier[k]``, for levels ``k`` before the last: what the vertices of levels
    ``0..k`` should have once level ``k`` is decoded (the fit for their own mesh); a
    level's new points are coded towards it, and a level with ``header.corrections``
    corrects the vertices before it towards it. Without it, ``values`` serve.
    """
    mesh = ProgressiveMesh(header.width, header.height, header.channels)
    scan = fmt.Scan(header.grid_width, header.grid_height)
    values = np.asarray(values)
    stream_order = np.zeros(0, np.int64)  # row of ``points`` of each mesh vertex
    banks, tokens = [], []
    start = 0
    for k, size in enumerate(header.level_points):
        target = np.asarray(earlier[k]) if k < len(earlier) else values
        units, coded = header.units(k), header.coded(k)
        rows = np.arange(start, start + size)
        if k == 0:  # the corners, in corner order, each predicted by the one before
            corner_order = [tuple(p) for p in points[:size]]
            rows = rows[[corner_order.index(c) for c in fmt.corners(header.width,
                                                                    header.height)]]
        else:  # ascending rank in the scan order, coded as gaps
            rank = scan.ranks(points[rows] // header.grid)
            order = np.argsort(rank, kind="stable")
            rows, rank = rows[order], rank[order]
        xy = points[rows]
        syntax = entropy.point_syntax(header, k)
        if k == 0:
            vals = np.zeros((size, header.channels), np.int64)
            before = np.zeros(header.channels, np.int64)
            steps = np.empty_like(vals)
            for i, row in enumerate(rows):
                steps[i] = _on_units(target[row] - before, units)
                vals[i] = before = before + steps[i] * units
        else:
            predicted = mesh.predict(xy)
            steps = np.where(coded, _on_units(target[rows] - predicted, units), 0)
            vals = predicted + steps * units
        point_tokens = np.empty((size, len(syntax)), np.int64)
        point_tokens[:, syntax == entropy.GAP_BANK] = (np.diff(rank, prepend=-1) - 1)[:, None] \
            if k else np.zeros((size, 0), np.int64)
        point_tokens[:, syntax != entropy.GAP_BANK] = fmt.zigzag(steps[:, coded])
        tokens.append(point_tokens.ravel())
        banks.append(np.tile(syntax, size))
        earlier_vertices = mesh.n
        mesh.add(xy, vals)
        stream_order = np.concatenate([stream_order, rows])
        correction = entropy.correction_syntax(header, k)
        if header.corrections[k] and len(correction) and earlier_vertices:
            old = mesh.values[:earlier_vertices]
            steps = _on_units(target[stream_order[:earlier_vertices]] - old, units)[:, coded]
            old[:, coded] += steps * units[coded]
            tokens.append(fmt.zigzag(steps).ravel())
            banks.append(np.tile(correction, earlier_vertices))
        start += size
    stream = entropy.encode_stream(np.concatenate(banks), np.concatenate(tokens),
                                   header.channels)
    return fmt.pack_file(header, stream)


def _on_units(difference, units):
    """``difference`` in whole ``units``, rounded half up."""
    return np.floor(np.asarray(difference, np.float64) / units + 0.5).astype(np.int64)


def decoded_image(points, values, quantizer, width, height):
    """What a decoder outputs for these points (the encoder's own rasterization)."""
    mesh = ProgressiveMesh(width, height, quantizer.channels, len(points))
    n_corners = len(fmt.corners(width, height))
    mesh.add(points[:n_corners], values[:n_corners])
    if len(points) > n_corners:
        mesh.add(points[n_corners:], values[n_corners:])
    return quantizer.inverse(mesh.draw())


def encode(image: npt.ArrayLike, options: EncodeOptions | None = None, *,
           chunks: Sequence[tuple[bytes, bytes]] = (),
           progress: Callable[[int], object] | None = None,
           report: Callable[["Encoded"], object] | None = None, **keywords: Any) -> bytes:
    """Encode an image or elevation grid as .tri bytes.

    The options below are the fields of `codec.EncodeOptions`: give them as keywords, or
    as ``options`` (keywords given beside it replace its fields).

    Parameters
    ----------
    image : ndarray, shape (h, w) or (h, w, channels)
        uint8, uint16, int16, float32 or float64 samples; 3-channel integer images are
        coded in YCoCg-R.
    metric : str, optional
        Refinement metric, one of `codec.METRICS`; by default `DEFAULT_METRIC`, or
        `codec.options.BOUNDED_METRIC` when ``max_error`` is given (`metric_for`).
    points, density : int, float, optional
        Point budget (corners included) or the fraction of the pixels.
    rmse, psnr, max_error : float, optional
        Targets met on the decoded output, quantization included. PSNR uses the peak 255
        or 65535 for 8/16-bit data and the data range otherwise; ``max_error`` bounds
        every channel of every pixel.
    max_bytes : int, optional
        The largest file (the most points) that fits this many bytes.
    effort : int
        0..`codec.targets.MAX_EFFORT`: the work spent moving the points once their count
        is chosen (`EFFORTS`; 0: none, fastest). Not done under ``max_error`` (its values
        are not refitted).
    levels : int, optional
        Most levels after the corners: 1 gives the best single-resolution file; by
        default levels grow `LEVEL_GROWTH` times, so that any prefix draws well.
    quality : float, optional
        0..100, a PSNR target on a monotone map (`codec.options.quality_psnr`).
    chunks : sequence of (bytes, bytes)
        Ancillary chunks (type, payload) stored in the header, see `codec.metadata`.
    progress : callable, optional
        Called with the number of points chosen so far.
    report : callable, optional
        Called once, with the `Encoded` figures of the file (what a decoder gives), for
        a caller to print what it reached.

    With no rule at all the encoder keeps `DEFAULT_DENSITY` of the pixels.
    """
    options = EncodeOptions.of(options, **keywords)  # checked when made
    image, chunks, voided = voids.prepare(image, chunks)  # filled; targets on valid samples
    rmse, psnr = voids.valid_targets(voided, options.rmse, options.target_psnr)
    image = quantize.check_image(image)
    targets = target_rules.Targets(image, rmse, psnr, options.max_error)
    quantizer = quantize.choose(image, options.max_error, targets.rmse)
    coded = quantizer.forward(image)
    height, width = image.shape[:2]
    n_pixels = width * height
    n_corners = len(fmt.corners(width, height))
    target_rules.check_points(options.points, n_corners)
    budget, bytes_only = _point_budget(options, n_pixels, n_corners, targets.any())
    metric = metric_for(options.metric, options.max_error)

    expected = options.max_bytes * 8 / TYPICAL_BITS_PER_POINT if bytes_only else budget
    # error targets keep every pixel available, so that any target can be met
    grid = 2 if not targets.any() and expected < GRID_DENSITY * n_pixels else 1
    refiner = Refiner(coded, metric, grid)
    # Coded-domain targets steer the refinement; the decoded image is then checked and
    # refinement continues if the colour transform or rounding left a target unmet.
    sse, err = targets.coded_stops(quantizer.step, coded.size)
    res = target_rules.refine_until_met(
        refiner, budget, sse, err,
        lambda res: not targets.any() or targets.met(
            image, decoded_image(res.points, res.values, quantizer, width, height)),
        progress)
    prefixes = _Prefixes(res, coded, image, quantizer, targets, metric_id(metric), grid,
                         fitted=options.max_error is None, levels=options.levels,
                         chunks=list(chunks))
    data = prefixes.best(options.max_bytes, int(options.effort))
    if targets.any() or report is not None:
        decoded = voids.unmask(decode(data, max_pixels=None), image, voided)
        if targets.any():  # a bound asked for holds on every sample, or the call fails
            targets.check(image, decoded, {"points": options.points, "density": options.density,
                                           "max_bytes": options.max_bytes})
        if report is not None:
            report(Encoded(len(data), read_info(data, max_pixels=None)["points"],
                           **targets.reached(image, decoded)))
    return data


def _point_budget(options, n_pixels, n_corners, has_targets):
    """``(budget, bytes_only)``: the most points ``options`` allow, and whether a byte
    budget is their only limit. With no rule at all, `DEFAULT_DENSITY` of the pixels; a
    byte budget alone allows the points of `MIN_BITS_PER_POINT` bits each."""
    density = options.density
    if (options.points is None and density is None and not has_targets
            and options.max_bytes is None):
        density = DEFAULT_DENSITY
    budget = max(point_budget(n_pixels, options.points, density), n_corners)
    bytes_only = options.max_bytes is not None and options.points is None and density is None
    if bytes_only:
        budget = min(budget, max(n_corners, int(options.max_bytes) * 8 // MIN_BITS_PER_POINT))
    return budget, bytes_only


@dataclasses.dataclass(frozen=True)
class Encoded:
    """What a file reached, measured on its decoded picture against the input: its
    ``size`` in bytes, its ``points``, ``rmse`` and ``max_error`` in sample units and
    ``psnr`` in dB (on the peak of `codec.targets.peak`; infinite for an exact file)."""
    size: int
    points: int
    rmse: float
    psnr: float
    max_error: float


@dataclasses.dataclass(frozen=True)
class _Values:
    """How vertex values are made: least-squares ``fitted`` on a value step ``factor``
    times the quantizer's, or the pixels' own (``fitted`` False, factor 1)."""
    fitted: bool
    factor: float
    quantizer: quantize.Quantizer


class _Prefixes:
    """Files made of the first n points of a refinement, and the choice of n.

    Vertex values are refitted by least squares for every prefix, unless a max-error
    bound is asked for (the fit lowers the squared error, not the largest one) or the
    fitted mesh misses a target the pixel values meet. Once n is chosen, the points of a
    fitted file are relocated (`best`). Nothing here changes after construction: each
    step is given the points (``res``) and the value rule (`_Values`) it works on.
    """

    def __init__(self, res, coded, image, quantizer, targets, metric, grid, fitted, levels,
                 chunks):
        self.res, self.coded, self.image, self.grid = res, coded, image, grid
        self.levels, self.chunks = levels, chunks
        self.targets, self.metric = targets, metric
        self.height, self.width = image.shape[:2]
        self.n_corners = len(fmt.corners(self.width, self.height))
        self._last_fit = []
        self.plain = _Values(False, 1.0, quantizer)
        self.mode = self.plain
        if fitted and self.width > 1 and self.height > 1:
            factor = 1.0
            if image.dtype.kind != "f":
                # integer samples: a coarser value step costs almost nothing against the
                # mesh's own error (the target's, or what the fitted mesh leaves)
                rmse = targets.rmse / quantizer.step if targets.rmse is not None else \
                    self._fitted_rmse(res, len(res.points))
                factor = quantize.value_factor(rmse)
            self.mode = _Values(True, factor, quantizer.coarser(factor))

    def _fitted_rmse(self, res, n):
        points, triangles, fitted = self._fit(res, n)
        values = fit.on_grid(fitted, self.coded)
        drawn = raster.rasterize(points, values, triangles, self.width, self.height)
        return float(np.sqrt(np.mean((drawn - self.coded) ** 2)))

    def _fit(self, res, n):
        """Points, triangles and least-squares values of the first ``n`` points of
        ``res``; the last few answers are kept (the full mesh and each level's own are
        asked for more than once)."""
        for kept_res, kept_n, kept in self._last_fit:
            if kept_res is res and kept_n == n:
                return kept
        points = res.points[:n]
        triangles, fitted = fit.delaunay_fit(points, self.coded, res.values[:n])
        kept = points, triangles, fitted
        self._last_fit = [(res, n, kept)] + self._last_fit[:FITS_KEPT - 1]
        return kept

    def values(self, res, n, mode):
        if not mode.fitted:
            return res.values[:n]
        return fit.on_grid(self._fit(res, n)[2], self.coded, mode.factor)

    def _own_values(self, res, end, mode):
        """The least-squares values of the mesh of the first ``end`` points, in units of
        ``mode.factor`` coded steps, clipped as `fit.on_grid` clips but not rounded:
        `write` rounds them to each level's unit."""
        lo = np.floor(self.coded.min(axis=(0, 1)) / mode.factor)
        hi = np.ceil(self.coded.max(axis=(0, 1)) / mode.factor)
        return np.clip(self._fit(res, end)[2] / mode.factor, lo, hi)

    def _value_plan(self, res, levels, mode):
        """Per level: its value shift and whether it corrects the levels before it
        (`fmt.Header`'s level fields).

        Each level's values are fitted for its own mesh (`data`), in a unit set by the
        header step's rule for that mesh's error (`quantize.value_factor`), and each
        level corrects the vertices before it; the last level in the header's unit, so
        that the finished file has the values of a single-level one. Against format 4's
        values (fitted for the finished mesh, one unit), on the same points (camera,
        astronaut-gray 512x512, 0.5 bpp): prefixes at 2-75% of the file +0.9 to +2.9 dB,
        the whole file -0.07 and +0.26 dB at equal bytes (1.6% more bytes, 6.1% fewer).
        Without the last level's corrections the whole file loses 2.1-4.5 dB; with
        corrections but one unit the prefixes gain up to 0.6 dB less for 3.0-4.7% more
        bytes.

        Chroma keeps the luma's density and unit: on astronaut and coffee at 0.1 bpp
        (max_bytes), a chroma unit twice as coarse lost 0.01-0.17 dB of weighted YCbCr
        PSNR (luma +0.24-0.38), four times 0.12, chroma left out of the last level 0.48-0.82
        (luma +0.8-1.6), or of a last level of 3/4 of the points 0.39."""
        n_levels = len(levels) - 1
        shifts, corrections = [0] * (n_levels + 1), [False] * (n_levels + 1)
        if mode.fitted and n_levels > 1:
            ends = np.cumsum(levels)
            for k in range(1, n_levels):
                factor = quantize.value_factor(self._fitted_rmse(res, ends[k]))
                shifts[k] = min(fmt.MAX_SHIFT, max(0, int(np.log2(factor / mode.factor))))
            corrections[1:] = [True] * n_levels
        return shifts, corrections

    def data(self, res, n, values, mode):
        q = mode.quantizer
        levels = level_sizes(n, self.n_corners, most=self.levels)
        shifts, corrections = self._value_plan(res, levels, mode)
        header = fmt.Header(self.width, self.height, q.channels, self.image.dtype, q.transform,
                            None, q.step, q.offset, levels, self.grid, self.chunks,
                            shifts, corrections)
        if header.has_params:  # the metric alone is not worth the params' bytes
            header.metric = self.metric
        earlier = ()
        if any(corrections):  # each level fitted for its own mesh
            earlier = [self._own_values(res, end, mode) for end in np.cumsum(levels)[:-1]]
        return write(res.points[:n], values, header, earlier)

    def _decoded(self, res, n, values, mode):
        """The decoded picture of the first ``n`` points of ``res`` with ``values``."""
        points, triangles, _ = self._fit(res, n)  # the mesh the fit was made on
        drawn = raster.rasterize(points, values, triangles, self.width, self.height)
        return mode.quantizer.inverse(drawn)

    def meets_targets(self, res, n, values, mode):
        """Do the fitted ``values`` of the first ``n`` points meet the targets, decoded?"""
        return self.targets.met(self.image, self._decoded(res, n, values, mode))

    def best(self, max_bytes, effort):
        """The file: the best prefix, its points then relocated as ``effort`` says."""
        mode = self.mode
        n = len(self.res.points)
        if mode.fitted and self.targets.any() and not self.meets_targets(
                self.res, n, self.values(self.res, n, mode), mode):
            mode = self.plain  # the pixel values are known to meet the targets
        n, data = self._best_prefix(self.res, mode, max_bytes)
        if not mode.fitted or EFFORTS[effort] is None:
            return data
        plain = self.res
        for _ in range(RELOCATE_TRIES):
            moved = self._relocated(plain, n, effort)
            values = self.values(moved, n, mode)
            if self.targets.any():
                if not self.meets_targets(moved, n, values, mode):
                    return data  # the file of unmoved points is known to meet them
                # relocation lowered the error: fewer of the moved points meet the target
                return self.data(moved, *self._shortest_prefix(moved, mode, n), mode)
            candidate = self.data(moved, n, values, mode)
            if max_bytes is None or len(candidate) <= max_bytes:
                return candidate
            # relocated points cost about 1% more: retry with fewer, with a margin
            n = max(self.n_corners, min(n - 1, int(0.995 * n * max_bytes / len(candidate))))
        return self._best_prefix(moved, mode, max_bytes)[1]  # the relocated prefix that fits

    def _relocated(self, res, n, effort):
        """The first ``n`` points of ``res`` moved as ``effort`` says (`EFFORTS`)."""
        step = EFFORTS[effort]
        points = relocate.relocate(self.coded, res.points[:n], grid=self.grid,
                                   passes=step.passes, radius=step.radius,
                                   compass=step.compass)
        at_points = fit.on_grid(self.coded[points[:, 1], points[:, 0]], self.coded)
        return dataclasses.replace(res, points=points, values=at_points)

    def _decoded_rmse(self, res, n, mode):
        """The fitted values of the first ``n`` points and the RMSE of their decoded
        picture, in sample units."""
        values = self.values(res, n, mode)
        decoded = self._decoded(res, n, values, mode)
        return values, self.targets.reached(self.image, decoded)["rmse"]

    def _shortest_prefix(self, res, mode, n):
        """``(m, values)``: about the fewest of the first ``n`` points of ``res`` (which
        meet the RMSE target, fitted) that meet it, within `LANDING` of it.

        The RMSE falls about as a power of the point count: each probe interpolates it
        in log-log between the prefixes known to miss and to meet, kept a sixteenth of
        the bracket inside it, so a few fits land where a bisection would take 15."""
        goal = self.targets.rmse
        lo, hi = self.n_corners - 1, n  # a prefix known to miss (or none) and one to meet
        lo_rmse = None
        values, hi_rmse = self._decoded_rmse(res, n, mode)
        while hi - lo > 1 and hi_rmse < goal * (1.0 - LANDING):
            if lo_rmse is None:
                guess = hi * (max(hi_rmse, 1e-3 * goal) / goal) ** (1.0 / RMSE_POWER)
            elif lo_rmse > hi_rmse > 0:  # log rmse linear in log n through both ends
                slope = np.log(hi_rmse / lo_rmse) / np.log(hi / lo)
                guess = lo * np.exp(np.log(goal / lo_rmse) / slope)
            else:
                guess = (lo + hi) / 2
            margin = max(1, (hi - lo) // 16)
            mid = int(round(min(max(guess, lo + margin), hi - margin))) if hi - lo > 2 \
                else lo + 1
            mid_values, mid_rmse = self._decoded_rmse(res, mid, mode)
            if mid_rmse <= goal:
                hi, hi_rmse, values = mid, mid_rmse, mid_values
            else:
                lo, lo_rmse = mid, mid_rmse
        return hi, values

    def _best_prefix(self, res, mode, max_bytes):
        """The prefix length and file: the fewest points meeting the targets, or the most
        that fit ``max_bytes``."""
        n = len(res.points)
        if mode.fitted and self.targets.any():
            # the fitted surface meets the targets sooner: the shortest prefix
            n, values = self._shortest_prefix(res, mode, n)
        else:
            values = self.values(res, n, mode)
        data = self.data(res, n, values, mode)
        if max_bytes is None or len(data) <= max_bytes:
            return n, data
        lo, hi = self.n_corners, n  # the largest prefix that fits, by bisection
        best = self.data(res, lo, self.values(res, lo, mode), mode)
        if len(best) > max_bytes:
            raise ValueError(f"even the corners alone need {len(best)} bytes "
                             f"(more than max_bytes={max_bytes})")
        while hi - lo > 1:
            mid = (lo + hi) // 2
            candidate = self.data(res, mid, self.values(res, mid, mode), mode)
            if len(candidate) <= max_bytes:
                lo, best = mid, candidate
            else:
                hi = mid
        return lo, best


__all__ = ["DEFAULT_METRIC", "METRICS", "encode", "level_sizes"]
