"""The .tri file format, version 1, as code: constants, header and chunks.

See ``format_spec/tri-format.md`` for the normative text; the order here follows the
order of the bytes in a file.
"""
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from ._jit import jit
from .delaunay import MAX_SIDE


class TriFormatError(ValueError):
    """A .tri file is malformed, corrupt, truncated or unsupported."""


SIGNATURE = b"\x89TRI\r\n\x1a\n"
VERSION = 1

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

_HEADER_FIXED = struct.Struct(">BIIBBBBddIH")  # version .. level count


@dataclass
class Header:
    """The IHDR chunk.

    ``levels`` holds the number of points of each level; level 0 is the image corners.
    Decoded sample ``= offset + step * coded value`` (rounded and clipped for integer
    sample types), after the inverse colour transform.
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

    @property
    def n_points(self):
        return sum(self.levels)

    def pack(self):
        fixed = _HEADER_FIXED.pack(VERSION, self.width, self.height, self.channels,
                                   SAMPLE_CODES[np.dtype(self.dtype)], self.transform,
                                   self.metric, self.step, self.offset, self.n_points,
                                   len(self.levels))
        return fixed + struct.pack(f">{len(self.levels)}I", *self.levels)

    @classmethod
    def unpack(cls, payload, max_pixels=MAX_PIXELS):
        if len(payload) < _HEADER_FIXED.size:
            raise TriFormatError("IHDR chunk is too short")
        (version, width, height, channels, sample, transform, metric, step, offset, n_points,
         n_levels) = _HEADER_FIXED.unpack_from(payload)
        if version != VERSION:
            raise TriFormatError(f"unsupported format version {version} (this decoder "
                                 f"reads version {VERSION})")
        if len(payload) != _HEADER_FIXED.size + 4 * n_levels:
            raise TriFormatError("IHDR length does not match its level count")
        levels = list(struct.unpack_from(f">{n_levels}I", payload, _HEADER_FIXED.size))
        header = cls(width, height, channels, SAMPLE_TYPES.get(sample), transform, metric,
                     step, offset, levels)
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
        if self.dtype.kind == "f" and (abs(self.offset) + self.step * MAX_CODED
                                       > np.finfo(self.dtype).max):
            raise TriFormatError(f"value step {self.step} and offset {self.offset} overflow "
                                 f"{self.dtype}")
        if not self.levels or self.levels[0] != len(corners(w, h)):
            raise TriFormatError("level 0 must hold exactly the image corners")
        if any(n < 1 for n in self.levels):
            raise TriFormatError("empty level in the level table")
        if n_points is not None and n_points != self.n_points:
            raise TriFormatError(f"level table adds up to {self.n_points} points, header "
                                 f"says {n_points}")
        if self.n_points > w * h:
            raise TriFormatError(f"{self.n_points} points for only {w * h} pixels")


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


# ---- integer coding of one level ------------------------------------------------
# A non-negative integer u is a token byte plus extra bits: u < 16 is its own token;
# otherwise with b = bit length of u, token = 16 + 2*(b-5) + (bit b-2 of u), followed by
# the b-2 low bits of u, most significant first.

TOKEN_DIRECT = 16
MAX_TOKEN = TOKEN_DIRECT + 2 * (40 - 5) + 1  # values below 2**40


def zigzag(v):
    v = np.asarray(v, np.int64)
    return np.where(v >= 0, 2 * v, -2 * v - 1)


def unzigzag(u):
    u = np.asarray(u, np.int64)
    return np.where(u & 1, -(u >> 1) - 1, u >> 1)


@jit
def _bit_length(v):
    b = 0
    while v >> b:
        b += 1
    return b


@jit
def _tokens(u, tokens, extra, nbits):
    total = 0
    for i in range(u.shape[0]):
        v = u[i]
        if v < TOKEN_DIRECT:
            tokens[i] = v
            nbits[i] = 0
            extra[i] = 0
        else:
            b = _bit_length(v)
            tokens[i] = TOKEN_DIRECT + 2 * (b - 5) + ((v >> (b - 2)) & 1)
            nbits[i] = b - 2
            extra[i] = v & ((np.int64(1) << (b - 2)) - 1)
        total += nbits[i]
    return total


@jit
def _pack_bits(extra, nbits, total):
    out = np.zeros((total + 7) // 8, np.uint8)
    pos = 0
    for i in range(extra.shape[0]):
        for k in range(nbits[i] - 1, -1, -1):
            if (extra[i] >> k) & 1:
                out[pos >> 3] |= np.uint8(0x80 >> (pos & 7))
            pos += 1
    return out


@jit
def _untokens(tokens, bits, out):
    """Decode ``tokens`` with extra bits from ``bits``; returns bits used or -1 if short."""
    pos = 0
    limit = bits.shape[0] * 8
    for i in range(tokens.shape[0]):
        t = np.int64(tokens[i])
        if t < TOKEN_DIRECT:
            out[i] = t
            continue
        b = (t - TOKEN_DIRECT) // 2 + 5
        v = np.int64(2 | ((t - TOKEN_DIRECT) & 1))
        for _ in range(b - 2):
            if pos >= limit:
                return -1
            v = (v << 1) | ((bits[pos >> 3] >> (7 - (pos & 7))) & 1)
            pos += 1
        out[i] = v
    return pos


def pack_level(indices, residuals):
    """Bytes of one level: position tokens, value tokens, then all extra bits.

    ``indices`` are the level's pixel indices ``y * width + x`` in ascending order, coded
    as gaps ``index - previous - 1`` (previous = -1 at the start); ``residuals`` (n,
    channels) are the vertex values minus their prediction, zigzag coded, point by point.
    """
    indices = np.asarray(indices, np.int64)
    gaps = np.diff(indices, prepend=-1) - 1
    u = np.concatenate([gaps, zigzag(np.asarray(residuals, np.int64).ravel())])
    if len(u) and (u.min() < 0 or u.max() >= 1 << 40):
        raise ValueError("level values out of the codable range")
    tokens = np.empty(len(u), np.uint8)
    extra = np.empty(len(u), np.int64)
    nbits = np.empty(len(u), np.int64)
    total = _tokens(u, tokens, extra, nbits)
    return tokens.tobytes() + _pack_bits(extra, nbits, total).tobytes()


def unpack_level(data, n, channels, n_pixels):
    """Inverse of `pack_level`: ``(indices, residuals)``; `TriFormatError` if malformed."""
    n_tokens = n * (1 + channels)
    if len(data) < n_tokens:
        raise TriFormatError("level data is shorter than its token count")
    tokens = np.frombuffer(data, np.uint8, n_tokens)
    if tokens.size and tokens.max() > MAX_TOKEN:
        raise TriFormatError("invalid token in level data")
    bits = np.frombuffer(data, np.uint8, offset=n_tokens)
    u = np.empty(n_tokens, np.int64)
    used = _untokens(tokens, bits, u)
    if used < 0 or (used + 7) // 8 != len(bits):
        raise TriFormatError("level data length does not match its tokens")
    if n and u[:n].max() >= n_pixels:
        raise TriFormatError("point position outside the image")
    indices = np.cumsum(u[:n] + 1) - 1
    if n and indices[-1] >= n_pixels:
        raise TriFormatError("point position outside the image")
    residuals = unzigzag(u[n:]).reshape(n, channels)
    return indices, residuals
