"""Command-line tools: thin click wrappers over the library. ``-`` is stdin/stdout.
What they write to the terminal (errors, progress bars, summaries) is `codec.cli_output`'s.

The library is imported inside the commands, so that ``--help`` and ``--version`` answer
without loading numba.
"""
import contextlib
import functools
import os
import sys
import warnings

import click

from .format import MAX_PIXELS, METRICS, TriFormatError, read_header
from .options import (BOUNDED_METRIC, DEFAULT_COARSEN, DEFAULT_DENSITY, DEFAULT_EFFORT,
                      DEFAULT_METRIC, MAX_QUALITY, QUALITY_PSNR, EncodeOptions, TileOptions,
                      quality_psnr)
from .targets import MAX_EFFORT
from . import cli_output

_VERSION = functools.partial(click.version_option, package_name="tri-codec")

_ENCODE_EXAMPLES = """\b
Examples:
  tri-encode photo.png -o photo.tri                 1% of the pixels
  tri-encode photo.png -o photo.tri -q 80           quality 80 of 100 (a PSNR target)
  tri-encode photo.png -o photo.tri --psnr 32       the fewest points for 32 dB
  tri-encode dem.tif -o dem.tri --max-error 0.5     every sample within 0.5 m
  tri-encode *.png -o out/ --bytes 2000 -j 2        files of at most 2000 bytes
  tri-encode photos/ -o out/ -q 60                  every image in a folder
  cat photo.png | tri-encode - -o - > photo.tri
"""
_DECODE_EXAMPLES = """\b
Examples:
  tri-decode photo.tri -o photo.png                 ICC profile and orientation kept
  tri-decode dem.tri -o dem.tif                     a GeoTIFF if the file is georeferenced
  tri-decode photo.tri -o preview.png --level 2     a coarser picture
  tri-decode photo.tri -o big.png --scale 2         the mesh drawn at twice the size
  tri-decode photo.tri -o hd.png --size 1920x1080   ... or at any size
  tri-decode photo.tri -o part.png --max-bytes 500  what the first 500 bytes hold
  tri-decode dem.tri --mesh dem.glb --z-scale 2     the mesh itself (.obj .ply .stl .glb
                                                    .terrain)
  tri-decode big.tri -o big.png --max-pixels 0      no limit on the image size
"""
_INFO_EXAMPLES = """\b
Examples:
  tri-info photo.tri
  tri-info photo.tri --level-bytes                  each level's bytes (decodes the stream)
  tri-info photo.tri --compare photo.png            RMSE, PSNR and max error
"""
_TILE_EXAMPLES = """\b
Examples:
  tri-tile dem.tif -o dem.tts --max-error 0.5       crack-free tiles, every sample within 0.5
  tri-tile dem.npy -o dem.tts --psnr 50 --tile 512 --scheduler tcp://host:8786
  tri-tile dem.tif -o layer/ --terrain --max-error 1 --normals   a CesiumJS terrain layer
"""
_SCHEDULER = click.option(
    "--scheduler", metavar="ADDRESS",
    help="A dask.distributed scheduler (e.g. tcp://host:8786): the work runs there as "
         "tasks, with the same bytes as on one machine.")
_MAX_PIXELS = click.option(
    "--max-pixels", type=click.IntRange(min=0), default=MAX_PIXELS, show_default=True,
    help="Refuse images of more pixels (a guard against hostile files; 0: no limit).")


def _limit(max_pixels):
    return max_pixels or None


def _expected_points(options, pixels):
    """The points an encode is expected to end with, for its progress bar."""
    if options.points is not None:
        return options.points
    if options.density is not None:
        return options.density * pixels
    if options.max_bytes is not None:
        from .encoder import TYPICAL_BITS_PER_POINT
        return options.max_bytes * 8 / TYPICAL_BITS_PER_POINT
    return DEFAULT_DENSITY * pixels  # a target: the default's count, a guess


