"""Tile sets: rasters of any size as .tri tiles with crack-free shared borders.

A tile set (`format_spec/tiles.md`) is one file: a header with an index of tile offsets,
then one .tri file per tile, level by level (level 0 full resolution, each next level
every second sample of the one before). Tiles are ``tile + 1`` samples a side and share
their border rows and columns, on which both carry the same vertices and values::

    from codec import tiles
    tiles.encode_tiles("dem.npy", "dem.tts", tile=1024, max_error=0.5)
    tiles.encode_tiles(dask_array, "dem.tts", max_error=0.5, scheduler=client)
    ts = tiles.TileSet("dem.tts")
    window = ts.read((0, 4096), (8192, 12288), level=0)   # reads only the tiles it needs

`encode_files` (`codec.tiles.batch`) encodes a folder of whole images, one task a file.
"""
import os

import numpy as np

from .. import decoder
from ..format import TriFormatError, read_header
from ..options import TileOptions
from .batch import encode_files
from .encode import Targets, encode_edge, encode_tile, make_targets, new_layout, plan
from .layout import Layout, parse_header
from .sources import ArraySource, NpySource, Source, TiffSource, ZarrSource, as_source

DEFAULT_TILE = 1024


def encode_tiles(raster, out, options=None, *, tile=DEFAULT_TILE, levels=None, georef=None,
                 scheduler=None, progress=None, **keywords):
    """Encode a raster as a tile set written to ``out``.

    The targets, the metric and ``coarsen`` are the fields of `codec.TileOptions`: give
    them as keywords, or as ``options`` (keywords given beside it replace its fields).

    Parameters
    ----------
    raster : path, array or Source
        A ``.npy`` (memory-mapped), ``.tif``/``.tiff`` or ``.zarr`` path, or an array
        that slices (numpy, memmap, zarr, `dask.array`); read by windows.
    out : path or binary file
        Where the tile set goes (a file object must be seekable).
    tile : int
        Tile step ``T``: tiles are ``T + 1`` samples a side, sharing one row or column.
    levels : int, optional
        Pyramid levels (level ``l`` is every ``2**l``-th sample); by default down to the
        level of one tile.
    max_error, rmse, psnr : float
        Targets over the whole raster (at least one; all given hold, `codec.targets`);
        PSNR's peak is 255 or 65535 for 8/16-bit samples, the raster's range otherwise.
    coarsen : float
        Level ``l`` of the pyramid is held to the targets times ``coarsen ** l`` (an RMSE
        for a PSNR): by default (`codec.options.DEFAULT_COARSEN`) the error doubles with
        each level up, as the sample spacing does, the geometric error terrain clients
        expect of a zoom level; 1 holds every level to the level-0 targets.
    metric : str, optional
        Refinement metric (`codec.METRICS`).
    georef : codec.metadata.Georef, optional
        Where the raster is, stored in the tile set's header; by default a GeoTIFF's own.
    scheduler : dask.distributed.Client or str, optional
        Run the tasks on this cluster (a client, or a scheduler address); the bytes are
        those of the serial run.
    progress : callable, optional
        Called with ``(tiles written, tiles in all)`` after each tile.

    Returns
    -------
    Layout
    """
    options = TileOptions.of(options, **keywords)  # checked when made
    source = as_source(raster)
    layout = new_layout(source, tile, levels, georef)
    # what the sample type refuses (an error of 0 on floats), now rather than in a task
    make_targets(layout.dtype, layout.channels, [(0.0, 1.0)], options)
    if scheduler is None:
        def window(level, rows, cols):
            return source.read(level, rows, cols)
        _write(layout, plan(layout, source, options, lambda f, *a: f(*a), window), out,
               progress)
        return layout
    from .cluster import client_for, dask_calls, run_in_order
    call, window = dask_calls(source)
    tasks = list(plan(layout, source, options, call, window))
    with client_for(scheduler) as client:
        _write(layout, run_in_order(client, tasks), out, progress)
    return layout


