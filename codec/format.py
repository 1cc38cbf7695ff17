"""The .tri file format, version 4, as code: constants, varints, header and file layout.

See ``format_spec/tri-format.md`` for the normative text; the order here follows the
order of the bytes in a file. Each check names the spec rule it enforces.
"""
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from . import entropy
from .delaunay import MAX_SIDE


class TriFormatError(ValueError):
    """A .tri file is malformed, corrupt, truncated or unsupported.

    ``rule`` names the rule of the spec that the file breaks (``"position"``,
    ``"header-crc"``...), or is None for a decoder limit or a truncation.
    """

    def __init__(self, message, rule=None):
        super().__init__(f"{message} [{rule}]" if rule else message)
        self.rule = rule


SIGNATURE = b"\x89TR"
VERSION = 4
V3_SIGNATURE = b"\x89TRI\r\n\x1a\n"

MAX_VARINT_BYTES = 5
MAX_LEVELS = 255
MAX_CHUNK = 1 << 24
MAX_STREAM = (1 << 32) - 1
_CRC = struct.Struct(">I")
_FLOATS = struct.Struct(">dd")  # step, offset of float sample types

# Sample types: code -> numpy dtype.
SAMPLE_TYPES = {0: np.dtype(np.uint8), 1: np.dtype(np.uint16), 2: np.dtype(np.int16),
                3: np.dtype(np.float32), 4: np.dtype(np.float64)}
SAMPLE_CODES = {dtype: code for code, dtype in SAMPLE_TYPES.items()}

TRANSFORM_NONE = 0
TRANSFORM_YCOCG_R = 1

# layout byte: channels - 1, sample type, transform, has_chunks; bit 7 reserved
_CHANNEL_BITS = 0x03
_SAMPLE_SHIFT = 2
_SAMPLE_BITS = 0x07
_TRANSFORM_BIT = 0x20
_CHUNKS_BIT = 0x40
_RESERVED_BIT = 0x80

METRICS = ("MAE", "AVS", "SVS", "LMAE", "LAVS", "MAEA", "MAES", "AVSS", "SVSAS", "JC",
           "CZD", "SVSAM")
"""Names of the refinement metrics, indexed by the header's ``metric`` byte."""

MAX_CHANNELS = 4
MAX_PIXELS = 1 << 27
"""Default largest width * height a decoder accepts, so that a tiny hostile file cannot
ask for gigabytes; callers that expect bigger images pass their own limit."""

MAX_CODED = 1 << 31
"""Vertex values in the coded domain must have magnitude below this."""
MAX_INTEGER_SAMPLE = 1 << 62


def crc32(data):
    return zlib.crc32(data) & 0xFFFFFFFF


# ---- varints ------------------------------------------------------------------------

def pack_varint(value):
    """LEB128 bytes of a non-negative integer below 2**35."""
    value = int(value)
    if not 0 <= value < 1 << (7 * MAX_VARINT_BYTES):
        raise ValueError(f"{value} cannot be stored as a varint")
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def zigzag(v):
    """Signed -> unsigned: 0, -1, 1, -2, ... -> 0, 1, 2, 3, ... (numpy arrays or ints)."""
    if isinstance(v, int):
        return 2 * v if v >= 0 else -2 * v - 1
    v = np.asarray(v, np.int64)
    return np.where(v >= 0, 2 * v, -2 * v - 1)


def unzigzag(u):
    if isinstance(u, int):
        return -(u >> 1) - 1 if u & 1 else u >> 1
    u = np.asarray(u, np.int64)
    return np.where(u & 1, -(u >> 1) - 1, u >> 1)


class _Incomplete(Exception):
    """The bytes end inside the header: wait for more."""


class _Reader:
    """Reads header fields from a byte prefix; raises `_Incomplete` past its end."""

    def __init__(self, data):
        self.data, self.pos = data, 0

    def take(self, n):
        if self.pos + n > len(self.data):
            raise _Incomplete
        out = bytes(self.data[self.pos:self.pos + n])
        self.pos += n
        return out

    def byte(self):
        return self.take(1)[0]

    def varint(self, name):
        value = 0
        for i in range(MAX_VARINT_BYTES):
            byte = self.byte()
            value |= (byte & 0x7F) << (7 * i)
            if not byte & 0x80:
                if byte == 0 and i > 0:
                    raise TriFormatError(f"{name}: varint is not minimal", "varint")
                return value
        raise TriFormatError(f"{name}: varint longer than {MAX_VARINT_BYTES} bytes", "varint")


# ---- header -------------------------------------------------------------------------

