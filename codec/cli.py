"""Command-line tools: thin click wrappers over the library. ``-`` is stdin/stdout."""
import functools
import os
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor

import click
import numpy as np

from . import decoder, encoder, io
from .format import TriFormatError
from .format import METRICS


def _one_line_errors(fn):
    """Report user errors as one line on stderr and exit 1, never a traceback."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("always", decoder.TruncatedFileWarning)
                warnings.showwarning = _warn_line
                return fn(*args, **kwargs)
        except (ValueError, OSError, TriFormatError, MemoryError) as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(1)
    return wrapper


def _warn_line(message, category, *args, **kwargs):
    click.echo(f"warning: {message}", err=True)


def _read_input(path):
    if path == "-":
        return sys.stdin.buffer.read()
    with open(path, "rb") as fh:
        return fh.read()


def _encode_file(src, dst, options, show_progress):
    image = io.read_image(src)
    bar = None
    if show_progress:
        total = options.get("points") or int(round(
            (options.get("density") or 0.01) * image.shape[0] * image.shape[1]))
        bar = click.progressbar(length=total, label=os.path.basename(src), file=sys.stderr)
        bar.__enter__()
    try:
        data = encoder.encode(image, progress=(lambda n: bar.update(n - bar.pos)) if bar
                              else None, **options)
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    io.write_bytes(dst, data)
    return src, dst, len(data), image.shape


@click.command()
@click.argument("inputs", nargs=-1, required=True)
@click.option("-o", "--output", required=True,
              help="Output .tri file, '-' for stdout, or a folder for several inputs.")
@click.option("--metric", type=click.Choice(METRICS, case_sensitive=False),
              help=f"Refinement metric [default: {encoder.DEFAULT_METRIC}, or "
                   f"{encoder.BOUNDED_METRIC} with --max-error].")
@click.option("--points", type=click.IntRange(min=1), help="Point budget (corners included).")
@click.option("--density", type=click.FloatRange(0, 1, min_open=True),
              help="Point budget as a fraction of the pixels.")
@click.option("--rmse", type=click.FloatRange(min=0), help="Target RMSE of the decoded image.")
@click.option("--psnr", type=float, help="Target PSNR in dB (peak 255/65535, or data range).")
@click.option("--max-error", type=click.FloatRange(min=0),
              help="Bound on every channel of every decoded pixel.")
@click.option("--bytes", "max_bytes", type=click.IntRange(min=1),
              help="The best file that fits this many bytes.")
@click.option("--effort", type=click.IntRange(min=0), default=encoder.DEFAULT_EFFORT,
              show_default=True,
              help="Passes moving the points to better pixels: slower, sharper (0: none).")
@click.option("--levels", type=click.IntRange(1, 255),
              help="Most levels after the corners (1: one level, the best non-progressive "
                   "file) [default: levels growing 8x].")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes for several inputs.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
@_one_line_errors
def encode(inputs, output, metric, points, density, rmse, psnr, max_error, max_bytes, effort,
           levels, jobs, quiet):
    """Encode images (PNG, TIFF, ... or .npy grids) as .tri files.

    With no stop rule the encoder keeps 1% of the pixels.
    """
    options = dict(metric=metric, points=points, density=density, rmse=rmse, psnr=psnr,
                   max_error=max_error, max_bytes=max_bytes, effort=effort, levels=levels)
    if len(inputs) == 1 and not os.path.isdir(output):
        pairs = [(inputs[0], output)]
    else:
        if output == "-" or not os.path.isdir(output):
            raise ValueError(f"several inputs need an existing output folder, not {output!r}")
        pairs = [(src, os.path.join(output, os.path.splitext(os.path.basename(src))[0]
                                    + ".tri")) for src in inputs]
    show = not quiet and len(pairs) == 1 and sys.stderr.isatty()
    if jobs > 1 and len(pairs) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(_encode_file, *zip(*pairs), [options] * len(pairs),
                                    [False] * len(pairs)))
    else:
        results = [_encode_file(src, dst, options, show) for src, dst in pairs]
    if not quiet:
        for src, dst, size, shape in results:
            if dst != "-":
                bpp = 8 * size / (shape[0] * shape[1])
                click.echo(f"{src} -> {dst}: {size} bytes, {bpp:.4f} bpp", err=True)


@click.command()
@click.argument("source")
@click.option("-o", "--output", help="Output image (.png, .tif, .npy) or '-' for stdout.")
@click.option("--format", "out_format", type=click.Choice(["png", "tif", "npy"]),
              help="Output format when writing to stdout (default png).")
@click.option("--level", type=click.IntRange(min=0), help="Decode only levels 0..LEVEL.")
@click.option("--max-bytes", type=click.IntRange(min=1), help="Decode only this file prefix.")
@click.option("--strict", is_flag=True, help="A truncated file is an error.")
@click.option("--every-level", "every_level", type=click.Path(file_okay=False),
              help="Write a picture into this folder each time a level arrives.")
@_one_line_errors
def decode(source, output, out_format, level, max_bytes, strict, every_level):
    """Decode a .tri file ('-' for stdin) to an image."""
    if output is None and every_level is None:
        raise ValueError("give -o OUTPUT and/or --every-level DIR")
    suffix = "." + out_format if out_format else (
        os.path.splitext(output)[1] if output and output != "-" else ".png")
    if every_level is not None:
        if level is not None:
            raise ValueError("--every-level writes every level; it does not take --level")
        image = _decode_streaming(source, every_level, suffix, max_bytes, strict)
    else:
        data = _read_input(source)
        image = decoder.decode(data[:max_bytes] if max_bytes else data, level=level,
                               strict=strict)
    if output is not None:
        io.write_image(output, image, suffix)


def _decode_streaming(source, folder, suffix, max_bytes, strict):
    """Feed the file in pieces as a slow link would, writing each level's picture."""
    os.makedirs(folder, exist_ok=True)
    dec = decoder.Decoder(draw=False, max_level=0)  # one level at a time, each drawn
    stream = sys.stdin.buffer if source == "-" else open(source, "rb")
    received = 0
    try:
        while max_bytes is None or received < max_bytes:
            piece = stream.read(4096 if max_bytes is None else min(4096, max_bytes - received))
            if not piece:
                break
            received += len(piece)
            dec.feed(piece)
            while dec.levels_done == dec.max_level + 1:
                io.write_image(os.path.join(folder, f"level-{dec.max_level:02d}{suffix}"),
                               dec.image(), suffix)
                if dec.max_level + 1 == len(dec.header.levels):
                    break
                dec.max_level += 1
                dec.feed(b"")
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    if dec.header is None or dec.levels_done == 0:
        raise TriFormatError("no complete level in the input")
    image = dec.image()
    if not dec.complete:
        message = (f"truncated file: decoded {dec.points_done} of {dec.header.n_points} "
                   "points")
        if strict:
            raise TriFormatError(message)
        warnings.warn(message, decoder.TruncatedFileWarning)
    return image


