"""Command-line tools: thin click wrappers over the library. ``-`` is stdin/stdout."""
import functools
import io as _io
import os
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor

import click
import numpy as np

from . import decoder, encoder, io, metadata, quantize
from . import format as fmt
from .format import METRICS, TriFormatError

_VERSION = functools.partial(click.version_option, package_name="tri-codec")

_ENCODE_EXAMPLES = """\b
Examples:
  tri-encode photo.png -o photo.tri                 1% of the pixels
  tri-encode photo.png -o photo.tri --psnr 32       the fewest points for 32 dB
  tri-encode dem.tif -o dem.tri --max-error 0.5     every sample within 0.5 m
  tri-encode *.png -o out/ --bytes 2000 -j 2        files of at most 2000 bytes
  cat photo.png | tri-encode - -o - > photo.tri
"""
_DECODE_EXAMPLES = """\b
Examples:
  tri-decode photo.tri -o photo.png                 ICC profile and orientation kept
  tri-decode dem.tri -o dem.tif                     a GeoTIFF if the file is georeferenced
  tri-decode photo.tri -o preview.png --level 2     a coarser picture
  tri-decode photo.tri -o part.png --max-bytes 500  what the first 500 bytes hold
  tri-decode dem.tri --mesh dem.glb --z-scale 2     the mesh itself (.obj .ply .stl .glb
                                                    .terrain)
  tri-decode big.tri -o big.png --max-pixels 0      no limit on the image size
"""
_INFO_EXAMPLES = """\b
Examples:
  tri-info photo.tri
  tri-info photo.tri --compare photo.png            RMSE, PSNR and max error
"""
_TILE_EXAMPLES = """\b
Examples:
  tri-tile dem.tif -o dem.tts --max-error 0.5       crack-free tiles, every sample within 0.5
  tri-tile dem.npy -o dem.tts --psnr 50 --tile 512 --scheduler tcp://host:8786
"""
_SCHEDULER = click.option(
    "--scheduler", metavar="ADDRESS",
    help="A dask.distributed scheduler (e.g. tcp://host:8786): the work runs there as "
         "tasks, with the same bytes as on one machine.")
_MAX_PIXELS = click.option(
    "--max-pixels", type=click.IntRange(min=0), default=fmt.MAX_PIXELS, show_default=True,
    help="Refuse images of more pixels (a guard against hostile files; 0: no limit).")