@dataclass
class Header:
    """The header of a file.

    ``levels`` holds the number of points of each level; level 0 is the image corners.
    Decoded sample ``= offset + step * coded value`` (rounded and clipped for integer
    sample types), after the inverse colour transform. Points after the corners lie on
    the ``grid``: both coordinates are multiples of it. ``chunks`` are ancillary chunks,
    ``(type, payload)`` pairs.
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
    chunks: list = field(default_factory=list)

    @property
    def n_points(self):
        return sum(self.levels)

    @property
    def integer(self):
        return self.dtype.kind != "f"

    def pack(self):
        """The header fields' bytes (section 2), from ``width`` to the chunks."""
        self.validate()
        layout = ((self.channels - 1) | SAMPLE_CODES[np.dtype(self.dtype)] << _SAMPLE_SHIFT
                  | (_TRANSFORM_BIT if self.transform else 0)
                  | (_CHUNKS_BIT if self.chunks else 0))
        out = [pack_varint(self.width), pack_varint(self.height), bytes([layout, self.metric]),
               pack_varint(self.grid)]
        if self.integer:
            out += [pack_varint(int(self.step)), pack_varint(zigzag(int(self.offset)))]
        else:
            out.append(_FLOATS.pack(self.step, self.offset))
        out.append(pack_varint(len(self.levels) - 1))
        out += [pack_varint(n) for n in self.levels[1:]]
        if self.chunks:
            out.append(pack_varint(len(self.chunks)))
            for kind, payload in self.chunks:
                out += [bytes(kind), pack_varint(len(payload)), bytes(payload)]
        return b"".join(out)

    @classmethod
    def _read(cls, reader):
        """Fields from ``reader`` (positioned after the version); ranges unchecked."""
        width, height = reader.varint("width"), reader.varint("height")
        layout, metric = reader.byte(), reader.byte()
        grid = reader.varint("grid")
        sample = (layout >> _SAMPLE_SHIFT) & _SAMPLE_BITS
        if layout & _RESERVED_BIT or sample not in SAMPLE_TYPES:
            raise TriFormatError(f"layout byte {layout:#04x}: reserved bit or sample type "
                                 f"{sample} unknown", "header-range")
        dtype = SAMPLE_TYPES[sample]
        if dtype.kind != "f":
            step = float(reader.varint("step"))
            offset = float(unzigzag(reader.varint("offset")))
        else:
            step, offset = _FLOATS.unpack(reader.take(_FLOATS.size))
        n_levels = reader.varint("level count")
        if n_levels > MAX_LEVELS:
            raise TriFormatError(f"{n_levels} levels (at most {MAX_LEVELS})", "header-range")
        levels = [len(corners(max(width, 1), max(height, 1)))]
        levels += [reader.varint("level size") for _ in range(n_levels)]
        chunks = []
        if layout & _CHUNKS_BIT:
            count = reader.varint("chunk count")
            if count == 0:
                raise TriFormatError("chunk flag set with no chunk", "chunk")
            for _ in range(count):
                kind = reader.take(4)
                length = reader.varint("chunk length")
                if length > MAX_CHUNK:
                    raise TriFormatError(f"chunk {kind!r} of {length} bytes (at most "
                                         f"{MAX_CHUNK})", "chunk")
                chunks.append((kind, reader.take(length)))
        return cls(width, height, (layout & _CHANNEL_BITS) + 1, dtype,
                   int(bool(layout & _TRANSFORM_BIT)), metric, step, offset, levels, grid,
                   chunks)

    def validate(self, max_pixels=None):
        """Raise `TriFormatError` if the header is impossible or over ``max_pixels``."""
        w, h = self.width, self.height
        if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
            raise TriFormatError(f"image size {w}x{h} outside 1..{MAX_SIDE}", "header-range")
        if not 1 <= self.channels <= MAX_CHANNELS:
            raise TriFormatError(f"channel count {self.channels} outside 1..{MAX_CHANNELS}",
                                 "header-range")
        if self.transform == TRANSFORM_YCOCG_R and (self.channels != 3 or not self.integer):
            raise TriFormatError("YCoCg-R needs 3 integer channels", "header-range")
        if not 0 <= self.metric < len(METRICS):
            raise TriFormatError(f"unknown metric {self.metric}", "header-range")
        if not 1 <= self.grid <= MAX_SIDE:
            raise TriFormatError(f"position grid {self.grid} outside 1..{MAX_SIDE}",
                                 "header-range")
        if self.integer:
            if not (float(self.step).is_integer() and float(self.offset).is_integer()
                    and self.step >= 1):
                raise TriFormatError(f"integer samples need an integer step >= 1 and offset, "
                                     f"not {self.step}, {self.offset}", "header-range")
            if abs(int(self.offset)) + int(self.step) * MAX_CODED > MAX_INTEGER_SAMPLE:
                raise TriFormatError(f"value step {self.step:g} and offset {self.offset:g} "
                                     "overflow 63 bits", "value-overflow")
        elif not (np.isfinite(self.step) and self.step > 0 and np.isfinite(self.offset)
                  and abs(self.offset) + self.step * MAX_CODED
                  <= float(np.finfo(self.dtype).max)):
            raise TriFormatError(f"value step {self.step:g} and offset {self.offset:g} "
                                 f"overflow {self.dtype}", "value-overflow")
        if len(self.levels) - 1 > MAX_LEVELS:
            raise TriFormatError(f"{len(self.levels) - 1} levels (at most {MAX_LEVELS})",
                                 "header-range")
        if self.levels[0] != len(corners(w, h)) or any(n < 1 for n in self.levels):
            raise TriFormatError("empty level in the level table", "header-range")
        room = min(w * h, len(corners(w, h)) + self.grid_width * self.grid_height)
        if self.n_points > room:
            raise TriFormatError(f"{self.n_points} points for only {room} possible positions",
                                 "too-many-points")
        for kind, payload in self.chunks:
            kind = bytes(kind)
            if len(kind) != 4 or not (kind.isalpha() and kind.isascii()):
                raise TriFormatError(f"chunk type {kind!r} is not four letters", "chunk")
            if kind[:1].isupper():
                raise TriFormatError(f"unknown critical chunk {kind!r}", "chunk")
            if len(payload) > MAX_CHUNK:
                raise TriFormatError(f"chunk {kind!r} over {MAX_CHUNK} bytes", "chunk")
        if max_pixels is not None and w * h > max_pixels:
            raise TriFormatError(f"image of {w * h} pixels exceeds the decoder's limit of "
                                 f"{max_pixels} (pass max_pixels to raise it)")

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


