"""The 12 refinement metrics of da Silva, Santos & Pedrini (2018), Eq. 1-12.

Each triangle is scored from statistics of the errors ``e = f - g`` over the pixels it
owns, where ``f`` is the image in the coded value domain and ``g`` the rounded plane the
decoder draws. For several channels ``|e|`` is the Euclidean norm of the channel errors
and ``e**2`` its square. Readings (see ``format_spec/tri-format.md``):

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
from .raster import pixel_step

METRICS = ("MAE", "AVS", "SVS", "LMAE", "LAVS", "MAEA", "MAES", "AVSS", "SVSAS", "JC",
           "CZD", "SVSAM")
MAE, AVS, SVS, LMAE, LAVS, MAEA, MAES, AVSS, SVSAS, JC, CZD, SVSAM = range(len(METRICS))

# Layout of a triangle's statistics vector; per-channel error sums start at SUM.
COUNT, MAXABS, SUMABS, SSE, MATCH, SUMABSK, MAXABSK, CZDSUM, SUMF, SUM = range(10)


def metric_id(name):
    """Index of a metric given by name (case-insensitive) or by index."""
    if isinstance(name, (int, np.integer)) and 0 <= name < len(METRICS):
        return int(name)
    key = str(name).upper()
    if key not in METRICS:
        raise ValueError(f"unknown metric {name!r}; choose one of {', '.join(METRICS)}")
    return METRICS.index(key)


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
def scan_span(f, curv, metric, channels, y, lo, hi, g, r, dg, dr, den, stats, skip, grid,
              best, cand):
    """Add pixels ``lo..hi`` of row ``y`` to ``stats``; returns the best ``(key, pixel)``.

    ``g`` holds the plane values at ``lo`` and is stepped exactly (see
    `codec.raster.plane_step`); ``channels`` is ``g.shape[0]``, an argument so that a
    caller can make it a constant. The key is ``|e|``, or ``|e| / k`` for LMAE/LAVS.
    Only pixels whose coordinates are multiples of ``grid`` can be candidates, and never
    those in ``skip`` (vertex ``(x, y)`` rows). Statistics the metric's score does not
    read are left alone: with ``metric`` constant, the loop then carries only its own.
    """
    width = f.shape[1]
    sums = _keeps_sums(metric)
    curved = metric == LMAE or metric == LAVS
    # Channel 0 lives in locals so the compiler can keep it in registers.
    g0, r0, dg0, dr0 = g[0], r[0], dg[0], dr[0]
    sumabs = 0.0
    sse = 0.0
    matches = 0.0
    sumabsk = 0.0
    czdsum = 0.0
    sumf = 0.0
    sum0 = 0.0
    maxabs = stats[MAXABS]
    maxabsk = stats[MAXABSK]
    for x in range(lo, hi + 1):
        e, e2, czdsum, sumf, match = _sample(metric, f[y, x, 0], g0, 0.0, czdsum, sumf, True)
        if sums:
            sum0 += e
        for c in range(1, channels):
            e, e2, czdsum, sumf, match = _sample(metric, f[y, x, c], g[c], e2, czdsum, sumf,
                                                 match)
            if sums:
                stats[SUM + c] += e
        a = np.sqrt(e2) if channels > 1 else abs(f[y, x, 0] - g0)
        sse += e2
        if metric == AVS or metric == AVSS:
            sumabs += a
        if a > maxabs:
            maxabs = a
        if metric == JC and match:
            matches += 1.0
        if curved:
            a = a / curv[y, x]
            sumabsk += a
            if a > maxabsk:
                maxabsk = a
        if a > best and x % grid == 0 and y % grid == 0:
            vertex = False
            for i in range(skip.shape[0]):
                if skip[i, 0] == x and skip[i, 1] == y:
                    vertex = True
            if not vertex:
                best, cand = a, y * width + x
        g0, r0 = pixel_step(g0, r0, dg0, dr0, den)
        for c in range(1, channels):
            g[c], r[c] = pixel_step(g[c], r[c], dg[c], dr[c], den)
    g[0], r[0] = g0, r0
    # Counts are small integers, exact in float64 whichever way they are summed.
    stats[COUNT] += hi - lo + 1
    stats[SSE] += sse
    stats[MAXABS] = maxabs
    if sums:
        stats[SUM] += sum0
    if metric == AVS or metric == AVSS:
        stats[SUMABS] += sumabs
    if metric == JC:
        stats[MATCH] += matches
    if curved:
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
