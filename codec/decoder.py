""".tri bytes -> image: parse the header, decode the points as their bytes arrive, draw."""
import warnings

import numpy as np

from . import entropy
from . import format as fmt
from .format import TriFormatError
from .mesh import ProgressiveMesh
from .quantize import Quantizer

BATCH = 1 << 14  # points decoded per call of the range decoder


class TruncatedFileWarning(UserWarning):
    """A file ended before its end; the picture of the points received was decoded."""


class Decoder:
    """Streaming decoder: `feed` bytes as they arrive, get the picture they hold.

    Every point whose bytes have arrived is drawn (section 6 of the spec), not only
    whole levels; `feed` draws at most one picture a call, so the work is bounded by
    the pixels and points whatever the level layout.

    Parameters
    ----------
    draw : bool
        Draw a picture whenever fed bytes bring new points; otherwise `feed` returns
        None and `image` draws on demand.
    max_pixels : int or None
        Refuse images larger than this (default `codec.format.MAX_PIXELS`; None: no
        limit), before allocating anything for them.
    max_level : int, optional
        Decode only levels ``0..max_level``.
    """

    def __init__(self, *, draw=True, max_pixels=fmt.MAX_PIXELS, max_level=None):
        self.draw = draw
        self.max_pixels = max_pixels
        self.max_level = max_level
        self._buffer = bytearray()
        self.layout = None
        self.header = None
        self.level_ends = []  # stream bytes read when each complete level ended
        self.complete = False  # the whole file has arrived and passed every check
        self._crc_checked = False

    @property
    def levels_done(self):
        """Complete levels decoded so far (level 0 is the corners)."""
        return len(self.level_ends)

    @property
    def points_done(self):
        """Points decoded so far: the complete levels' and the next level's first ones."""
        return self._mesh.n + len(self._pending_xy) if self.header else 0

    def feed(self, data):
        """Add bytes; returns the picture of every point received so far if these bytes
        brought new points (and ``draw`` is on), else None."""
        self._buffer += data
        if self.layout is None:
            self.layout = fmt.read_layout(self._buffer, self.max_pixels)
            if self.layout is None:
                return None
            self._start(self.layout.header)
        lay = self.layout
        if len(self._buffer) > lay.end:
            raise TriFormatError(f"{len(self._buffer) - lay.end} bytes after the end of the "
                                 "file", "trailing-data")
        whole = len(self._buffer) == lay.end
        if whole and not self._crc_checked:
            if not lay.stream_crc_ok(self._buffer):
                raise TriFormatError("stream CRC mismatch: the file is corrupt", "stream-crc")
            self._crc_checked = True
        stream = bytes(self._buffer[lay.stream_start:lay.stream_start + lay.stream_length])
        before, was_complete = self.points_done, self.complete
        self._decode(stream, whole)
        if whole and not self.complete and self.levels_done == len(lay.header.levels):
            self._check_end(lay.stream_length)
            self.complete = True
        # a picture when points arrive, and once more when the file is known whole
        fresh = self.points_done > before or (self.complete and not was_complete)
        if self.draw and fresh and self._drawable():
            return self.image()
        return None

    def _start(self, header):
        self.header = header
        self._quantizer = Quantizer(header.dtype, header.channels, header.transform,
                                    header.step, header.offset)
        self._mesh = ProgressiveMesh(header.width, header.height, header.channels)
        self._stream = entropy.StreamDecoder(header.channels)
        self._corners = np.array(fmt.corners(header.width, header.height), np.int64)
        self._taken = np.zeros(0, np.int64)  # sorted pixel indices of complete levels
        self._pending_xy = np.zeros((0, 2), np.int64)
        self._pending_values = np.zeros((0, header.channels), np.int64)
        self._last_index = -1

    def _wanted_levels(self):
        n = len(self.header.levels)
        return n if self.max_level is None else min(n, self.max_level + 1)

    def _decode(self, stream, whole):
        """Decode every point whose bytes are in ``stream``, level by level."""
        h = self.header
        cells = h.grid_width * h.grid_height
        while self.levels_done < self._wanted_levels():
            k = self.levels_done
            want = h.levels[k] - len(self._pending_xy)
            # in batches: memory follows the points decoded, not the level table
            gaps, values_u, status = self._stream.points(
                stream, whole, min(want, BATCH), fmt.point_syntax(k, h.channels), cells)
            if len(values_u):
                self._accept(k, gaps, values_u, cells)
            if status == entropy.BAD_POSITION:
                raise TriFormatError(f"level {k}: position gap outside the grid", "position")
            if status == entropy.BAD_VALUE:
                raise TriFormatError(f"level {k}: integer longer than the coder allows",
                                     "value-range")
            if status == entropy.NEED_BYTES:
                if whole:
                    raise TriFormatError(f"level {k}: the stream ends before its points "
                                         f"(more than {entropy.READ_AHEAD} bytes past its "
                                         "end)", "stream-length")
                return
            if len(self._pending_xy) < h.levels[k]:
                continue
            try:
                self._mesh.add(self._pending_xy, self._pending_values)
            except ValueError as exc:
                raise TriFormatError(f"level {k}: {exc}", "position") from None
            pixel = self._pending_xy[:, 1] * h.width + self._pending_xy[:, 0]
            self._taken = np.union1d(self._taken, pixel)
            self._pending_xy = self._pending_xy[:0]
            self._pending_values = self._pending_values[:0]
            self._last_index = -1
            self.level_ends.append(self._stream.bytes_read)

    def _accept(self, k, gaps, values_u, cells):
        """Check newly decoded points of level ``k`` and keep them as pending."""
        h = self.header
        if k == 0:
            start = len(self._pending_xy)
            xy = self._corners[start:start + len(values_u)]
        else:
            indices = self._last_index + np.cumsum(gaps + 1)
            if indices[-1] >= cells:
                raise TriFormatError(f"level {k}: point position outside the image",
                                     "position")
            self._last_index = int(indices[-1])
            xy = h.grid_position(indices)
            pixel = xy[:, 1] * h.width + xy[:, 0]
            at = np.searchsorted(self._taken, pixel).clip(max=max(len(self._taken) - 1, 0))
            if len(self._taken) and (self._taken[at] == pixel).any():
                raise TriFormatError(f"level {k}: a point repeats one of an earlier level",
                                     "position")
        values = self._mesh.predict(xy) + fmt.unzigzag(values_u)
        if np.abs(values).max(initial=0) >= fmt.MAX_CODED:
            raise TriFormatError(f"level {k}: vertex value out of range", "value-range")
        self._pending_xy = np.concatenate([self._pending_xy, xy])
        self._pending_values = np.concatenate([self._pending_values, values])

    def _check_end(self, length):
        # reading past length + READ_AHEAD already stopped `_decode`; here, extra bytes
        read = self._stream.bytes_read
        if read < length:
            raise TriFormatError(f"the stream has {length} bytes where its points need "
                                 f"{max(read - entropy.READ_AHEAD, 0)}..{read}",
                                 "stream-length")

    def _drawable(self):
        return self.levels_done > 0

    def image(self):
        """The picture of the points decoded so far."""
        if not self._drawable():
            raise TriFormatError("no picture yet: the image corners have not arrived")
        return self._quantizer.inverse(self._current_mesh().draw())

    def mesh(self):
        """``(points, values, triangles)`` of the points decoded so far (coded values)."""
        m = self._current_mesh()
        return m.xy[:m.n].copy(), m.values[:m.n].copy(), m.triangles()

    def _current_mesh(self):
        """The complete levels' mesh with the next level's points decoded so far."""
        try:
            return self._mesh.with_points(self._pending_xy, self._pending_values)
        except ValueError as exc:
            raise TriFormatError(str(exc), "position") from None