def _encode_file(src, dst, options, show_progress, keep_metadata=True, measure=True):
    """Encode ``src`` to ``dst``; returns ``(src, dst, bytes, shape, reached)``,
    ``reached`` being the file's `codec.encoder.Encoded` figures (None unless
    ``measure``)."""
    from . import encoder, io
    image, chunks = io.read_image(src, metadata_chunks=keep_metadata)
    expected = _expected_points(options, image.shape[0] * image.shape[1])
    reached = []
    with cli_output.Progress(os.path.basename(src), expected) if show_progress else \
            contextlib.nullcontext() as bar:
        data = encoder.encode(image, options, chunks=chunks,
                              progress=bar.update if bar else None,
                              report=reached.append if measure else None)
    io.write_bytes(dst, data)
    return src, dst, len(data), image.shape, reached[0] if measure else None


def _sources(inputs):
    """The inputs, each folder replaced by the images in it (sorted, not recursive)."""
    from . import io
    out = []
    for src in inputs:
        if src != "-" and os.path.isdir(src):
            found = sorted(entry.path for entry in os.scandir(src)
                           if entry.is_file() and io.is_image_name(entry.name))
            if not found:
                raise ValueError(f"folder {src} holds no images")
            out += found
        else:
            out.append(src)
    return out


def _pairs(inputs, output):
    """``(source, output file)`` pairs; an output folder is created if it is missing.

    The output is a folder when it is one already, ends with a slash, or takes several
    inputs (a folder of inputs counts as several)."""
    sources = _sources(inputs)
    several = len(sources) > 1 or any(src != "-" and os.path.isdir(src) for src in inputs)
    folder = output != "-" and (os.path.isdir(output) or output.endswith(("/", os.sep))
                                or several)
    if not folder:
        return [(sources[0], output)]
    if output == "-" or (os.path.exists(output) and not os.path.isdir(output)):
        raise ValueError(f"several inputs need an output folder, not {output!r}")
    from .io import TRI
    pairs = [(src, os.path.join(output, os.path.splitext(os.path.basename(src))[0] + TRI))
             for src in sources]
    if "-" in sources:
        raise ValueError("stdin ('-') is one input: give it alone, with -o FILE or -o -")
    names = [dst for _, dst in pairs]
    if len(set(names)) < len(names):
        raise ValueError("two inputs would be written to the same .tri name in "
                         f"{output}: rename one")
    os.makedirs(output, exist_ok=True)
    return pairs


def _encode_all(pairs, options, quiet, jobs, keep_metadata):
    """Encode every pair, with a progress bar (of points for one file, of files for
    several) when stderr is a terminal; returns `_encode_file`'s results in order."""
    show = cli_output.show_progress(quiet)
    measure = not quiet
    if len(pairs) == 1:
        return [_encode_file(*pairs[0], options, show, keep_metadata, measure)]
    results = []
    with cli_output.Progress(f"{len(pairs)} files", len(pairs)) if show else \
            contextlib.nullcontext() as bar:
        if jobs > 1:
            from concurrent.futures import ProcessPoolExecutor
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                futures = [pool.submit(_encode_file, src, dst, options, False, keep_metadata,
                                       measure) for src, dst in pairs]
                for future in futures:  # in order: the bar moves as the files finish
                    results.append(future.result())
                    if bar is not None:
                        bar.update(len(results))
        else:
            for src, dst in pairs:
                results.append(_encode_file(src, dst, options, False, keep_metadata, measure))
                if bar is not None:
                    bar.update(len(results))
    return results


@click.command(epilog=_ENCODE_EXAMPLES)
@click.argument("inputs", nargs=-1, required=True)
@click.option("-o", "--output", required=True,
              help="Output .tri file, '-' for stdout, or a folder (made if missing) for "
                   "several inputs; a folder as input means its images.")
@click.option("-q", "--quality", type=float,
              help=f"Quality 0..{MAX_QUALITY}, higher is larger and better: a PSNR target, "
                   + ", ".join(f"{psnr:g} dB at {q}" for q, psnr in QUALITY_PSNR)
                   + f", linear between (-q 50: {quality_psnr(50):g} dB), about the PSNR of "
                     "cwebp's -q on photographs.")