def _one_line_errors(fn):
    """Report user errors as one line on stderr and exit 1, never a traceback."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("always", decoder.TruncatedFileWarning)
                warnings.showwarning = _warn_line
                return fn(*args, **kwargs)
        except (ValueError, OSError, TriFormatError, MemoryError, ImportError) as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(1)
    return wrapper


def _warn_line(message, category, *args, **kwargs):
    click.echo(f"warning: {message}", err=True)


def _limit(max_pixels):
    return max_pixels or None


def _encode_file(src, dst, options, show_progress, keep_metadata=True):
    image, chunks = io.read_image(src, metadata_chunks=keep_metadata)
    bar = None
    if show_progress:
        total = options.get("points") or int(round(
            (options.get("density") or encoder.DEFAULT_DENSITY) * image.shape[0] * image.shape[1]))
        bar = click.progressbar(length=total, label=os.path.basename(src), file=sys.stderr)
        bar.__enter__()
    try:
        data = encoder.encode(image, chunks=chunks, progress=(lambda n: bar.update(n - bar.pos))
                              if bar else None, **options)
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    io.write_bytes(dst, data)
    return src, dst, len(data), image.shape


@click.command(epilog=_ENCODE_EXAMPLES)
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
@click.option("--no-metadata", is_flag=True,
              help="Leave out the ICC profile, EXIF orientation and georeferencing.")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes for several inputs on this machine.")
@_SCHEDULER
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
@_VERSION()
@_one_line_errors
def encode(inputs, output, metric, points, density, rmse, psnr, max_error, max_bytes, effort,
           levels, no_metadata, jobs, scheduler, quiet):
    """Encode images (PNG, TIFF, ... or .npy grids) as .tri files.

    With no stop rule the encoder keeps 1% of the pixels. A target (--rmse, --psnr,
    --max-error) holds on every decoded sample, or the command fails saying which budget
    (--points, --density, --bytes) stood in its way.
    """
    options = dict(metric=metric, points=points, density=density, rmse=rmse, psnr=psnr,
                   max_error=max_error, max_bytes=max_bytes, effort=effort, levels=levels)
    if scheduler is not None:
        if not os.path.isdir(output):
            raise ValueError(f"--scheduler writes into an existing folder, not {output!r}")
        from .tiles import encode_files  # dask only when a cluster is asked for
        for dst in encode_files(inputs, output, scheduler=scheduler, **options):
            if not quiet:
                click.echo(f"{dst}: {os.path.getsize(dst)} bytes", err=True)
        return
    if len(inputs) == 1 and not os.path.isdir(output):
        pairs = [(inputs[0], output)]
    else:
        if output == "-" or not os.path.isdir(output):
            raise ValueError(f"several inputs need an existing output folder, not {output!r}")
        pairs = [(src, os.path.join(output, os.path.splitext(os.path.basename(src))[0]
                                    + ".tri")) for src in inputs]
    show = not quiet and len(pairs) == 1 and sys.stderr.isatty()
    n = len(pairs)
    if jobs > 1 and n > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(_encode_file, *zip(*pairs), [options] * n, [False] * n,
                                    [not no_metadata] * n))
    else:
        results = [_encode_file(src, dst, options, show, not no_metadata) for src, dst in pairs]
    for src, dst, size, shape in results:
        pixels = shape[0] * shape[1]
        if pixels > fmt.MAX_PIXELS:
            click.echo(f"warning: {dst} is {shape[1]}x{shape[0]} = {pixels} pixels, over "
                       f"the decoders' default limit of {fmt.MAX_PIXELS}: decode it with "
                       f"tri-decode --max-pixels {pixels} (or max_pixels= in the API)",
                       err=True)
        if not quiet and dst != "-":
            click.echo(f"{src} -> {dst}: {size} bytes, {8 * size / pixels:.4f} bpp", err=True)


def _parse_transform(ctx, param, value):
    if value is None:
        return None
    try:
        numbers = tuple(float(v) for v in value.split(","))
    except ValueError:
        numbers = ()
    if len(numbers) != 6:
        raise click.BadParameter("give six numbers a,b,c,d,e,f (X = a*col + b*row + c, "
                                 "Y = d*col + e*row + f)")
    return numbers


@click.command(epilog=_DECODE_EXAMPLES)
@click.argument("source")
@click.option("-o", "--output", help="Output image (.png, .tif, .npy) or '-' for stdout.")
@click.option("--format", "out_format", type=click.Choice(["png", "tif", "npy"]),
              help="Output format when writing to stdout (default png).")
@click.option("--level", type=click.IntRange(min=0), help="Decode only levels 0..LEVEL.")
@click.option("--max-bytes", type=click.IntRange(min=1), help="Decode only this file prefix.")
@click.option("--strict", is_flag=True, help="A truncated file is an error.")
@click.option("--every-level", "every_level", type=click.Path(file_okay=False),
              help="Write a picture into this folder each time a level arrives.")
@click.option("--mesh", "mesh_out",
              help="Write the mesh: .obj, .ply, .stl, .glb or .terrain (quantized-mesh).")
@click.option("--z-scale", type=float,
              help="Mesh heights are the values times this [default: 1, 0 for colour].")
@click.option("--pixels", is_flag=True,
              help="Mesh in pixel coordinates even if the file is georeferenced.")
@click.option("--transform", callback=_parse_transform, metavar="A,B,C,D,E,F",
              help="Mesh georeferencing: X = A*col + B*row + C, Y = D*col + E*row + F.")
@_MAX_PIXELS
@_VERSION()
@_one_line_errors
def decode(source, output, out_format, level, max_bytes, strict, every_level, mesh_out,
           z_scale, pixels, transform, max_pixels):
    """Decode a .tri file ('-' for stdin) to an image, its levels or its mesh."""
    if output is None and every_level is None and mesh_out is None:
        raise ValueError("give -o OUTPUT, --every-level DIR and/or --mesh FILE")
    suffix = "." + out_format if out_format else (
        os.path.splitext(output)[1] if output and output != "-" else ".png")
    limit = _limit(max_pixels)
    if every_level is not None:
        if level is not None:
            raise ValueError("--every-level writes every level; it does not take --level")
        image, data = _decode_streaming(source, every_level, suffix, max_bytes, strict, limit)
    else:
        data = io.read_bytes(source)
        data = data[:max_bytes] if max_bytes else data
        image = None
        if output is not None:
            image = decoder.decode(data, level=level, strict=strict, max_pixels=limit)
    if output is not None:
        _write_picture(output, image, suffix, metadata.metadata_of(data, limit))
    if mesh_out is not None:
        from .export import write_mesh  # trimesh and friends only when asked for
        write_mesh(data, mesh_out, z_scale=z_scale, pixels=pixels, transform=transform,
                   level=level, max_pixels=limit)


def _write_picture(path, image, suffix, meta):
    """An image with the file's metadata: ICC and orientation, or a GeoTIFF's georef."""
    if suffix.lower() in (".tif", ".tiff") and meta.georef is not None:
        try:
            buf = _io.BytesIO()
            metadata.write_geotiff(buf, image, meta.georef)
            io.write_bytes(path, buf.getvalue())
            return
        except ImportError as exc:
            warnings.warn(f"georeferencing not written ({exc})")
    options = {} if suffix.lower() == io.NPY else dict(icc_profile=meta.icc_profile,
                                                       orientation=meta.orientation)
    io.write_image(path, image, suffix, **options)


def _decode_streaming(source, folder, suffix, max_bytes, strict, max_pixels):
    """Feed the file in pieces as a slow link would, writing each level's picture;
    returns the last picture and the bytes received."""
    os.makedirs(folder, exist_ok=True)
    dec = decoder.Decoder(draw=False, max_level=0, max_pixels=max_pixels)
    stream = sys.stdin.buffer if source == "-" else open(source, "rb")
    received = bytearray()
    meta = None
    try:
        while max_bytes is None or len(received) < max_bytes:
            piece = stream.read(4096 if max_bytes is None
                                else min(4096, max_bytes - len(received)))
            if not piece:
                break
            received += piece
            dec.feed(piece)
            while dec.levels_done == dec.max_level + 1:
                meta = meta or metadata.read_metadata(dec.header.chunks)
                _write_picture(os.path.join(folder, f"level-{dec.max_level:02d}{suffix}"),
                               dec.image(), suffix, meta)
                if dec.max_level + 1 == len(dec.header.levels):
                    break
                dec.max_level += 1
                dec.feed(b"")
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    if not received:
        raise ValueError(f"{'stdin' if source == '-' else source} is empty")
    if dec.header is None or dec.levels_done == 0:
        raise TriFormatError("no complete level in the input")
    image = dec.image()
    if not dec.complete:
        message = (f"truncated file: decoded {dec.points_done} of {dec.header.n_points} "
                   "points")
        if strict:
            raise TriFormatError(message)
        warnings.warn(message, decoder.TruncatedFileWarning)
    return image, bytes(received)


@click.command(epilog=_INFO_EXAMPLES)
@click.argument("source")
@click.option("--compare", type=click.Path(exists=True, dir_okay=False),
              help="Original image: report RMSE, PSNR and max error of the decoded file.")
@_MAX_PIXELS
@_VERSION()
@_one_line_errors
def info(source, compare, max_pixels):
    """Describe a .tri file: header, metadata, levels, bits per point."""
    data = io.read_bytes(source)
    limit = _limit(max_pixels)
    meta = decoder.read_info(data, max_pixels=limit)
    click.echo(f"{meta['width']}x{meta['height']}, {meta['channels']} channel(s), "
               f"{meta['dtype']}, colour transform {meta['transform']}, metric "
               f"{meta['metric']}, step {meta['step']:g}, offset {meta['offset']:g}, "
               f"position grid {meta['grid']}")
    click.echo(f"header {meta['header_bytes']} bytes, stream {meta['stream_bytes']} bytes, "
               f"chunks: {', '.join(k.decode('latin-1') for k in meta['chunks']) or 'none'}")
    _echo_metadata(metadata.metadata_of(data, limit))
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
        _echo_comparison(data, compare, limit)


def _echo_metadata(meta):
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


def _echo_comparison(data, path, max_pixels):
    """What the decoded file meets against the original: RMSE, PSNR, max error."""
    original, _ = io.read_image(path, metadata_chunks=False)
    decoded = decoder.decode(data, max_pixels=max_pixels)
    if original.shape != decoded.shape or original.dtype != decoded.dtype:
        raise ValueError(f"--compare image is {original.dtype} {original.shape}, the file "
                         f"holds {decoded.dtype} {decoded.shape}: compare with the image "
                         "it was encoded from")
    err = decoded.astype(np.float64) - original.astype(np.float64)
    rmse = float(np.sqrt(np.mean(err ** 2)))
    peak = quantize.default_peak(original.dtype, original)
    psnr = 20 * np.log10(peak / rmse) if rmse > 0 else float("inf")
    click.echo(f"RMSE {rmse:.4f}, PSNR {psnr:.2f} dB (peak {peak:g}), max error "
               f"{np.abs(err).max():g}")


@click.command(epilog=_TILE_EXAMPLES)
@click.argument("source")
@click.option("-o", "--output", required=True, help="Output tile set (.tts).")
@click.option("--tile", type=click.IntRange(16, 16383), default=1024, show_default=True,
              help="Tile step: tiles of TILE + 1 samples sharing their border rows.")
@click.option("--max-error", type=click.FloatRange(min=0),
              help="Bound on every sample of every tile.")
@click.option("--rmse", type=click.FloatRange(min=0), help="Target RMSE over the whole raster.")
@click.option("--psnr", type=float, help="Target PSNR over the whole raster.")
@click.option("--metric", type=click.Choice(METRICS, case_sensitive=False),
              help="Refinement metric.")
@click.option("--levels", type=click.IntRange(min=1),
              help="Pyramid levels [default: down to one tile].")
@click.option("--coarsen", type=click.FloatRange(min=1), default=2.0, show_default=True,
              help="Each pyramid level's targets are this many times looser.")
@_SCHEDULER
@_VERSION()
@_one_line_errors
def tile(source, output, tile, max_error, rmse, psnr, metric, levels, coarsen, scheduler):
    """Encode a raster of any size (.npy, GeoTIFF, .zarr) as a set of crack-free .tri
    tiles with a pyramid, read by windows (see format_spec/tiles.md)."""
    from .tiles import encode_tiles  # dask only for tile sets
    encode_tiles(source, output, tile=tile, levels=levels, max_error=max_error, rmse=rmse,
                 psnr=psnr, metric=metric, coarsen=coarsen, scheduler=scheduler)
    click.echo(f"{source} -> {output}: {os.path.getsize(output)} bytes", err=True)