def _decoder_for(data, level, strict, max_pixels):
    if level is not None and level < 0:
        raise ValueError(f"level must be >= 0, got {level}")
    dec = Decoder(draw=False, max_pixels=max_pixels, max_level=level)
    dec.feed(bytes(data))
    if dec.header is None:
        raise TriFormatError("file ends inside its header")
    n_levels = len(dec.header.levels)
    if level is not None and level >= n_levels:
        raise ValueError(f"level {level} requested; the file has {n_levels} levels "
                         f"(0..{n_levels - 1})")
    if not dec.complete and dec.levels_done < dec._wanted_levels():
        message = (f"truncated file: decoded {dec.points_done} of {dec.header.n_points} "
                   f"points ({dec.levels_done} of {n_levels} levels complete)")
        if strict or not dec._drawable():
            raise TriFormatError(message)
        warnings.warn(message, TruncatedFileWarning, stacklevel=3)
    return dec


def decode(data, *, level=None, strict=False, max_pixels=fmt.MAX_PIXELS):
    """Decode .tri bytes to an array of the original dtype and shape.

    Parameters
    ----------
    data : bytes
        A whole file or a prefix of one: a prefix decodes to the picture of every
        point it holds.
    level : int, optional
        Decode only levels ``0..level`` (a coarser picture).
    strict : bool
        Raise `TriFormatError` on a truncated file instead of decoding what it holds
        with a `TruncatedFileWarning`.
    max_pixels : int or None
        Refuse larger images (a guard against hostile headers); None: no limit.
    """
    return _decoder_for(data, level, strict, max_pixels).image()


def decode_mesh(data, *, level=None, strict=False, max_pixels=fmt.MAX_PIXELS):
    """``(points, values, triangles)`` of a file: the mesh itself, values decoded."""
    dec = _decoder_for(data, level, strict, max_pixels)
    points, coded, triangles = dec.mesh()
    values = dec._quantizer.inverse(coded[None])
    return points, values.reshape(len(points), -1), triangles


def read_header(data, *, max_pixels=fmt.MAX_PIXELS):
    """The `codec.format.Header` of a file, from its first bytes only (nothing decoded).

    Raises `TriFormatError` if ``data`` ends inside the header or breaks a header rule.
    """
    layout = fmt.read_layout(bytes(data), max_pixels)
    if layout is None:
        raise TriFormatError("file ends inside its header")
    return layout.header


def read_info(data, *, max_pixels=fmt.MAX_PIXELS):
    """Header fields and per-level sizes of a file, without drawing anything."""
    dec = Decoder(draw=False, max_pixels=max_pixels)
    dec.feed(bytes(data))
    if dec.header is None:
        raise TriFormatError("file ends inside its header")
    h = dec.header
    ends = [0] + dec.level_ends
    return {
        "width": h.width, "height": h.height, "channels": h.channels,
        "dtype": str(h.dtype), "transform": ["none", "YCoCg-R"][h.transform],
        "metric": fmt.METRICS[h.metric], "step": h.step, "offset": h.offset,
        "grid": h.grid, "points": h.n_points, "levels": list(h.levels),
        "level_bytes": [b - a for a, b in zip(ends, ends[1:])],
        "points_decoded": dec.points_done, "chunks": [bytes(k) for k, _ in h.chunks],
        "header_bytes": dec.layout.stream_start, "stream_bytes": dec.layout.stream_length,
        "complete": dec.complete, "bytes": len(data),
    }