@click.option("--metric", type=click.Choice(METRICS, case_sensitive=False),
              help=f"Refinement metric [default: {DEFAULT_METRIC}, or "
                   f"{BOUNDED_METRIC} with --max-error].")
@click.option("--points", type=int, help="Point budget (corners included).")
@click.option("--density", type=float, help="Point budget as a fraction of the pixels.")
@click.option("--rmse", type=float, help="Target RMSE of the decoded image, in sample units.")
@click.option("--psnr", type=float, help="Target PSNR in dB (peak 255/65535, or data range).")
@click.option("--max-error", type=float,
              help="Bound on every channel of every decoded pixel, in sample units.")
@click.option("--bytes", "max_bytes", type=int, help="The best file that fits this many bytes.")
@click.option("--effort", type=int, default=DEFAULT_EFFORT, show_default=True,
              help=f"Effort 0..{MAX_EFFORT}, as avifenc's --speed reversed: each level moves "
                   "the points to better pixels for more time, a sharper file at the same "
                   "bytes (0: none).")
@click.option("--levels", type=int,
              help="Most levels after the corners (1: one level, the best non-progressive "
                   "file) [default: levels growing 8x].")
@click.option("--no-metadata", is_flag=True,
              help="Leave out the ICC profile, EXIF orientation and georeferencing.")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes for several inputs on this machine.")
@_SCHEDULER
@click.option("--quiet", is_flag=True,
              help="No progress bar and no summary (long form only: -q is --quality, as in "
                   "cwebp and avifenc).")
@_VERSION()
@cli_output.one_line_errors
def encode(inputs, output, quality, metric, points, density, rmse, psnr, max_error, max_bytes,
           effort, levels, no_metadata, jobs, scheduler, quiet):
    """Encode images (PNG, TIFF, ... or .npy grids) as .tri files.

    With no stop rule the encoder keeps 1% of the pixels. A target (--quality, --rmse,
    --psnr, --max-error) holds on every decoded sample, or the command fails saying which
    budget (--points, --density, --bytes) stood in its way. The summary gives the PSNR
    the file reached.
    """
    from . import io
    options = EncodeOptions(metric=metric, points=points, density=density, rmse=rmse,
                            psnr=psnr, max_error=max_error, max_bytes=max_bytes, effort=effort,
                            levels=levels, quality=quality)
    io.check_output(output)
    if scheduler is not None:
        if not os.path.isdir(output):
            raise ValueError(f"--scheduler writes into an existing folder, not {output!r}")
        from .tiles import encode_files  # dask only when a cluster is asked for
        for dst in encode_files(_sources(inputs), output, options, scheduler=scheduler):
            if not quiet:
                click.echo(f"{dst}: {os.path.getsize(dst)} bytes", err=True)
        return
    from . import format as fmt
    pairs = _pairs(inputs, output)
    results = _encode_all(pairs, options, quiet, jobs, not no_metadata)
    for src, dst, _, shape, reached in results:
        pixels = shape[0] * shape[1]
        if pixels > fmt.MAX_PIXELS:
            click.echo(f"warning: {dst} is {shape[1]}x{shape[0]} = {pixels} pixels, over "
                       f"the decoders' default limit of {fmt.MAX_PIXELS}: decode it with "
                       f"tri-decode --max-pixels {pixels} (or max_pixels= in the API)",
                       err=True)
        if not quiet:
            click.echo(cli_output.summary(src, "stdout" if dst == "-" else dst, shape, reached,
                                          options), err=True)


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


def _parse_size(ctx, param, value):
    if value is None:
        return None
    try:
        width, height = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter("give WIDTHxHEIGHT in pixels, e.g. 1920x1080") from None
    return height, width


@click.command(epilog=_DECODE_EXAMPLES)
@click.argument("source")
@click.option("-o", "--output", help="Output image (.png, .tif, .npy) or '-' for stdout.")
@click.option("--scale", type=float,
              help="Draw the picture at the coded size times SCALE, the mesh itself sampled "
                   "at that size (not an upscale of its pixels).")