@click.command()
@click.argument("source")
@click.option("--compare", type=click.Path(exists=True, dir_okay=False),
              help="Original image: report RMSE, PSNR and max error of the decoded file.")
@_one_line_errors
def info(source, compare):
    """Describe a .tri file: header, levels, bits per point."""
    data = _read_input(source)
    meta = decoder.read_info(data)
    click.echo(f"{meta['width']}x{meta['height']}, {meta['channels']} channel(s), "
               f"{meta['dtype']}, colour transform {meta['transform']}, metric "
               f"{meta['metric']}, step {meta['step']:g}, offset {meta['offset']:g}, "
               f"position grid {meta['grid']}")
    total = 0
    click.echo("level  points  cumulative  bytes  bits/point")
    for k, (n, size) in enumerate(zip(meta["levels"], meta["level_bytes"])):
        total += n
        click.echo(f"{k:5d}  {n:6d}  {total:10d}  {size:5d}  {8 * size / n:10.2f}")
    missing = len(meta["levels"]) - len(meta["level_bytes"])
    if missing:
        click.echo(f"({missing} level(s) missing: truncated file)")
    pixels = meta["width"] * meta["height"]
    click.echo(f"{meta['points']} points ({100 * meta['points'] / pixels:.3f}% of the pixels), "
               f"{meta['bytes']} bytes, {8 * meta['bytes'] / max(meta['points'], 1):.2f} "
               f"bits/point, {8 * meta['bytes'] / pixels:.4f} bpp")
    if compare:
        original = io.read_image(compare).astype(np.float64)
        decoded = decoder.decode(data).astype(np.float64)
        if original.shape != decoded.shape:
            raise ValueError(f"--compare image is {original.shape}, file is {decoded.shape}")
        err = decoded - original
        rmse = float(np.sqrt(np.mean(err ** 2)))
        peak = {"uint8": 255.0, "uint16": 65535.0}.get(meta["dtype"],
                                                       float(np.ptp(original)) or 1.0)
        psnr = 20 * np.log10(peak / rmse) if rmse > 0 else float("inf")
        click.echo(f"RMSE {rmse:.4f}, PSNR {psnr:.2f} dB, max error {np.abs(err).max():g}")
