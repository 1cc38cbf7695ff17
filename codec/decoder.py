""".tri bytes -> image: parse chunks, rebuild the mesh level by level, draw it."""
import warnings

import numpy as np

from . import entropy
from . import format as fmt
from .format import TriFormatError
from .mesh import ProgressiveMesh
from .metrics import METRICS
from .quantize import Quantizer

class TruncatedFileWarning(UserWarning):
    """A file ended before its last level; the complete levels were decoded."""


class Decoder:
    """Streaming decoder: `feed` bytes as they arrive, get an image per complete level.

    Parameters
    ----------
    draw_levels : bool
        Draw an image at every completed level (for progressive display); otherwise
        `feed` returns no images and `image` draws on demand.
    max_pixels : int
        Refuse images larger than this (default `codec.format.MAX_PIXELS`).
    """

    def __init__(self, draw_levels=True, max_pixels=fmt.MAX_PIXELS):
        self.draw_levels = draw_levels
        self.max_pixels = max_pixels
        self._buffer = bytearray()
        self._pos = 0
        self._signed = False
        self.header = None
        self.level_bytes = []  # chunk sizes of the levels decoded so far
        self.ended = False
        self._mesh = None

    @property
    def levels_done(self):
        return len(self.level_bytes)

    @property
    def complete(self):
        return self.ended

    def feed(self, data):
        """Add bytes; returns the images of the levels they completed (maybe none)."""
        self._buffer += data
        images = []
        if not self._signed:
            if len(self._buffer) < len(fmt.SIGNATURE):
                if not fmt.SIGNATURE.startswith(bytes(self._buffer)):
                    raise TriFormatError("not a .tri file (bad signature)")
                return images
            if bytes(self._buffer[:len(fmt.SIGNATURE)]) != fmt.SIGNATURE:
                raise TriFormatError("not a .tri file (bad signature)")
            self._signed = True
            self._pos = len(fmt.SIGNATURE)
        while not self.ended:
            chunk = fmt.read_chunk(self._buffer, self._pos)
            if chunk is None:
                break
            kind, payload, nxt = chunk
            self._chunk(kind, payload, nxt - self._pos)
            self._pos = nxt
            if kind == fmt.CHUNK_LEVEL and self.draw_levels:
                images.append(self.image())
        del self._buffer[:self._pos]
        self._pos = 0
        return images

    def _chunk(self, kind, payload, size):
        if self.header is None:
            if kind != fmt.CHUNK_HEADER:
                raise TriFormatError(f"first chunk is {kind!r}, expected IHDR")
            self.header = fmt.Header.unpack(payload, self.max_pixels)
            h = self.header
            self._quantizer = Quantizer(h.dtype, h.channels, h.transform, h.step, h.offset)
            self._mesh = ProgressiveMesh(h.width, h.height, h.channels, h.n_points)
            self._models = entropy.new_models(h.channels)
            return
        if kind == fmt.CHUNK_LEVEL:
            if self.levels_done >= len(self.header.levels):
                raise TriFormatError("more LEVL chunks than the level table lists")
            self._level(payload)
            self.level_bytes.append(size)
        elif kind == fmt.CHUNK_END:
            if self.levels_done != len(self.header.levels):
                raise TriFormatError(f"IEND after {self.levels_done} of "
                                     f"{len(self.header.levels)} levels")
            self.ended = True
        elif kind == fmt.CHUNK_HEADER:
            raise TriFormatError("second IHDR chunk")
        elif not kind[:1].islower():  # lower-case first letter: ancillary, skip it
            raise TriFormatError(f"unknown critical chunk {kind!r}")

    def _level(self, payload):
        h = self.header
        k = self.levels_done
        n = h.levels[k]
        cells = h.grid_width * h.grid_height
        coded = entropy.decode_level(payload, self._models, n if k else 0, n, h.channels,
                                     cells)
        if coded is None:
            raise TriFormatError(f"level {k} is corrupt")
        gaps, values_u = coded
        if k == 0:
            xy = np.array(fmt.corners(h.width, h.height), np.int64)
        else:
            indices = np.cumsum(gaps + 1) - 1
            if indices[-1] >= cells:
                raise TriFormatError(f"level {k}: point position outside the image")
            xy = h.grid_position(indices)
        residuals = fmt.unzigzag(values_u)
        values = self._mesh.predict(xy) + residuals
        if np.abs(values).max(initial=0) >= fmt.MAX_CODED:
            raise TriFormatError("vertex value out of range")
        try:
            self._mesh.add(xy, values)
        except ValueError as exc:
            raise TriFormatError(f"level {self.levels_done}: {exc}") from None

    def image(self):
        """The image of the levels decoded so far."""
        if self.levels_done == 0:
            raise TriFormatError("no complete level yet")
        return self._quantizer.inverse(self._mesh.draw())

    def mesh(self):
        """``(points, values, triangles)`` of the levels decoded so far (coded values)."""
        m = self._mesh
        return m.xy[:m.n].copy(), m.values[:m.n].copy(), m.triangles()