@click.option("--size", callback=_parse_size, metavar="WxH",
              help="Draw the picture at WIDTH x HEIGHT pixels, the mesh sampled at that size.")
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
@cli_output.one_line_errors
def decode(source, output, scale, size, out_format, level, max_bytes, strict, every_level,
           mesh_out, z_scale, pixels, transform, max_pixels):
    """Decode a .tri file ('-' for stdin) to an image, its levels or its mesh.

    A prefix asked for with --max-bytes decodes without a warning; a file that is cut
    short warns (or, with --strict, fails).
    """
    from . import decoder, io, metadata
    if output is None and every_level is None and mesh_out is None:
        raise ValueError("give -o OUTPUT, --every-level DIR and/or --mesh FILE")
    if output is not None:
        io.check_output(output)
    suffix = "." + out_format if out_format else (
        os.path.splitext(output)[1] if output and output != "-" else ".png")
    limit = _limit(max_pixels)
    with warnings.catch_warnings():
        if max_bytes is not None and not strict:  # the prefix is what was asked for
            warnings.simplefilter("ignore", decoder.TruncatedFileWarning)
        if every_level is not None:
            if level is not None:
                raise ValueError("--every-level writes every level; it does not take --level")
            image, data = _decode_streaming(source, every_level, suffix, max_bytes, strict,
                                            limit, scale, size)
        else:
            data = io.read_bytes(source)
            data = data[:max_bytes] if max_bytes else data
            image = None
            if output is not None:
                image = decoder.decode(data, level=level, strict=strict, max_pixels=limit,
                                       scale=scale, size=size)
    if output is not None:
        header = read_header(data, max_pixels=limit)
        _write_picture(output, image, suffix,
                       _drawn_at(metadata.metadata_of(data, limit), header, image.shape))
    if mesh_out is not None:
        from .export import write_mesh  # trimesh and friends only when asked for
        write_mesh(data, mesh_out, z_scale=z_scale, pixels=pixels, transform=transform,
                   level=level, max_pixels=limit)


def _write_picture(path, image, suffix, meta):
    """An image with the file's metadata: ICC and orientation, or a GeoTIFF's georef and
    nodata value."""
    import io as _io
    from . import io, metadata
    if suffix.lower() in (".tif", ".tiff") and (meta.georef is not None
                                                or meta.nodata is not None):
        try:
            buf = _io.BytesIO()
            metadata.write_geotiff(buf, image, meta.georef, nodata=meta.nodata)
            io.write_bytes(path, buf.getvalue())
            return
        except ImportError as exc:
            warnings.warn(f"georeferencing not written ({exc})")
    options = {} if suffix.lower() == io.NPY else dict(icc_profile=meta.icc_profile,
                                                       orientation=meta.orientation)
    io.write_image(path, image, suffix, **options)


def _drawn_at(meta, header, shape):
    """``meta`` for a picture drawn at ``shape``: a georeference's pixels are as many
    times smaller as the picture is larger (the corners stay where they are)."""
    if meta.georef is None or tuple(shape[:2]) == (header.height, header.width):
        return meta
    import dataclasses
    across, down = header.width / shape[1], header.height / shape[0]
    a, b, c, d, e, f = meta.georef.transform
    georef = dataclasses.replace(meta.georef, transform=(a * across, b * down, c,
                                                         d * across, e * down, f))
    return dataclasses.replace(meta, georef=georef)


def _decode_streaming(source, folder, suffix, max_bytes, strict, max_pixels, scale, size):
    """Feed the file in pieces as a slow link would, writing each level's picture;
    returns the last picture and the bytes received."""
    from . import decoder, metadata
    os.makedirs(folder, exist_ok=True)
    dec = decoder.Decoder(draw=False, max_level=0, max_pixels=max_pixels, scale=scale,
                          size=size)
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
                picture = dec.image()
                meta = meta or _drawn_at(metadata.read_metadata(dec.header.chunks),
                                         dec.header, picture.shape)
                _write_picture(os.path.join(folder, f"level-{dec.max_level:02d}{suffix}"),
                               picture, suffix, meta)
                if dec.max_level + 1 == len(dec.header.level_points):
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
@click.option("--level-bytes", is_flag=True,
              help="Decode the stream to give each level's bytes and bits per point.")
