""".tri bytes -> image: parse the header, decode the points as their bytes arrive, draw."""
import warnings
from typing import Any

import numpy as np

from . import entropy, voids
from . import format as fmt
from .format import TriFormatError
from .mesh import ProgressiveMesh
from .quantize import Quantizer
from .raster import target_size

Data = bytes | bytearray | memoryview  # a file or a prefix of one, as the decoders take it

BATCH = 1 << 14  # points decoded per call of the range decoder


class TruncatedFileWarning(UserWarning):
    """A file ended before its end; the picture of the points received was decoded."""


class _Points:
    """Points of a partial level and their values, in arrays that double as they fill."""

    def __init__(self, channels):
        self.xy = np.zeros((16, 2), np.int64)
        self.values = np.zeros((16, channels), np.int64)
        self.n = 0

    def add(self, xy, values):
        need = self.n + len(xy)
        if need > len(self.xy):
            capacity = max(need, 2 * len(self.xy))
            self.xy = np.resize(self.xy, (capacity, 2))
            self.values = np.resize(self.values, (capacity, self.values.shape[1]))
        self.xy[self.n:need], self.values[self.n:need] = xy, values
        self.n = need

    def clear(self):
        self.n = 0


class Decoder:
    """Streaming decoder: `feed` bytes as they arrive, get the picture they hold.

    Every record whose bytes have arrived is drawn (section 6 of the spec), not only
    whole levels; `feed` draws at most one picture a call, so the work is bounded by
    the pixels and points whatever the level layout. Each byte is parsed once: the
    header and the range decoder go on from where the last piece ended.

    Parameters
    ----------
    draw : bool
        Draw a picture whenever fed bytes bring new records; otherwise `feed` returns
        None and `image` draws on demand.
    max_pixels : int or None
        Refuse images larger than this (default `codec.format.MAX_PIXELS`; None: no
        limit), before allocating anything for them.
    max_level : int, optional
        Decode only levels ``0..max_level``.
    scale, size : float or (height, width), optional
        Draw the pictures at the coded size times ``scale``, or at ``size``: the mesh
        itself sampled at that size (spec section 9), not an upscale of its pixels.
    """

    def __init__(self, *, draw: bool = True, max_pixels: int | None = fmt.MAX_PIXELS,
                 max_level: int | None = None, scale: float | None = None,
                 size: tuple[int, int] | None = None) -> None:
        target_size(1, 1, scale, size)  # bad arguments fail before any byte is read
        self._draw_at = scale, size
        self.draw = draw
        self.max_pixels = max_pixels
        self.max_level = max_level
        self._buffer = bytearray()
        self._header_reader = fmt.HeaderReader(self._buffer, max_pixels)
        self.layout = None
        self.header = None
        self.level_ends = []  # stream bytes read when each complete level ended
        self.complete = False  # the whole file has arrived and passed every check
        self._crc_checked = False

    @property
    def levels_done(self):
        """Complete levels decoded so far (level 0 is the corners), corrections included."""
        return len(self.level_ends)

    @property
    def points_done(self):
        """Points decoded so far: the complete levels' and the next level's first ones."""
        return self._mesh.n + self._pending.n if self.header else 0

    def feed(self, data: Data) -> np.ndarray | None:
        """Add bytes; returns the picture of every record received so far if these bytes
        brought new ones (and ``draw`` is on), else None."""
        self._buffer += data
        if self.layout is None:
            self.layout = self._header_reader.resume()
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
        before, was_complete = self._records, self.complete
        stream = memoryview(self._buffer)[lay.stream_start:lay.stream_start + lay.stream_length]
        try:
            self._decode(stream, whole)
        finally:
            stream.release()  # so that the buffer can grow again
        if whole and not self.complete and self.levels_done == len(lay.header.level_points):
            self._check_end(lay.stream_length)
            self.complete = True
        # a picture when records arrive, and once more when the file is known whole
        fresh = self._records > before or (self.complete and not was_complete)
        if self.draw and fresh and self._drawable():
            return self.image()
        return None

    def _start(self, header):
        self.header = header
        self._voids = voids.read(header)  # [voids], after the header's rules and limits
        self._quantizer = Quantizer(header.dtype, header.channels, header.transform,
                                    header.step, header.offset)
        self._mesh = ProgressiveMesh(header.width, header.height, header.channels)
        self._stream = entropy.StreamDecoder(header.channels)
        self._scan = fmt.Scan(header.grid_width, header.grid_height)
        self._corners = np.array(fmt.corners(header.width, header.height), np.int64)
        self._taken = np.zeros(0, np.int64)  # sorted pixel indices of complete levels
        self._pending = _Points(header.channels)
        self._last_rank = -1
        self._correcting = False  # the current level's points are in; its corrections next
        self._corrected = 0  # vertices corrected so far by the current level
        self._records = 0
        self._size = target_size(header.width, header.height, *self._draw_at)
        if self.max_pixels is not None and self._size[0] * self._size[1] > self.max_pixels:
            raise TriFormatError(f"a picture of {self._size[1]}x{self._size[0]} pixels is "
                                 f"over the decoder's limit of {self.max_pixels} (pass "
                                 "max_pixels to raise it)")

    def _wanted_levels(self):
        n = len(self.header.level_points)
        return n if self.max_level is None else min(n, self.max_level + 1)

    def _decode(self, stream, whole):
        """Decode every record whose bytes are in ``stream``, level by level."""
        h = self.header
        while self.levels_done < self._wanted_levels():
            k = self.levels_done
            if self._correcting:
                want = self._mesh.n - h.level_points[k] - self._corrected
                syntax = entropy.correction_syntax(h, k)
            else:
                want = h.level_points[k] - self._pending.n
                syntax = entropy.point_syntax(h, k)
            # in batches: memory follows the records decoded, not the level table
            tokens, status = self._stream.records(stream, whole, min(want, BATCH), syntax)
            complete = len(tokens) - (status == entropy.BAD_UNARY)
            if self._correcting:
                self._correct(k, tokens, complete)
            else:
                self._accept(k, tokens, complete)
            self._records += complete
            if status == entropy.BAD_UNARY:
                raise TriFormatError(f"level {k}: integer longer than the coder allows",
                                     "value-range")
            if status == entropy.NEED_BYTES:
                if whole:
                    raise TriFormatError(f"level {k}: the stream ends before its records "
                                         f"(more than {entropy.READ_AHEAD} bytes past its "
                                         "end)", "stream-length")
                return
            if self._correcting:
                if self._corrected == self._mesh.n - h.level_points[k]:
                    self._end_level()
            elif self._pending.n == h.level_points[k]:
                self._join(k)

    def _join(self, k):
        """The points of level ``k`` are all in: they join the mesh."""
        h, pending = self.header, self._pending
        xy, values = pending.xy[:pending.n], pending.values[:pending.n]
        try:
            self._mesh.add(xy, values)
        except ValueError as exc:
            raise TriFormatError(f"level {k}: {exc}", "position") from None
        # the level's points repeat no earlier vertex (checked): a sort, not a union
        self._taken = np.sort(np.concatenate([self._taken, xy[:, 1] * h.width + xy[:, 0]]))
        pending.clear()
        self._last_rank = -1
        if h.corrections[k] and len(entropy.correction_syntax(h, k)) and \
                self._mesh.n > h.level_points[k]:
            self._correcting, self._corrected = True, 0
        else:
            self._end_level()

    def _end_level(self):
        self._correcting = False
        self.level_ends.append(self._stream.bytes_read)

    def _accept(self, k, tokens, complete):
        """Check the point records of level ``k`` just decoded, in order (section 10,
        step 7), raising for the first broken rule; keep the ``complete`` ones."""
        h = self.header
        coded = h.coded(k)
        units = h.units(k)
        if k == 0:  # corners: each predicted by the previous one
            start = self._pending.n
            xy = self._corners[start:start + complete]
            previous = self._pending.values[start - 1] if start else np.zeros(h.channels,
                                                                                np.int64)
            values = previous + np.cumsum(units * fmt.unzigzag(tokens[:complete]), axis=0)
            first_bad_value = _first(np.abs(values) >= fmt.MAX_CODED)
            first_bad_position = len(tokens)
        else:
            gaps = tokens[:, 0]
            has_gap = gaps >= 0  # the gap itself may be a broken unary run
            ranks = self._last_rank + np.cumsum(np.where(has_gap, gaps, 0) + 1)
            cells = h.grid_width * h.grid_height
            outside = has_gap & (ranks >= cells)
            first_bad_position = _first(outside)
            xy = h.grid_position(self._scan.cells(ranks[:first_bad_position]))
            pixel = xy[:, 1] * h.width + xy[:, 0]
            at = np.searchsorted(self._taken, pixel).clip(max=max(len(self._taken) - 1, 0))
            taken = (self._taken[at] == pixel) if len(self._taken) else pixel < 0
            first_bad_position = min(first_bad_position, _first(taken & has_gap[:len(taken)]))
            usable = min(first_bad_position, complete)
            xy = xy[:usable]
            values = self._mesh.predict(xy)
            values[:, coded] += units[coded] * fmt.unzigzag(tokens[:usable, 1:])
            first_bad_value = _first(np.abs(values) >= fmt.MAX_CODED)
            if first_bad_position < len(tokens) and first_bad_position <= first_bad_value:
                raise TriFormatError(f"level {k}: point {self._pending.n + first_bad_position}"
                                     " is outside the grid or repeats an earlier vertex",
                                     "position")
            if usable:
                self._last_rank = int(ranks[usable - 1])
        if first_bad_value < len(values):
            raise TriFormatError(f"level {k}: vertex value out of range", "value-range")
        self._pending.add(xy, values)

    def _correct(self, k, tokens, complete):
        """Apply the correction records of level ``k`` just decoded, in order."""
        h = self.header
        columns = np.flatnonzero(h.coded(k))
        rows = self._mesh.values[self._corrected:self._corrected + complete]
        corrected = rows[:, columns] + h.units(k)[columns] * fmt.unzigzag(tokens[:complete])
        if (np.abs(corrected) >= fmt.MAX_CODED).any():
            raise TriFormatError(f"level {k}: corrected value out of range", "value-range")
        rows[:, columns] = corrected
        self._corrected += complete

    def _check_end(self, length):
        # reading past length + READ_AHEAD already stopped `_decode`; here, extra bytes
        read = self._stream.bytes_read
        if read < length:
            raise TriFormatError(f"the stream has {length} bytes where its records need "
                                 f"{max(read - entropy.READ_AHEAD, 0)}..{read}",
                                 "stream-length")

    def _drawable(self):
        return self.levels_done > 0

    def image(self) -> np.ndarray:
        """The picture of the records decoded so far."""
        if not self._drawable():
            raise TriFormatError("no picture yet: the image corners have not arrived")
        return voids.apply(self._voids, self._current_mesh().draw(self._size, self._quantizer))

    def mesh(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(points, values, triangles)`` of the points decoded so far (coded values)."""
        m = self._current_mesh()
        return m.xy[:m.n].copy(), m.values[:m.n].copy(), m.triangles()

    def _current_mesh(self):
        """The complete levels' mesh with the next level's points decoded so far."""
        pending = self._pending
        try:
            return self._mesh.with_points(pending.xy[:pending.n], pending.values[:pending.n])
        except ValueError as exc:
            raise TriFormatError(str(exc), "position") from None


def _first(flags):
    """Index of the first true flag, or ``len(flags)``."""
    flags = np.asarray(flags)
    if flags.ndim > 1:
        flags = flags.any(axis=1)
    return int(np.argmax(flags)) if flags.any() else len(flags)


def _decoder_for(data, level, strict, max_pixels, scale=None, size=None):
    if level is not None and level < 0:
        raise ValueError(f"level must be >= 0, got {level}")
    dec = Decoder(draw=False, max_pixels=max_pixels, max_level=level, scale=scale, size=size)
    dec.feed(bytes(data))
    if dec.header is None:
        raise TriFormatError("file ends inside its header")
    n_levels = len(dec.header.level_points)
    if level is not None and level >= n_levels:
        raise ValueError(f"level {level} requested; the file has {n_levels} levels "
                         f"(0..{n_levels - 1})")
    # every record decoded is not yet a whole file: its stream CRC may still be missing
    if not dec.complete and (level is None or dec.levels_done < dec._wanted_levels()):
        if dec.levels_done < dec._wanted_levels():
            message = (f"truncated file: decoded {dec.points_done} of {dec.header.n_points} "
                       f"points ({dec.levels_done} of {n_levels} levels complete)")
        else:
            message = "truncated file: the file ends before its stream CRC"
        if strict or not dec._drawable():
            raise TriFormatError(message)
        warnings.warn(message, TruncatedFileWarning, stacklevel=3)
    return dec


def decode(data: Data, *, level: int | None = None, strict: bool = False,
           max_pixels: int | None = fmt.MAX_PIXELS, scale: float | None = None,
           size: tuple[int, int] | None = None) -> np.ndarray:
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
    scale : float, optional
        Draw the picture at the coded size times ``scale`` (each side rounded half up,
        at least 1), sampling the mesh itself at that size (spec section 9).
    size : (height, width), optional
        Draw the picture at this size instead (1..65536 a side).
    """
    return _decoder_for(data, level, strict, max_pixels, scale, size).image()


def decode_mesh(data: Data, *, level: int | None = None, strict: bool = False,
                max_pixels: int | None = fmt.MAX_PIXELS
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(points, values, triangles)`` of a file: the mesh itself, values decoded."""
    dec = _decoder_for(data, level, strict, max_pixels)
    points, coded, triangles = dec.mesh()
    values = dec._quantizer.inverse(coded[None])
    return points, values.reshape(len(points), -1), triangles


def read_info(data: Data, *, max_pixels: int | None = fmt.MAX_PIXELS) -> dict[str, Any]:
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
        "metric": None if h.metric is None else fmt.METRICS[h.metric], "step": h.step, "offset": h.offset,
        "grid": h.grid, "points": h.n_points, "levels": list(h.level_points),
        "level_bytes": [b - a for a, b in zip(ends, ends[1:])],
        "points_decoded": dec.points_done, "chunks": [bytes(k) for k, _ in h.chunks],
        "header_bytes": dec.layout.stream_start, "stream_bytes": dec.layout.stream_length,
        "complete": dec.complete, "bytes": len(data),
    }
