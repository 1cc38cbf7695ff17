"""What the command-line tools (`codec.cli`) write to the terminal: user errors and
warnings as one line each on stderr, progress bars, the summary of an encoded file, and
``tri-info``'s metadata and comparison lines.

Imports no numba, as `codec.cli` (the library inside the functions that need it).
"""
import functools
import sys
import warnings

import click

from .format import TriFormatError


def one_line_errors(fn):
    """Report user errors as one line on stderr and exit 1, never a traceback."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("always", UserWarning)  # the codec's warnings, each time
                warnings.showwarning = _warn_line
                return fn(*args, **kwargs)
        except OSError as exc:
            click.echo(f"error: {_os_error(exc)}", err=True)
            sys.exit(1)
        except (ValueError, TriFormatError, MemoryError, ImportError) as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(1)
    return wrapper


def _os_error(exc):
    """An OSError as a sentence: the file and what went wrong, without "[Errno N]"."""
    if exc.strerror is None:
        return str(exc)
    if exc.filename is None:
        return exc.strerror
    if isinstance(exc, IsADirectoryError):
        return f"{exc.filename} is a folder"
    return f"{exc.filename}: {exc.strerror[:1].lower()}{exc.strerror[1:]}"


def _warn_line(message, category, *args, **kwargs):
    click.echo(f"warning: {message}", err=True)


class Progress:
    """A progress bar on stderr that ends at its end: ``update(done)`` during the work
    (held short of the end, as the work's length is an estimate); leaving the ``with``
    block without an error fills it."""

    def __init__(self, label, length):
        self.bar = click.progressbar(length=max(int(length), 1), label=label, file=sys.stderr)

    def __enter__(self):
        self.bar.__enter__()
        return self

    def update(self, done):
        self.bar.update(min(int(done), self.bar.length - 1) - self.bar.pos)

    def __exit__(self, kind, value, traceback):
        if kind is None:
            self.bar.update(self.bar.length - self.bar.pos)
        self.bar.__exit__(kind, value, traceback)


class TileProgress:
    """tri-tile's bar, made at the first tile, when the count of tiles is known."""

    def __init__(self, show):
        self.show, self.bar = show, None

    def __enter__(self):
        return self

    def update(self, done, total):
        if self.show and self.bar is None:
            self.bar = Progress("tiles", total).__enter__()
        if self.bar is not None:
            self.bar.update(done)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)


def show_progress(quiet):
    """A progress bar is drawn for a person watching: stderr a terminal, not --quiet."""
    return not quiet and sys.stderr.isatty()


def summary(src, dst, shape, reached, options):
    """``src -> dst: bytes, points, bpp, PSNR`` (and the RMSE or max error when one was
    asked): what the file reached."""
    line = (f"{src} -> {dst}: {reached.size} bytes, {reached.points} points, "
            f"{8 * reached.size / (shape[0] * shape[1]):.4f} bpp, PSNR ")
    line += "inf (lossless)" if reached.psnr == float("inf") else f"{reached.psnr:.2f} dB"
    if options.rmse is not None:
        line += f", RMSE {reached.rmse:.4g}"
    if options.max_error is not None:
        line += f", max error {reached.max_error:g}"
    return line


def echo_metadata(meta):
    if meta.icc_profile is not None:
        click.echo(f"ICC profile: {len(meta.icc_profile)} bytes")
    if meta.orientation is not None:
        click.echo(f"EXIF orientation: {meta.orientation}")
    g = meta.georef
    if g is not None:
        crs = f"EPSG:{g.epsg}" if g.epsg is not None else (
            f"WKT {g.wkt[:60]}{'...' if len(g.wkt) > 60 else ''}" if g.wkt else "no CRS")
        a, b, c, d, e, f = g.transform
        size = f"{a:g} x {e:g}" if b == 0 and d == 0 else f"({a:g}, {b:g}; {d:g}, {e:g})"
        click.echo(f"georeferenced: {crs}, pixel size {size}, origin ({c:.10g}, {f:.10g})")
    if meta.nodata is not None:
        click.echo(f"voids: decoded as {meta.nodata:g}")


def echo_comparison(data, path, max_pixels):
    """What the decoded file meets against the original: RMSE, PSNR, max error."""
    from . import decoder, io, targets
    original, _ = io.read_image(path, metadata_chunks=False)
    decoded = decoder.decode(data, max_pixels=max_pixels)
    if original.shape != decoded.shape or original.dtype != decoded.dtype:
        raise ValueError(f"--compare image is {original.dtype} {original.shape}, the file "
                         f"holds {decoded.dtype} {decoded.shape}: compare with the image "
                         "it was encoded from")
    peak = targets.peak(original.dtype, original)
    reached = targets.measure(original, decoded, peak)
    click.echo(f"RMSE {reached['rmse']:.4f}, PSNR {reached['psnr']:.2f} dB (peak "
               f"{peak:g}), max error {reached['max_error']:g}")