@click.option("--compare", type=click.Path(exists=True, dir_okay=False),
              help="Original image: report RMSE, PSNR and max error of the decoded file.")
@_MAX_PIXELS
@_VERSION()
@cli_output.one_line_errors
def info(source, level_bytes, compare, max_pixels):
    """Describe a .tri file: header, metadata, levels, bits per point.

    Only the header is read (no decoding), unless --level-bytes or --compare asks for more.
    """
    from . import format as fmt
    from . import io, metadata
    data = io.read_bytes(source)
    limit = _limit(max_pixels)
    layout = fmt.read_layout(data, limit)
    if layout is None:
        raise TriFormatError("file ends inside its header")
    h = layout.header
    metric = "not recorded" if h.metric is None else METRICS[h.metric]
    click.echo(f"{h.width}x{h.height}, {h.channels} channel(s), {h.dtype}, colour transform "
               f"{['none', 'YCoCg-R'][h.transform]}, metric {metric}, step {h.step:g}, "
               f"offset {h.offset:g}, position grid {h.grid}")
    click.echo(f"header {layout.stream_start} bytes, stream {layout.stream_length} bytes, "
               f"chunks: {', '.join(bytes(k).decode('latin-1') for k, _ in h.chunks) or 'none'}")
    cli_output.echo_metadata(metadata.read_metadata(h.chunks))
    sizes = None
    if level_bytes:
        from . import decoder
        sizes = decoder.read_info(data, max_pixels=limit)["level_bytes"]
    total = 0
    click.echo("level  points  cumulative" + ("  bytes  bits/point" if sizes is not None else ""))
    for k, n in enumerate(h.level_points):
        total += n
        line = f"{k:5d}  {n:6d}  {total:10d}"
        if sizes is not None and k < len(sizes):
            line += f"  {sizes[k]:5d}  {8 * sizes[k] / n:10.2f}"
        click.echo(line)
    if len(data) < layout.end:
        click.echo(f"(truncated file: {len(data)} of {layout.end} bytes)")
    pixels = h.width * h.height
    click.echo(f"{h.n_points} points ({100 * h.n_points / pixels:.3f}% of the pixels), "
               f"{len(data)} bytes, {8 * len(data) / max(h.n_points, 1):.2f} bits/point, "
               f"{8 * len(data) / pixels:.4f} bpp")
    if compare:
        cli_output.echo_comparison(data, compare, limit)


@click.command(epilog=_TILE_EXAMPLES)
@click.argument("source")
@click.option("-o", "--output", required=True, help="Output tile set (.tts), or '-' for stdout.")
@click.option("--tile", type=click.IntRange(16, 16383), default=1024, show_default=True,
              help="Tile step: tiles of TILE + 1 samples sharing their border rows.")
@click.option("--max-error", type=float,
              help="Bound on every sample of every tile, in sample units.")
@click.option("--rmse", type=float,
              help="Target RMSE over the whole raster, in sample units.")
@click.option("--psnr", type=float, help="Target PSNR over the whole raster, in dB.")
@click.option("--metric", type=click.Choice(METRICS, case_sensitive=False),
              help="Refinement metric.")
@click.option("--levels", type=click.IntRange(min=1),
              help="Pyramid levels [default: down to one tile].")
@click.option("--coarsen", type=click.FloatRange(min=1), default=DEFAULT_COARSEN,
              show_default=True,
              help="Each pyramid level's targets are this many times looser.")
@click.option("--verify", is_flag=True,
              help="Decode every tile and check the borders neighbours share before the "
                   "tile set is written ([seam]).")
