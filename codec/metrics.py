"""The 12 refinement metrics of da Silva, Santos & Pedrini (2018), Eq. 1-12.

Each triangle is scored from statistics of the errors ``e = f - g`` over the pixels it
owns, where ``f`` is the image in the coded value domain and ``g`` the rounded plane the
decoder draws. For several channels ``|e|`` is the Euclidean norm of the channel errors
and ``e**2`` its square. Readings where the paper is silent (our choices):

- ``A`` is the triangle's pixel count, ``sigma`` the standard deviation of the signed
  errors (for several channels, the root of the summed channel variances);
- ``k = |laplacian(f)| + 1`` (4-neighbour, edges replicated, channel norm): the +1 keeps
  it positive on flat ground;
- JC counts ``f == g`` as ``|e| <= 1/2`` in every channel (f on the value grid is g);
- CZD terms with ``f + g == 0`` are 0, and a zero denominator scores 0;
- SVSAM divides by ``|mean f| + 1`` so dark or negative data neither blows up nor flips.
"""
import numpy as np

from ._jit import jit_inline, jit_noalloc
from .format import METRICS
from .raster import pixel_step

MAE, AVS, SVS, LMAE, LAVS, MAEA, MAES, AVSS, SVSAS, JC, CZD, SVSAM = range(len(METRICS))

# Layout of a triangle's statistics vector; per-channel error sums start at SUM.
COUNT, MAXABS, SUMABS, SSE, MATCH, SUMABSK, MAXABSK, CZDSUM, SUMF, SUM = range(10)


def uses_curvature(metric):
    return metric in (LMAE, LAVS)


@jit_inline
def _keeps_sums(metric):
    """Does the metric's score use the signed error sums (through sigma)?"""
    return metric == MAES or metric == AVSS or metric == SVSAS


@jit_inline
def _sample(metric, fv, gv, e2, czdsum, sumf, match):
    """One channel of one pixel: its error, and the running per-pixel terms updated."""
    e = fv - gv
    if metric == JC and abs(e) > 0.5:
        match = False
    if metric == CZD and fv + gv != 0:
        czdsum += 1.0 - 2.0 * min(fv, gv) / (fv + gv)
    if metric == SVSAM:
        sumf += fv
    return e, e2 + e * e, czdsum, sumf, match


@jit_inline
def _is_vertex(skip, x, y):
    """Is ``(x, y)`` one of the three rows of ``skip``? (Unrolled: a loop over a
    runtime length compiles to vector code whose setup costs more than the pixels.)"""
    return ((x == skip[0, 0] and y == skip[0, 1]) or (x == skip[1, 0] and y == skip[1, 1])
            or (x == skip[2, 0] and y == skip[2, 1]))


@jit_inline
def _pixel(f, curv, metric, channels, y, x, g0, g, r, dg, dr, den, stats, acc, skip, grid,
           best, cand):
    """Pixel ``(x, y)`` of `scan_span`, where channel 0's plane is ``g0`` (the others' are
    in ``g``, stepped here). Returns the accumulators ``acc`` and the best ``(key, pixel)``
    updated."""
    sse, sumabs, maxabs, matches, sumabsk, maxabsk, czdsum, sumf, sum0 = acc
    e, e2, czdsum, sumf, match = _sample(metric, f[y, x, 0], g0, 0, czdsum, sumf, True)
    sum0 += e
    for c in range(1, channels):
        e, e2, czdsum, sumf, match = _sample(metric, f[y, x, c], g[c], e2, czdsum, sumf,
                                             match)
        if _keeps_sums(metric):
            stats[SUM + c] += e
        g[c], r[c] = pixel_step(g[c], r[c], dg[c], dr[c], den)
    a = np.sqrt(e2) if channels > 1 else abs(f[y, x, 0] - g0)
    sse += e2
    sumabs += a
    maxabs = max(maxabs, a)
    if metric == JC and match:
        matches += 1.0
    if metric == LMAE or metric == LAVS:
        a = a / curv[y, x]
        sumabsk += a
        maxabsk = max(maxabsk, a)
    if a > best and x % grid == 0 and y % grid == 0 and not _is_vertex(skip, x, y):
        best, cand = a, y * f.shape[1] + x
    return (sse, sumabs, maxabs, matches, sumabsk, maxabsk, czdsum, sumf, sum0), best, cand


@jit_inline
def _merge(a, b):
    """Two pixel chains' accumulators as one."""
    return (a[0] + b[0], a[1] + b[1], max(a[2], b[2]), a[3] + b[3], a[4] + b[4],
            max(a[5], b[5]), a[6] + b[6], a[7] + b[7], a[8] + b[8])


@jit_inline
def _zero(f):
    """Zero of the type of an error square: int64 for integer images, summed exactly.

    (The ``int8`` makes it signed: numba types ``uint8 - uint8`` as uint64, and uint64
    plus int64 as float64.)
    """
    v = f[0, 0, 0]
    return (v - v) - np.int8(0)


