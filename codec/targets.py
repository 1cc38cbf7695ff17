"""Target rules: what the numbers a caller asks for mean, and when a file meets them.

The one home of: the PSNR peak (`peak`), a PSNR as the RMSE the refinement steers
(`rmse_of_psnr`), the checks of the numbers given (`validate`), the targets in coded
units (`coded_stops`), the refinement that goes on until the decoded output meets the
targets (`refine_until_met`) and the figures a decoded result reached (`measure`; a
tile's, against its share of the raster's budget, `meets_share`). The encoder, the
refinement, the tiles, the command line and the plugins take them from here. It imports no numba, so that options can be checked before the kernels load.

All or any: **a file meets its targets when all of them hold.** An RMSE and a PSNR
asked together are held to the smaller RMSE of the two (`strictest_rmse`), a max error
beside them as well, and the refinement goes on until every one holds on the decoded
output (`refine_until_met`): so `codec.encode` and the tiles. One caller keeps the other
rule, by name: `codec.refine.refine` is the greedy's own stop, which ends at the first
of its rules that holds (a point count, a share of the pixels, an error: the kernel's
``any``), so its ``rmse`` and ``psnr`` stop at the larger RMSE (`first_stop_rmse`).
The kernel's stops are ``any`` for the encoder too; `refine_until_met` turns them into
``all`` by going on.
"""
import numpy as np

REFINE_GROWTH = 20
"""Once the coded-domain stop is reached, the refinement goes on by 1/20 more points at
a time until the decoded output meets the targets (the colour transform and rounding can
leave a target unmet)."""


FIXED_PEAKS = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}
"""The PSNR peak of 8/16-bit samples; other types take their data range (`peak`)."""


def peak(dtype, image):
    """PSNR peak: `FIXED_PEAKS` for 8/16-bit samples, the data range otherwise.

    The range is taken in float64: an int16 range past 32767 would wrap in int16.
    """
    fixed = FIXED_PEAKS.get(np.dtype(dtype))
    if fixed is not None:
        return fixed
    arr = np.asarray(image)
    return float(arr.max()) - float(arr.min()) or 1.0


def rmse_of_psnr(psnr, peak_value):
    """The RMSE, in sample units, that a PSNR in dB means for this peak."""
    return peak_value / 10.0 ** (psnr / 20.0)


def psnr_of_rmse(rmse, peak_value):
    """PSNR in dB of an RMSE against this peak (infinite for an exact file)."""
    return 20.0 * np.log10(peak_value / rmse) if rmse > 0 else np.inf


def strictest_rmse(rmse, psnr, peak_value):
    """The RMSE that meets both ``rmse`` and ``psnr`` (either may be None): the smaller,
    as all targets must hold. None when neither is given."""
    if psnr is None:
        return rmse
    from_psnr = rmse_of_psnr(psnr, peak_value)
    return from_psnr if rmse is None else min(rmse, from_psnr)


def first_stop_rmse(rmse, psnr, peak_value):
    """The RMSE at which the first of ``rmse`` and ``psnr`` holds: the larger. Only
    `codec.refine.refine`'s stop rules take it (they end at the first that holds)."""
    if psnr is None:
        return rmse
    from_psnr = rmse_of_psnr(psnr, peak_value)
    return from_psnr if rmse is None else max(rmse, from_psnr)


def coded_stops(rmse, max_error, step, n_samples):
    """The refinement's stops in the coded domain of a quantizer of value ``step``:
    total squared error over ``n_samples`` samples and largest error (-1: none)."""
    sse = -1.0 if rmse is None else (rmse / step) ** 2 * n_samples
    err = -1.0 if max_error is None else max_error / step
    return sse, err


def _error(original, decoded):
    """``decoded - original`` in float64, in sample units."""
    return decoded.astype(np.float64) - original.astype(np.float64)


def measure(original, decoded, peak_value):
    """The figures of ``decoded`` against ``original``: ``rmse``, ``psnr`` (dB, on
    ``peak_value``) and ``max_error``, in sample units."""
    err = _error(original, decoded)
    rmse = float(np.sqrt(np.mean(err * err)))
    return {"rmse": rmse, "psnr": float(psnr_of_rmse(rmse, peak_value)),
            "max_error": float(np.abs(err).max())}


def meets_share(original, decoded, rmse, max_error, pixels, channels):
    """All targets hold on ``decoded``, its squared error counted against the budget of
    ``pixels`` pixels of ``channels`` at ``rmse`` (a tile's share of a whole raster's
    budget: the pixels it answers for, not all it holds)."""
    err = _error(original, decoded)
    if max_error is not None and np.abs(err).max() > max_error:
        return False
    return rmse is None or float(np.sum(err * err)) <= rmse ** 2 * pixels * channels


MAX_EFFORT = 6  # the highest effort level: `codec.encoder.EFFORTS` holds one per level