def _write(layout, pieces, out, progress=None):
    """Header, then the tiles as they come, then the header again with their offsets.

    A path is written by `codec.io.open_output`, as ``cp`` writes, whole or not at all.
    ``progress(tiles written, tiles in all)`` is called after each tile."""
    if isinstance(out, (str, os.PathLike)):
        from ..io import open_output
        with open_output(os.fspath(out)) as f:
            _write(layout, pieces, f, progress)
        return
    start = out.tell()
    n = layout.count()
    offsets = [layout.header_size()]
    out.write(bytes(offsets[0]))
    for data in pieces:
        out.write(data)
        offsets.append(offsets[-1] + len(data))
        if progress is not None:
            progress(len(offsets) - 1, n)
    if len(offsets) != n + 1:
        raise RuntimeError(f"{len(offsets) - 1} tiles made, {n} expected")
    end = out.tell()
    out.seek(start)
    out.write(layout.pack_header(offsets))
    out.seek(end)


def _describe(width, height, channels, dtype):
    return f"{width}x{height} {channels}-channel {np.dtype(dtype)}"


class TileSet:
    """A tile set read by windows: only the header, and the tiles a window touches.

    Parameters
    ----------
    file : path or binary file
        Seekable; a path is opened here (close with `close` or a ``with`` block).
    verify : bool
        `read` checks that the tiles it decodes agree on the samples they share, and
        raises `TriFormatError` [seam] where they do not (a tile swapped or rewritten);
        `verify` checks every shared border of the file.
    """

    def __init__(self, file, *, verify=False):
        self.verify_seams = verify
        self._own = isinstance(file, (str, os.PathLike))
        self._file = open(file, "rb") if self._own else file
        try:
            self.layout, self.offsets = self._read_header()
        except BaseException:
            self.close()
            raise
        self.georef = self.layout.georef  # where level 0 is (`codec.metadata.Georef`), or None
        self.tiles_read = 0  # tiles fetched so far, for callers that count their reads

    def _read_header(self):
        head = b""
        parsed = None
        while parsed is None:
            more = self._file.read(max(64, len(head)))
            if not more:
                raise TriFormatError("tile set ends inside its header")
            head += more
            parsed = parse_header(head)
        size = self._file.seek(0, os.SEEK_END)
        offsets = parsed[1]
        if size < offsets[-1]:
            raise TriFormatError(f"tile set cut short: {size} of {offsets[-1]} bytes",
                                 "tile-offsets")
        if size > offsets[-1]:
            raise TriFormatError(f"{size - offsets[-1]} bytes after the last tile",
                                 "trailing-data")
        return parsed

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self._own:
            self._file.close()

    def tile_bytes(self, level, row, col):
        """The .tri file of one tile."""
        k = self.layout.index(level, row, col)
        if k is None:
            raise KeyError(f"no tile ({level}, {row}, {col}) in this tile set")
        self._file.seek(self.offsets[k])
        n = self.offsets[k + 1] - self.offsets[k]
        data = self._file.read(n)
        if len(data) != n:
            raise TriFormatError(f"tile ({level}, {row}, {col}) is cut short", "tile-offsets")
        self.tiles_read += 1
        return data

    def _check(self, level, row, col, header):
        rows, cols = self.layout.grid(level)
        (y0, y1), (x0, x1) = rows[row], cols[col]
        lay = self.layout
        if (header.width, header.height) != (x1 - x0 + 1, y1 - y0 + 1) or \
                header.channels != lay.channels or header.dtype != lay.dtype:
            found = _describe(header.width, header.height, header.channels, header.dtype)
            needed = _describe(x1 - x0 + 1, y1 - y0 + 1, lay.channels, lay.dtype)
            raise TriFormatError(f"tile ({level}, {row}, {col}) is a {found} image; the tile "
                                 f"set needs {needed}", "tile-shape")

    def decode_tile(self, level, row, col):
        """The samples of one tile (borders included)."""
        data = self.tile_bytes(level, row, col)
        self._check(level, row, col, read_header(data))
        return decoder.decode(data, strict=True)

    def tile_mesh(self, level, row, col):
        """``(points, values, triangles)`` of one tile, points in level coordinates."""
        data = self.tile_bytes(level, row, col)
        self._check(level, row, col, read_header(data))
        points, values, triangles = decoder.decode_mesh(data, strict=True)
        rows, cols = self.layout.grid(level)
        return points + [cols[col][0], rows[row][0]], values, triangles

    def shape(self, level=0):
        h, w = self.layout.shape(level)
        return (h, w) if self.layout.channels == 1 else (h, w, self.layout.channels)

    def read(self, rows=None, cols=None, *, level=0):
        """The samples of level rows ``rows[0] .. rows[1] - 1`` and columns ``cols[0] ..
        cols[1] - 1`` (default: all), decoding only the tiles they touch."""
        if not 0 <= level < self.layout.levels:
            raise ValueError(f"level {level} requested; the tile set has levels 0.."
                             f"{self.layout.levels - 1}")
        h, w = self.layout.shape(level)
        y0, y1 = rows if rows is not None else (0, h)
        x0, x1 = cols if cols is not None else (0, w)
        if not (0 <= y0 < y1 <= h and 0 <= x0 < x1 <= w):
            raise ValueError(f"window rows {y0}..{y1}, columns {x0}..{x1} is not inside "
                             f"the level's {w}x{h} samples")
        spans_y, spans_x = self.layout.grid(level)
        t = self.layout.tile
        out = np.empty((y1 - y0, x1 - x0) + self.shape(level)[2:], self.layout.dtype)
        above = {}  # column -> bottom row of the tile above, for the seam check
        # a sample shared by two tiles is taken from the later one (the two are equal)
        for r in range(min(y0 // t, len(spans_y) - 1), min((y1 - 1) // t, len(spans_y) - 1) + 1):
            left = None
            for c in range(min(x0 // t, len(spans_x) - 1),
                           min((x1 - 1) // t, len(spans_x) - 1) + 1):
                tile = self.decode_tile(level, r, c)
                if self.verify_seams:
                    _check_seams(level, r, c, tile, left, above.get(c))
                    left, above[c] = tile[:, -1], tile[-1]
                (ty0, ty1), (tx0, tx1) = spans_y[r], spans_x[c]
                a, b = max(y0, ty0), min(y1, ty1 + 1)
                d, e = max(x0, tx0), min(x1, tx1 + 1)
                out[a - y0:b - y0, d - x0:e - x0] = tile[a - ty0:b - ty0, d - tx0:e - tx0]
        return out

    def verify(self):
        """Decode every tile and check every border two tiles share [seam] (a tile of
        other values swapped in is found unless it agrees on all its borders); raises
        `TriFormatError` at the first tile that breaks a rule."""
        for level in range(self.layout.levels):
            rows, cols = self.layout.grid(level)
            above = [None] * len(cols)
            for r in range(len(rows)):
                left = None
                for c in range(len(cols)):
                    tile = self.decode_tile(level, r, c)
                    _check_seams(level, r, c, tile, left, above[c])
                    left, above[c] = tile[:, -1], tile[-1]


def _check_seams(level, row, col, tile, left, above):
    """[seam]: ``tile``'s first column and row against its left neighbour's last column
    and the last row of the tile above (None: not decoded)."""
    for name, shared, own in (("left", left, tile[:, 0]), ("upper", above, tile[0])):
        if shared is not None and not np.array_equal(shared, own, equal_nan=True):
            raise TriFormatError(f"tile ({level}, {row}, {col}) and its {name} neighbour "
                                 "differ on the samples they share", "seam")


__all__ = ["ArraySource", "DEFAULT_TILE", "Layout", "NpySource", "Source", "Targets",
           "TileOptions", "TiffSource", "TileSet", "ZarrSource", "as_source", "encode_edge",
           "encode_files", "encode_tile", "encode_tiles", "make_targets"]