def point_syntax(level, channels):
    """The level syntax (spec section 4): the context banks of one point's tokens in
    stream order, its position gap (none for level 0, the corners), then a value per
    channel. `codec.encoder.write` writes by it and `codec.decoder.Decoder` reads by it."""
    values = [1 + c for c in range(channels)]
    return np.array(values if level == 0 else [entropy.GAP_BANK] + values, np.int64)


def corners(width, height):
    """The image corners in file order, without repeats: (0,0), (w-1,0), (0,h-1), (w-1,h-1)."""
    out = []
    for p in ((0, 0), (width - 1, 0), (0, height - 1), (width - 1, height - 1)):
        if p not in out:
            out.append(p)
    return out


# ---- file layout --------------------------------------------------------------------

def pack_file(header, stream):
    """Signature, version, header, stream length, header CRC, stream, stream CRC."""
    head = (SIGNATURE + bytes([VERSION]) + header.pack() + pack_varint(len(stream)))
    return b"".join([head, _CRC.pack(crc32(head)), stream, _CRC.pack(crc32(stream))])


@dataclass
class Layout:
    """Where a file's parts are: the header, then ``stream_length`` bytes of stream
    from ``stream_start``, then the stream CRC."""
    header: Header
    stream_start: int
    stream_length: int

    @property
    def end(self):
        return self.stream_start + self.stream_length + _CRC.size

    def stream_crc_ok(self, data):
        stop = self.stream_start + self.stream_length
        (crc,) = _CRC.unpack_from(data, stop)
        return crc == crc32(bytes(data[self.stream_start:stop]))


def check_signature(data):
    """Raise `TriFormatError` unless ``data`` can start a version-4 file."""
    head = bytes(data[:len(SIGNATURE)])
    if head != SIGNATURE[:len(head)]:
        raise TriFormatError("not a .tri file (bad signature)", "signature")
    if len(data) > len(SIGNATURE):
        version = data[len(SIGNATURE)]
        if version == V3_SIGNATURE[len(SIGNATURE)]:
            raise TriFormatError("this is a version-3 .tri file; this decoder reads version "
                                 f"{VERSION} (re-encode it with tri-codec 0.1)", "version")
        if version != VERSION:
            raise TriFormatError(f"unsupported format version {version} (this decoder "
                                 f"reads version {VERSION})", "version")


def scan_layout(data):
    """The header's structure, its CRC and ranges unchecked: ``(header, crc_at,
    stream_length)`` with ``crc_at`` the offset of the header CRC, or None if more bytes
    are needed. Raises `TriFormatError` only where the bytes cannot be parsed on."""
    check_signature(data)
    reader = _Reader(data)
    try:
        reader.take(len(SIGNATURE) + 1)
        header = Header._read(reader)
        stream_length = reader.varint("stream length")
        reader.take(_CRC.size)
    except _Incomplete:
        return None
    return header, reader.pos - _CRC.size, stream_length


def read_layout(data, max_pixels=MAX_PIXELS):
    """Parse the header at the start of ``data``: a `Layout`, or None if more bytes are
    needed. Raises `TriFormatError` for a broken header rule or an image over
    ``max_pixels`` (None: no limit)."""
    scanned = scan_layout(data)
    if scanned is None:
        return None
    header, crc_at, stream_length = scanned
    (crc,) = _CRC.unpack_from(data, crc_at)
    if crc != crc32(bytes(data[:crc_at])):
        raise TriFormatError("header CRC mismatch: the file is corrupt", "header-crc")
    if stream_length > MAX_STREAM:
        raise TriFormatError(f"stream length {stream_length} over {MAX_STREAM}",
                             "header-range")
    header.validate(max_pixels)
    return Layout(header, crc_at + _CRC.size, stream_length)