@click.option("--terrain", is_flag=True,
              help="Write a terrain layer CesiumJS streams to the folder OUTPUT instead: "
                   "layer.json, z/x/y.terrain, z/x/y.tri (format_spec/terrain-layer.md); "
                   "--max-error in metres at the finest level, TILE 64 unless given.")
@click.option("--normals", is_flag=True,
              help="With --terrain: per-vertex normals (octvertexnormals), for lighting.")
@click.option("--max-zoom", type=click.IntRange(0, 24),
              help="With --terrain: the finest level [default: from the DEM's resolution].")
@_SCHEDULER
@_VERSION()
@cli_output.one_line_errors
def tile(source, output, tile, max_error, rmse, psnr, metric, levels, coarsen, verify,
         terrain, normals, max_zoom, scheduler):
    """Encode a raster of any size (.npy, GeoTIFF, .zarr) as a set of crack-free .tri
    tiles with a pyramid, read by windows (see format_spec/tiles.md), or a DEM as a
    terrain layer (--terrain)."""
    from . import io
    options = TileOptions(max_error=max_error, rmse=rmse, psnr=psnr, metric=metric,
                          coarsen=coarsen)
    if terrain:
        _terrain_layer(source, output, options, tile, max_zoom, normals, scheduler,
                       dict(rmse=rmse, psnr=psnr, metric=metric, levels=levels,
                            verify=verify))
        return
    if normals or max_zoom is not None:
        raise click.UsageError("--normals and --max-zoom go with --terrain")
    from .tiles import TileSet, encode_tiles  # dask only for tile sets
    io.check_output(output)
    with io.open_output(output) as out, \
            cli_output.TileProgress(cli_output.show_progress(False)) as bar:
        try:
            encode_tiles(source, out, options, tile=tile, levels=levels, scheduler=scheduler,
                         progress=bar.update)
        except EOFError:  # numpy's word for an empty or cut .npy (click's for "Aborted!")
            raise ValueError(f"cannot read {source}: the file is empty or cut short") from None
        size = out.tell()
        if verify:  # before the output is in place: a bad tile set is never written
            out.seek(0)
            TileSet(out).verify()
    click.echo(f"{source} -> {'stdout' if output == '-' else output}: {size} bytes", err=True)


def _terrain_layer(source, output, options, tile, max_zoom, normals, scheduler, others):
    """tri-tile --terrain: the layer in the folder ``output`` (`codec.tiles.terrain`)."""
    given = [f"--{name.replace('_', '-')}" for name, value in others.items()
             if value not in (None, False)]
    if given:
        raise click.UsageError(f"--terrain takes --max-error (metres), not {', '.join(given)}")
    if options.max_error is None or output == "-":
        raise click.UsageError("--terrain needs --max-error (metres at the finest level) "
                               "and -o DIR (a folder)")
    from .tiles.terrain import DEFAULT_TILE, write_terrain
    if click.get_current_context().get_parameter_source("tile") is \
            click.core.ParameterSource.DEFAULT:
        tile = DEFAULT_TILE
    with cli_output.TileProgress(cli_output.show_progress(False)) as bar:
        try:
            grid = write_terrain(source, output, max_error=options.max_error, tile=tile,
                                 max_zoom=max_zoom, normals=normals, coarsen=options.coarsen,
                                 scheduler=scheduler, progress=bar.update)
        except EOFError:  # numpy's word for an empty or cut .npy
            raise ValueError(f"cannot read {source}: the file is empty or cut short") from None
    count = sum(len(grid.tiles(z)) for z in range(grid.max_zoom + 1))
    sizes = {ext: sum(os.path.getsize(os.path.join(root, name))
                      for root, _, names in os.walk(output) for name in names
                      if name.endswith(ext)) for ext in (".tri", ".terrain")}
    click.echo(f"{source} -> {output}: {count} tiles, levels 0..{grid.max_zoom}, "
               f"{sizes['.tri']} bytes of .tri, {sizes['.terrain']} of .terrain (gzip)",
               err=True)