def number(name, value):
    """``value`` as a float, or a ValueError naming ``name``."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def validate(points=None, density=None, rmse=None, psnr=None, max_error=None,
             max_bytes=None, effort=0, levels=None):
    """Raise ValueError with the rule and its unit for any number a caller cannot ask."""
    try:
        whole = int(effort) == effort and 0 <= effort <= MAX_EFFORT
    except (TypeError, ValueError):
        whole = False
    if not whole:
        raise ValueError(f"effort must be an integer in 0..{MAX_EFFORT}, got {effort!r}")
    if points is not None:
        count = number("points", points)
        if not (np.isfinite(count) and count == int(count) and count >= 1):
            raise ValueError(f"points must be a positive whole number of points "
                             f"(corners included), got {points!r}")
    for name, value, unit in (("rmse", rmse, "in sample units"),
                              ("max_error", max_error, "in sample units"),
                              ("max_bytes", max_bytes, "bytes")):
        if value is not None:
            given = number(name, value)
            if not (np.isfinite(given) and given >= 0):
                raise ValueError(f"{name} must be a non-negative number ({unit}), "
                                 f"got {value!r}")
    if psnr is not None:
        given = number("psnr", psnr)
        if not (np.isfinite(given) and given > 0):
            # 0 dB is an error as large as the peak itself: any flat picture meets it
            raise ValueError(f"psnr must be a positive number of dB, got {psnr!r}")
    if levels is not None:
        from .format import MAX_LEVELS  # here, so that targets stays on the ground floor
        try:
            whole = int(levels) == levels and 1 <= levels <= MAX_LEVELS
        except (TypeError, ValueError):
            whole = False
        if not whole:
            raise ValueError(f"levels must be an integer in 1..{MAX_LEVELS}, got {levels!r}")
    if density is not None:
        given = number("density", density)
        if not 0 < given <= 1:
            raise ValueError(f"density must be a share of the pixels in (0, 1], "
                             f"got {density!r}")


def check_points(points, n_corners):
    """A point budget below the corners, which every file keeps, is refused."""
    if points is not None and int(points) < n_corners:
        raise ValueError(f"points={int(points)} is fewer than the {n_corners} corners "
                         f"every file of this size keeps: ask for at least {n_corners}")


_UNITS = {"rmse": "sample units", "psnr": "dB", "max_error": "sample units"}


class Targets:
    """Error targets in sample units and the check of a decoded image against them."""

    def __init__(self, image, rmse, psnr, max_error):
        self.peak = peak(image.dtype, image)
        self.asked = {"rmse": rmse, "psnr": psnr, "max_error": max_error}
        self.rmse = strictest_rmse(rmse, psnr, self.peak)  # all targets hold
        self.max_error = max_error

    def any(self):
        return self.rmse is not None or self.max_error is not None

    def coded_stops(self, step, n_samples):
        """The refinement's stops in the coded domain: total squared error and largest
        error (-1: none), for a quantizer of this value step."""
        return coded_stops(self.rmse, self.max_error, step, n_samples)

    def reached(self, original, decoded):
        """The figures of ``decoded`` against ``original``: rmse, psnr (dB, on `peak`)
        and max_error, in sample units (`measure`)."""
        return measure(original, decoded, self.peak)

    def met(self, original, decoded):
        return not self.missed(original, decoded)

    def missed(self, original, decoded):
        """The targets ``decoded`` misses, each as ``"name=asked (got measured)"``."""
        measured = self.reached(original, decoded)
        out = []
        for name, asked in self.asked.items():
            if asked is None:
                continue
            # a PSNR is checked as its RMSE, the quantity the refinement steers
            miss = measured["rmse"] > rmse_of_psnr(asked, self.peak) if name == "psnr" \
                else measured[name] > asked
            if miss:
                unit = _UNITS[name]
                out.append(f"{name}={asked:g} {unit} (the file gets {measured[name]:.4g} {unit})")
        return out

    def check(self, original, decoded, budgets):
        """Raise ValueError naming the budget that won if ``decoded`` misses a target."""
        missed = self.missed(original, decoded)
        if not missed:
            return
        rules = {name: value for name, value in budgets.items() if value is not None}
        if rules:
            given = " and ".join(f"{name}={value:g}" for name, value in rules.items())
            dropped = " and ".join(m.split("=")[0] for m in missed)
            raise ValueError(f"{given} cannot meet {', '.join(missed)}: the budget wins; "
                             f"raise {' or '.join(rules)} or drop {dropped}")
        raise ValueError(f"cannot meet {', '.join(missed)} even with every pixel")


def refine_until_met(refiner, budget, sse, err, met, progress=None, growth=REFINE_GROWTH):
    """Refine to the coded-domain stops, then on by ``1/growth`` more points at a time
    until ``met(refinement)`` holds, the budget is spent or no point can be added."""
    refiner.run(budget, sse, err, progress)
    while True:
        res = refiner.result()
        if refiner.n_points >= budget or met(res):
            return res
        before = refiner.n_points
        refiner.run(min(budget, before + max(1, before // growth)), -1.0, -1.0, progress)
        if refiner.n_points == before:
            return res
