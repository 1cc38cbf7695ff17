"""The encoder's options in one object, `EncodeOptions`: what `codec.encode`, the command
line, the Pillow plugin, the zarr codec and the Dask tasks all take, checked when made;
and a tile set's, `TileOptions` (`codec.tiles.encode_tiles`, ``tri-tile``).

``quality`` (0..100, as cwebp's and avifenc's ``-q``) is a PSNR target on an increasing
map, `quality_psnr`, linear between the points of `QUALITY_PSNR`, so that a higher
quality is never a worse file.
This module and `codec.targets` import no numba: ``--help`` answers at once, and bad
options are refused before any kernel loads.
"""
import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from . import targets
from .format import metric_id

DEFAULT_METRIC = "SVS"  # best or near-best PSNR at 0.1 bpp on camera, astronaut, coffee, moon
BOUNDED_METRIC = "MAE"  # for max-error bounds: 1.5x fewer points than SVS on the DEM at E=20
DEFAULT_DENSITY = 0.01  # the share of the pixels kept when no rule is given
DEFAULT_EFFORT = 3
"""The effort level (`codec.encoder.EFFORTS`) when none is given: 4 passes of relocation,
compass search within 2 steps: -0.11..+0.02 dB against the earlier default (effort 4
now) at equal bytes on camera, astronaut and coffee at 0.05-0.15 bpp, in 0.67-0.88x of
its CPU time."""

MAX_QUALITY = 100
QUALITY_PSNR = ((0, 26.0), (80, 36.0), (MAX_QUALITY, 42.0))
"""(quality, PSNR target in dB), linear between: WebP's median PSNR at quality 0, 80 and
100 on camera, astronaut, coffee and chelsea (Pillow's WebP: 26.5, 36.2 and 41.7 dB), so
that a quality means about what it means to cwebp's users. A first map, 20 + 0.3 * q dB,
asked 44 dB at -q 80, 8 dB over WebP's 36: 5660 bytes (11 bpp) on astronaut 64x64."""


def metric_for(metric: str | None, max_error: float | None) -> str:
    """The refinement metric: ``metric``, or by default `BOUNDED_METRIC` under a max-error
    bound and `DEFAULT_METRIC` otherwise."""
    if metric is not None:
        return metric
    return BOUNDED_METRIC if max_error is not None else DEFAULT_METRIC


def _check_metric(metric: str | None) -> None:
    if metric is not None:
        metric_id(metric)


def quality_psnr(quality: float) -> float:
    """The PSNR target in dB of ``quality`` in 0..100 (`QUALITY_PSNR`)."""
    if isinstance(quality, bool) or not isinstance(quality, (int, float)) \
            or not 0 <= quality <= MAX_QUALITY:
        raise ValueError(f"quality must be a number in 0..{MAX_QUALITY}, got {quality!r}")
    (q0, psnr0), (q1, psnr1) = next(pair for pair in zip(QUALITY_PSNR, QUALITY_PSNR[1:])
                                    if quality <= pair[1][0])
    return psnr0 + (quality - q0) * (psnr1 - psnr0) / (q1 - q0)


@dataclass(frozen=True)
class EncodeOptions:
    """How to encode: the stop rules, the effort and the level layout (`codec.encode`
    describes each). Checked when made: a bad value is a `ValueError` naming the option
    and its unit. ``quality`` is a PSNR target (`quality_psnr`), not given with ``psnr``.
    """
    metric: str | None = None
    points: int | None = None
    density: float | None = None
    rmse: float | None = None
    psnr: float | None = None
    max_error: float | None = None
    max_bytes: int | None = None
    effort: int = DEFAULT_EFFORT
    levels: int | None = None
    quality: float | None = None

    def __post_init__(self) -> None:
        if self.quality is not None:
            quality_psnr(self.quality)
            if self.psnr is not None:
                raise ValueError("give quality or psnr, not both (quality is a PSNR target)")
        targets.validate(self.points, self.density, self.rmse, self.target_psnr,
                         self.max_error, self.max_bytes, self.effort, self.levels)
        _check_metric(self.metric)

    @classmethod
    def of(cls, options: "EncodeOptions | None" = None, **keywords: Any) -> "EncodeOptions":
        """``options`` (or the defaults) with the fields given as ``keywords`` replaced;
        an unknown keyword is a `TypeError`."""
        return dataclasses.replace(options or cls(), **keywords)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The options' names, as keywords of `codec.encode`."""
        return tuple(field.name for field in dataclasses.fields(cls))

    @property
    def target_psnr(self) -> float | None:
        """The PSNR target in dB: ``psnr``, or the one ``quality`` stands for."""
        return quality_psnr(self.quality) if self.quality is not None else self.psnr



DEFAULT_COARSEN = 2.0
"""A tile set's pyramid level ``l`` is held to the targets times ``2 ** l``: the error
doubles with each level up, as the sample spacing does (the geometric error terrain
clients expect of a zoom level)."""


@dataclass(frozen=True)
class TileOptions:
    """How to encode a tile set: targets over the whole raster (at least one of
    ``max_error``, ``rmse``, ``psnr``; `codec.targets` says what they mean), the
    refinement metric, and ``coarsen``: level ``l`` of the pyramid is held to the targets
    times ``coarsen ** l`` (1: every level to the level-0 targets). Checked when made."""
    max_error: float | None = None
    rmse: float | None = None
    psnr: float | None = None
    metric: str | None = None
    coarsen: float = DEFAULT_COARSEN

    def __post_init__(self) -> None:
        targets.validate(rmse=self.rmse, psnr=self.psnr, max_error=self.max_error)
        if self.max_error is None and self.rmse is None and self.psnr is None:
            raise ValueError("tiles need an error target over the whole: max_error, rmse "
                             "or psnr")
        coarsen = targets.number("coarsen", self.coarsen)
        if not (math.isfinite(coarsen) and coarsen >= 1):
            raise ValueError(f"coarsen must be a number >= 1, got {self.coarsen!r}")
        _check_metric(self.metric)

    @classmethod
    def of(cls, options: "TileOptions | None" = None, **keywords: Any) -> "TileOptions":
        """``options`` (or none) with the fields given as ``keywords`` replaced; an
        unknown keyword is a `TypeError`."""
        if options is None:
            return cls(**keywords)
        return dataclasses.replace(options, **keywords)