def _decoder_for(data, level, strict, max_pixels):
    dec = Decoder(draw_levels=False, max_pixels=max_pixels)
    if level is not None:
        if level < 0:
            raise ValueError(f"level must be >= 0, got {level}")
        end = _prefix_end(data, level)
        data = data[:end] if end is not None else data
    dec.feed(data)
    if dec.header is None:
        raise TriFormatError("file ends before its header")
    if dec.levels_done == 0:
        raise TriFormatError("file ends before its first level")
    if level is not None and dec.levels_done < level + 1 and dec.levels_done == len(
            dec.header.levels):
        raise ValueError(f"level {level} requested; the file has "
                         f"{len(dec.header.levels)} levels (0..{len(dec.header.levels) - 1})")
    wanted = len(dec.header.levels) if level is None else level + 1
    if dec.levels_done < wanted or (level is None and not dec.ended):
        message = (f"truncated file: decoded {dec.levels_done} of "
                   f"{len(dec.header.levels)} levels")
        if strict:
            raise TriFormatError(message)
        warnings.warn(message, TruncatedFileWarning, stacklevel=3)
    return dec


def _prefix_end(data, level):
    """Byte offset just after LEVL chunk ``level``, or None if the file is shorter."""
    pos = len(fmt.SIGNATURE)
    seen = -1
    while True:
        try:
            chunk = fmt.read_chunk(data, pos)
        except TriFormatError:
            return None  # let the decoder report it
        if chunk is None:
            return None
        kind, _, pos = chunk
        if kind == fmt.CHUNK_LEVEL:
            seen += 1
            if seen == level:
                return pos


def decode(data, level=None, strict=False, max_pixels=fmt.MAX_PIXELS):
    """Decode .tri bytes to an array of the original dtype and shape.

    Parameters
    ----------
    data : bytes
        A whole file or a prefix of one.
    level : int, optional
        Decode only levels ``0..level`` (a coarser picture).
    strict : bool
        Raise `TriFormatError` on a truncated file instead of decoding its complete
        levels with a `TruncatedFileWarning`.
    max_pixels : int
        Refuse larger images (a guard against hostile headers).
    """
    return _decoder_for(bytes(data), level, strict, max_pixels).image()


def decode_mesh(data, level=None, strict=False, max_pixels=fmt.MAX_PIXELS):
    """``(points, values, triangles)`` of a file: the mesh itself, values decoded."""
    dec = _decoder_for(bytes(data), level, strict, max_pixels)
    points, coded, triangles = dec.mesh()
    values = dec._quantizer.inverse(coded[None])
    return points, values.reshape(len(points), -1), triangles


def read_info(data, max_pixels=fmt.MAX_PIXELS):
    """Header fields and per-level sizes of a file, without drawing anything."""
    dec = Decoder(draw_levels=False, max_pixels=max_pixels)
    dec.feed(bytes(data))
    if dec.header is None:
        raise TriFormatError("file ends before its header")
    h = dec.header
    return {
        "width": h.width, "height": h.height, "channels": h.channels,
        "dtype": str(h.dtype), "transform": ["none", "YCoCg-R"][h.transform],
        "metric": METRICS[h.metric] if h.metric < len(METRICS) else f"unknown ({h.metric})",
        "step": h.step, "offset": h.offset,
        "grid": h.grid, "points": h.n_points, "levels": list(h.levels),
        "level_bytes": list(dec.level_bytes),
        "complete": dec.ended, "bytes": len(data),
    }
