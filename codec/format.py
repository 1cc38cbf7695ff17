"""The .tri file format, version 1, as code: constants, header and chunks.

See ``format_spec/tri-format.md`` for the normative text; the order here follows the
order of the bytes in a file.
"""
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from .delaunay import MAX_SIDE


class TriFormatError(ValueError):
    """A .tri file is malformed, corrupt, truncated or unsupported."""


SIGNATURE = b"\x89TRI\r\n\x1a\n"
VERSION = 3

CHUNK_HEADER = b"IHDR"
CHUNK_LEVEL = b"LEVL"
CHUNK_END = b"IEND"
_CHUNK_PREFIX = struct.Struct(">I4s")  # payload length, type
_CRC = struct.Struct(">I")
MAX_CHUNK = 1 << 30

# Sample types: code -> numpy dtype.
SAMPLE_TYPES = {0: np.dtype(np.uint8), 1: np.dtype(np.uint16), 2: np.dtype(np.int16),
                3: np.dtype(np.float32), 4: np.dtype(np.float64)}
SAMPLE_CODES = {dtype: code for code, dtype in SAMPLE_TYPES.items()}

TRANSFORM_NONE = 0
TRANSFORM_YCOCG_R = 1

MAX_CHANNELS = 4
MAX_PIXELS = 1 << 27
"""Default largest width * height a decoder accepts, so that a tiny hostile file cannot
ask for gigabytes; callers that expect bigger images pass their own limit."""

MAX_CODED = 1 << 31
"""Vertex values in the coded domain must have magnitude below this."""

_HEADER_FIXED = struct.Struct(">BIIBBBBBddIH")  # version .. level count