@jit_inline
def scan_span(f, curv, metric, channels, y, lo, hi, g, r, dg, dr, den, stats, skip, grid,
              best, cand):
    """Add pixels ``lo..hi`` of row ``y`` to ``stats``; returns the best ``(key, pixel)``.

    ``g`` holds the plane values at ``lo`` (stepped exactly, see `codec.raster.pixel_step`,
    and left undefined); ``channels`` is ``g.shape[0]``, an argument so that a caller can
    make it a constant. The key is ``|e|``, or ``|e| / k`` for LMAE/LAVS; ties go to the
    first pixel. Only pixels whose coordinates are multiples of ``grid`` can be
    candidates, and never those in ``skip`` (three vertex ``(x, y)`` rows). Statistics the
    metric's score does not read are left alone: with ``metric`` constant, the compiler
    drops their work.
    """
    # Channel 0 is walked as two chains, even and odd pixels, each stepping two pixels
    # at a time in locals: the chains' additions overlap instead of waiting on each
    # other. For integer images the squares are summed in int64, exact in any order;
    # float images' sums may differ from a one-chain sum in the last bits.
    dg0, dr0 = dg[0], dr[0]
    ga, ra = g[0], r[0]
    gb, rb = pixel_step(ga, ra, dg0, dr0, den)
    dg2, dr2 = pixel_step(2 * dg0, dr0, 0, dr0, den)
    acc_a = (_zero(f), 0.0, stats[MAXABS], 0.0, 0.0, stats[MAXABSK], 0.0, 0.0, 0.0)
    acc_b = acc_a
    x = lo
    while x < hi:
        acc_a, best, cand = _pixel(f, curv, metric, channels, y, x, ga, g, r, dg, dr, den,
                                   stats, acc_a, skip, grid, best, cand)
        acc_b, best, cand = _pixel(f, curv, metric, channels, y, x + 1, gb, g, r, dg, dr,
                                   den, stats, acc_b, skip, grid, best, cand)
        ga, ra = pixel_step(ga, ra, dg2, dr2, den)
        gb, rb = pixel_step(gb, rb, dg2, dr2, den)
        x += 2
    if x == hi:
        acc_a, best, cand = _pixel(f, curv, metric, channels, y, x, ga, g, r, dg, dr, den,
                                   stats, acc_a, skip, grid, best, cand)
    sse, sumabs, maxabs, matches, sumabsk, maxabsk, czdsum, sumf, sum0 = _merge(acc_a, acc_b)
    # Counts are small integers, exact in float64 whichever way they are summed.
    stats[COUNT] += hi - lo + 1
    stats[SSE] += sse
    stats[MAXABS] = maxabs
    if _keeps_sums(metric):
        stats[SUM] += sum0
    if metric == AVS or metric == AVSS:
        stats[SUMABS] += sumabs
    if metric == JC:
        stats[MATCH] += matches
    if metric == LMAE or metric == LAVS:
        stats[SUMABSK] += sumabsk
        stats[MAXABSK] = maxabsk
    if metric == CZD:
        stats[CZDSUM] += czdsum
    if metric == SVSAM:
        stats[SUMF] += sumf
    return best, cand


@jit_noalloc
def _sigma(stats, n):
    var = stats[SSE] / n
    for c in range(SUM, stats.shape[0]):
        mean = stats[c] / n
        var -= mean * mean
    return np.sqrt(max(var, 0.0))


@jit_inline
def score(metric, stats):
    """Metric value of a triangle from its statistics."""
    n = stats[COUNT]
    if n == 0:
        return 0.0
    maxabs = stats[MAXABS]
    if metric == MAE:
        return maxabs
    if metric == AVS:
        return stats[SUMABS]
    if metric == SVS:
        return stats[SSE]
    if metric == LMAE:
        return stats[MAXABSK]
    if metric == LAVS:
        return stats[SUMABSK]
    if metric == MAEA:
        return maxabs * n
    if metric == MAES:
        return maxabs * _sigma(stats, n)
    if metric == AVSS:
        return stats[SUMABS] * _sigma(stats, n)
    if metric == SVSAS:
        return stats[SSE] * n * _sigma(stats, n)
    if metric == JC:
        return maxabs * (1.0 - stats[MATCH] / n)
    if metric == CZD:
        if stats[CZDSUM] <= 0.0:
            return 0.0
        return maxabs * n / stats[CZDSUM]
    # SVSAM
    mean_f = stats[SUMF] / (n * (stats.shape[0] - SUM))
    return stats[SSE] * n / (abs(mean_f) + 1.0)


def curvature(image):
    """``k = |laplacian| + 1`` per pixel (channel norm), float64 of shape (h, w)."""
    f = np.asarray(image, np.float64)
    if f.ndim == 2:
        f = f[:, :, None]
    padded = np.pad(f, ((1, 1), (1, 1), (0, 0)), mode="edge")
    lap = (padded[:-2, 1:-1] + padded[2:, 1:-1] + padded[1:-1, :-2] + padded[1:-1, 2:]
           - 4.0 * f)
    return np.sqrt((lap * lap).sum(axis=2)) + 1.0