@dataclass
class Header:
    """The IHDR chunk.

    ``levels`` holds the number of points of each level; level 0 is the image corners.
    Decoded sample ``= offset + step * coded value`` (rounded and clipped for integer
    sample types), after the inverse colour transform. Points after the corners lie on
    the ``grid``: both coordinates are multiples of it.
    """
    width: int
    height: int
    channels: int
    dtype: np.dtype
    transform: int
    metric: int
    step: float
    offset: float
    levels: list
    grid: int = 1

    @property
    def n_points(self):
        return sum(self.levels)

    def pack(self):
        fixed = _HEADER_FIXED.pack(VERSION, self.width, self.height, self.channels,
                                   SAMPLE_CODES[np.dtype(self.dtype)], self.transform,
                                   self.metric, self.grid, self.step, self.offset,
                                   self.n_points, len(self.levels))
        return fixed + struct.pack(f">{len(self.levels)}I", *self.levels)

    @classmethod
    def unpack(cls, payload, max_pixels=MAX_PIXELS):
        if len(payload) < _HEADER_FIXED.size:
            raise TriFormatError("IHDR chunk is too short")
        (version, width, height, channels, sample, transform, metric, grid, step, offset,
         n_points, n_levels) = _HEADER_FIXED.unpack_from(payload)
        if version != VERSION:
            raise TriFormatError(f"unsupported format version {version} (this decoder "
                                 f"reads version {VERSION})")
        if len(payload) != _HEADER_FIXED.size + 4 * n_levels:
            raise TriFormatError("IHDR length does not match its level count")
        levels = list(struct.unpack_from(f">{n_levels}I", payload, _HEADER_FIXED.size))
        header = cls(width, height, channels, SAMPLE_TYPES.get(sample), transform, metric,
                     step, offset, levels, grid)
        header.validate(sample, n_points, max_pixels)
        return header

    def validate(self, sample=None, n_points=None, max_pixels=MAX_PIXELS):
        """Raise `TriFormatError` if the header is impossible or over ``max_pixels``."""
        w, h = self.width, self.height
        if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
            raise TriFormatError(f"image size {w}x{h} outside 1..{MAX_SIDE}")
        if w * h > max_pixels:
            raise TriFormatError(f"image of {w * h} pixels exceeds the decoder's limit of "
                                 f"{max_pixels} (pass max_pixels to raise it)")
        if not 1 <= self.channels <= MAX_CHANNELS:
            raise TriFormatError(f"channel count {self.channels} outside 1..{MAX_CHANNELS}")
        if self.dtype is None:
            raise TriFormatError(f"unknown sample type {sample}")
        if self.transform not in (TRANSFORM_NONE, TRANSFORM_YCOCG_R):
            raise TriFormatError(f"unknown colour transform {self.transform}")
        if self.transform == TRANSFORM_YCOCG_R and (self.channels != 3
                                                    or self.dtype.kind == "f"):
            raise TriFormatError("YCoCg-R needs 3 integer channels")
        if not (np.isfinite(self.step) and self.step > 0 and np.isfinite(self.offset)):
            raise TriFormatError(f"bad value step {self.step} or offset {self.offset}")
        limit = np.finfo(self.dtype).max if self.dtype.kind == "f" else 2.0 ** 62
        if abs(self.offset) + self.step * MAX_CODED > limit:
            raise TriFormatError(f"value step {self.step} and offset {self.offset} overflow "
                                 f"{self.dtype}")
        if not self.levels or self.levels[0] != len(corners(w, h)):
            raise TriFormatError("level 0 must hold exactly the image corners")
        if any(n < 1 for n in self.levels):
            raise TriFormatError("empty level in the level table")
        if n_points is not None and n_points != self.n_points:
            raise TriFormatError(f"level table adds up to {self.n_points} points, header "
                                 f"says {n_points}")
        if self.grid < 1:
            raise TriFormatError("position grid 0: it must be at least 1")
        room = len(corners(w, h)) + self.grid_width * self.grid_height
        if self.n_points > min(w * h, room):
            raise TriFormatError(f"{self.n_points} points for only {min(w * h, room)} "
                                 "possible positions")

    @property
    def grid_width(self):
        """Grid columns: ``ceil(width / grid)``."""
        return (self.width - 1) // self.grid + 1

    @property
    def grid_height(self):
        return (self.height - 1) // self.grid + 1

    def grid_index(self, xy):
        """Row-major index on the position grid of each ``(x, y)`` grid point."""
        return (xy[:, 1] // self.grid) * self.grid_width + xy[:, 0] // self.grid

    def grid_position(self, index):
        """``(x, y)`` pixels of grid indices: the inverse of `grid_index`."""
        return np.stack([index % self.grid_width, index // self.grid_width], axis=1) * \
            self.grid


def corners(width, height):
    """The image corners in file order, without repeats: (0,0), (w-1,0), (0,h-1), (w-1,h-1)."""
    out = []
    for p in ((0, 0), (width - 1, 0), (0, height - 1), (width - 1, height - 1)):
        if p not in out:
            out.append(p)
    return out


def pack_chunk(kind, payload):
    """Length, type, payload, CRC-32 of type + payload (as in PNG)."""
    return (_CHUNK_PREFIX.pack(len(payload), kind) + payload
            + _CRC.pack(zlib.crc32(payload, zlib.crc32(kind))))


def read_chunk(data, pos):
    """Parse the chunk at ``pos``: ``(kind, payload, next_pos)``, or None if incomplete.

    Raises `TriFormatError` on a bad CRC or an absurd length.
    """
    if len(data) - pos < _CHUNK_PREFIX.size:
        return None
    length, kind = _CHUNK_PREFIX.unpack_from(data, pos)
    if length > MAX_CHUNK:
        raise TriFormatError(f"chunk length {length} is too large")
    end = pos + _CHUNK_PREFIX.size + length
    if len(data) < end + _CRC.size:
        return None
    payload = bytes(data[pos + _CHUNK_PREFIX.size:end])
    (crc,) = _CRC.unpack_from(data, end)
    if crc != zlib.crc32(payload, zlib.crc32(kind)):
        raise TriFormatError(f"CRC mismatch in {kind!r} chunk at byte {pos}: file is corrupt")
    return kind, payload, end + _CRC.size


def zigzag(v):
    """Signed -> unsigned: 0, -1, 1, -2, ... -> 0, 1, 2, 3, ..."""
    v = np.asarray(v, np.int64)
    return np.where(v >= 0, 2 * v, -2 * v - 1)


def unzigzag(u):
    u = np.asarray(u, np.int64)
    return np.where(u & 1, -(u >> 1) - 1, u >> 1)
