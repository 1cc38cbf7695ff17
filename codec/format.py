"""The .tri file format, version 5, as code: constants, varints, header, scan order and file layout.

See ``format_spec/tri-format.md`` for the normative text; the order here follows the
order of the bytes in a file. Each check names the spec rule it enforces; section 10's
order of checks is the order of the code.
"""
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

MAX_SIDE = 16384
"""Largest image side: `codec.delaunay`'s int64 incircle determinants are exact up to it
(about 2**60). Defined here, with the other limits: this module imports no other of the
codec's, so reading a header loads no numba."""


class TriFormatError(ValueError):
    """A .tri file is malformed, corrupt, truncated or unsupported.

    ``rule`` names the rule of the spec that the file breaks (``"position"``,
    ``"header-crc"``...), or is None for a decoder limit or a truncation.
    """

    def __init__(self, message, rule=None):
        super().__init__(f"{message} [{rule}]" if rule else message)
        self.rule = rule


SIGNATURE = b"\x89TR"
VERSION = 5
V3_SIGNATURE = b"\x89TRI\r\n\x1a\n"
OLD_VERSIONS = {4: 4, V3_SIGNATURE[len(SIGNATURE)]: 3}
"""Version bytes of earlier versions (version 3's is the fourth byte of its signature),
refused by name."""

MAX_VARINT_BYTES = 5
MAX_LEVELS = 255
MAX_SHIFT = 15
"""Largest ``level_shift + channel_shift``: value units up to 2**15 coded steps."""
MAX_CHUNKS = 64
MAX_CHUNK_BYTES = 1 << 24
"""All chunks together (types, length varints, payloads) at most this many bytes."""
VOID_CHUNK = b"VOID"
"""The one critical chunk type: voids (`format_spec/ancillary-chunks.md` section 4)."""
MAX_STREAM = (1 << 32) - 1
_CRC = struct.Struct(">I")
_FLOATS = struct.Struct(">dd")  # step, offset of float sample types

# Sample types: code -> numpy dtype.
SAMPLE_TYPES = {0: np.dtype(np.uint8), 1: np.dtype(np.uint16), 2: np.dtype(np.int16),
                3: np.dtype(np.float32), 4: np.dtype(np.float64)}
SAMPLE_CODES = {dtype: code for code, dtype in SAMPLE_TYPES.items()}

TRANSFORM_NONE = 0
TRANSFORM_YCOCG_R = 1

# layout byte: channels - 1, sample type, transform, has_chunks, has_params
_CHANNEL_BITS = 0x03
_SAMPLE_SHIFT = 2
_SAMPLE_BITS = 0x07
_TRANSFORM_BIT = 0x20
_CHUNKS_BIT = 0x40
_PARAMS_BIT = 0x80

# level code byte: value shift, corrections flag; bits 5-7 reserved
_SHIFT_BITS = 0x0F
_CORRECTIONS_BIT = 0x10
_LEVEL_RESERVED = 0xE0

METRICS = ("MAE", "AVS", "SVS", "LMAE", "LAVS", "MAEA", "MAES", "AVSS", "SVSAS", "JC",
           "CZD", "SVSAM")
"""Names of the refinement metrics, indexed by the header's ``metric`` byte."""


def metric_id(name):
    """Index of a metric given by name (case-insensitive) or by index."""
    if isinstance(name, (int, np.integer)) and 0 <= name < len(METRICS):
        return int(name)
    key = str(name).upper()
    if key not in METRICS:
        raise ValueError(f"unknown metric {name!r}; choose one of {', '.join(METRICS)}")
    return METRICS.index(key)

MAX_CHANNELS = 4
MAX_PIXELS = 1 << 27
"""Default largest width * height a decoder accepts, so that a tiny hostile file cannot
ask for gigabytes; callers that expect bigger images pass their own limit."""

MAX_CODED = 1 << 31
"""Vertex values in the coded domain must have magnitude below this."""
MAX_INTEGER_SAMPLE = 1 << 62

SCAN_BLOCK = 32  # cells a side of the scan order's blocks
SCAN_SPREAD = 8  # smaller blocks where the grid is under this many blocks a side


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


class NeedBytes(Exception):
    """The bytes end inside the header: wait for more."""


class ByteReader:
    """Reads header fields from a byte prefix; raises `NeedBytes` past its end.

    ``data`` may be a bytearray that its owner extends as bytes arrive."""

    def __init__(self, data):
        self.data, self.pos = data, 0

    def take(self, n):
        if self.pos + n > len(self.data):
            raise NeedBytes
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


def _field(reader, read, *args):
    """Generator: ``read(*args)`` once its bytes have arrived, suspending (a bare
    ``yield``) until then. A field cut short is read again from its start, so each
    byte is parsed once however the file is split (a payload is copied once, whole)."""
    while True:
        mark = reader.pos
        try:
            return read(*args)
        except NeedBytes:
            reader.pos = mark
            yield


# ---- header -------------------------------------------------------------------------

@dataclass
class Header:
    """The header of a file.

    ``level_points`` holds the number of points of each level (the spec's
    ``level_points[k]``); level 0 is the image corners.
    Decoded sample ``= offset + step * coded value`` (rounded and clipped for integer
    sample types), after the inverse colour transform. Points after the corners lie on
    the ``grid``: both coordinates are multiples of it. ``chunks`` are ancillary chunks,
    ``(type, payload)`` pairs. ``metric`` is None when not recorded.

    Per level ``k``: ``level_shifts[k]`` and ``corrections[k]`` (whether level ``k``
    corrects the values of the levels before it); per channel ``c``:
    ``channel_shifts[c]`` and ``channel_levels[c]``, the last level whose values of
    ``c`` are coded. Value units are ``2 ** (level_shifts[k] + channel_shifts[c])``
    coded steps (`units`). Left out, they take the defaults of a file without params.
    """
    width: int
    height: int
    channels: int
    dtype: np.dtype
    transform: int
    metric: int
    step: float
    offset: float
    level_points: list
    grid: int = 1
    chunks: list = field(default_factory=list)
    level_shifts: list = None
    corrections: list = None
    channel_shifts: list = None
    channel_levels: list = None

    def __post_init__(self):
        n = len(self.level_points)
        self.level_points = [int(v) for v in self.level_points]
        self.level_shifts = [0] * n if self.level_shifts is None else \
            [int(v) for v in self.level_shifts]
        self.corrections = [False] * n if self.corrections is None else \
            [bool(v) for v in self.corrections]
        self.channel_shifts = [0] * self.channels if self.channel_shifts is None else \
            [int(v) for v in self.channel_shifts]
        self.channel_levels = [n - 1] * self.channels if self.channel_levels is None else \
            [int(v) for v in self.channel_levels]

    @property
    def levels(self):
        """The old name of `level_points` (`codec.read_header`'s users read it)."""
        return self.level_points

    @property
    def n_points(self):
        return sum(self.level_points)

    @property
    def integer(self):
        return self.dtype.kind != "f"

    @property
    def has_params(self):
        """Whether the header holds params: any of them differs from its default."""
        return (self.metric is not None or self.grid != 1 or self.step != 1
                or self.offset != 0 or any(self.channel_shifts)
                or any(n != len(self.level_points) - 1 for n in self.channel_levels))

    def units(self, level):
        """Value unit of each channel at ``level``, in coded steps (int64)."""
        return np.left_shift(1, self.level_shifts[level] + np.array(self.channel_shifts,
                                                                    np.int64))

    def coded(self, level):
        """Which channels have their values coded at ``level`` (bool array)."""
        return level <= np.array(self.channel_levels)

    def pack(self):
        """The header fields' bytes (section 2), from ``width`` to the chunks."""
        self.validate()
        params = self.has_params
        if params and self.metric is None:
            raise ValueError("a header with params records its metric")
        layout = ((self.channels - 1) | SAMPLE_CODES[np.dtype(self.dtype)] << _SAMPLE_SHIFT
                  | (_TRANSFORM_BIT if self.transform else 0)
                  | (_CHUNKS_BIT if self.chunks else 0) | (_PARAMS_BIT if params else 0))
        out = [pack_varint(self.width), pack_varint(self.height), bytes([layout]),
               pack_varint(len(self.level_points) - 1)]
        for k in range(1, len(self.level_points)):
            code = self.level_shifts[k] | (_CORRECTIONS_BIT if self.corrections[k] else 0)
            out += [pack_varint(self.level_points[k]), bytes([code])]
        if params:
            out += [bytes([self.metric]), pack_varint(self.grid)]
            if self.integer:
                out += [pack_varint(int(self.step)), pack_varint(zigzag(int(self.offset)))]
            else:
                out.append(_FLOATS.pack(self.step, self.offset))
            for c in range(1, self.channels):
                out += [bytes([self.channel_shifts[c]]), pack_varint(self.channel_levels[c])]
        if self.chunks:
            out.append(pack_varint(len(self.chunks)))
            for kind, payload in self.chunks:
                out += [bytes(kind), pack_varint(len(payload)), bytes(payload)]
        return b"".join(out)

    @classmethod
    def _read(cls, reader):
        """Generator: the fields from ``reader`` (positioned after the version), with
        only the checks that parsing needs (section 10, step 2)."""
        width = yield from _field(reader, reader.varint, "width")
        height = yield from _field(reader, reader.varint, "height")
        layout = yield from _field(reader, reader.byte)
        sample = (layout >> _SAMPLE_SHIFT) & _SAMPLE_BITS
        if sample not in SAMPLE_TYPES:
            raise TriFormatError(f"layout byte {layout:#04x}: sample type {sample} unknown",
                                 "header-range")
        dtype, channels = SAMPLE_TYPES[sample], (layout & _CHANNEL_BITS) + 1
        n_levels = yield from _field(reader, reader.varint, "level count")
        if n_levels > MAX_LEVELS:
            raise TriFormatError(f"{n_levels} levels (at most {MAX_LEVELS})", "header-range")
        level_points = [len(corners(max(width, 1), max(height, 1)))]
        codes = [0]
        for _ in range(n_levels):
            level_points.append((yield from _field(reader, reader.varint, "level size")))
            codes.append((yield from _field(reader, reader.byte)))
        header = cls(width, height, channels, dtype, int(bool(layout & _TRANSFORM_BIT)),
                     None, 1.0, 0.0, level_points,
                     level_shifts=[c & ~_CORRECTIONS_BIT for c in codes],
                     corrections=[c & _CORRECTIONS_BIT for c in codes])
        if layout & _PARAMS_BIT:
            yield from header._read_params(reader)
        if layout & _CHUNKS_BIT:
            yield from header._read_chunks(reader)
        return header

    def _read_params(self, reader):
        self.metric = yield from _field(reader, reader.byte)
        self.grid = yield from _field(reader, reader.varint, "grid")
        if self.integer:
            self.step = float((yield from _field(reader, reader.varint, "step")))
            self.offset = float(unzigzag((yield from _field(reader, reader.varint,
                                                             "offset"))))
        else:
            floats = yield from _field(reader, reader.take, _FLOATS.size)
            self.step, self.offset = _FLOATS.unpack(floats)
        for c in range(1, self.channels):
            self.channel_shifts[c] = yield from _field(reader, reader.byte)
            self.channel_levels[c] = yield from _field(reader, reader.varint,
                                                       "channel levels")

    def _read_chunks(self, reader):
        count = yield from _field(reader, reader.varint, "chunk count")
        if not 1 <= count <= MAX_CHUNKS:
            raise TriFormatError(f"{count} chunks (1..{MAX_CHUNKS} with the chunk flag)",
                                 "chunk")
        start = reader.pos
        for _ in range(count):
            kind = yield from _field(reader, reader.take, 4)
            length = yield from _field(reader, reader.varint, "chunk length")
            if reader.pos - start + length > MAX_CHUNK_BYTES:
                raise TriFormatError(f"chunk {kind!r} of {length} bytes brings the chunks "
                                     f"past {MAX_CHUNK_BYTES} bytes", "chunk")
            self.chunks.append((kind, (yield from _field(reader, reader.take, length))))

    def validate(self, max_pixels=None, stream_length=0):
        """Raise `TriFormatError` if the header is impossible or over ``max_pixels``:
        section 10's step 4, in its order."""
        self._check_ranges(stream_length)
        room = min(self.width * self.height,
                   len(corners(self.width, self.height)) + self.grid_width * self.grid_height)
        if self.n_points > room:
            raise TriFormatError(f"{self.n_points} points for only {room} possible positions",
                                 "too-many-points")
        self._check_values()
        self._check_chunks()
        if max_pixels is not None and self.width * self.height > max_pixels:
            raise TriFormatError(f"image of {self.width * self.height} pixels exceeds the "
                                 f"decoder's limit of {max_pixels} (pass max_pixels to raise "
                                 "it)")

    def _check_ranges(self, stream_length):
        def fail(message):
            raise TriFormatError(message, "header-range")
        w, h, n_levels = self.width, self.height, len(self.level_points) - 1
        if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
            fail(f"image size {w}x{h} outside 1..{MAX_SIDE}")
        if not 1 <= self.channels <= MAX_CHANNELS:
            fail(f"channel count {self.channels} outside 1..{MAX_CHANNELS}")
        if self.transform == TRANSFORM_YCOCG_R and (self.channels != 3 or not self.integer):
            fail("YCoCg-R needs 3 integer channels")
        if n_levels > MAX_LEVELS:
            fail(f"{n_levels} levels (at most {MAX_LEVELS})")
        if self.level_points[0] != len(corners(w, h)) or any(n < 1 for n in self.level_points):
            fail("empty level in the level table")
        if any(s & ~_SHIFT_BITS for s in self.level_shifts) or self.level_shifts[0] \
                or self.corrections[0]:
            fail("a level code with a reserved bit set")
        if self.metric is not None and not 0 <= self.metric < len(METRICS):
            fail(f"unknown metric {self.metric}")
        if not 1 <= self.grid <= MAX_SIDE:
            fail(f"position grid {self.grid} outside 1..{MAX_SIDE}")
        if self.integer and not (float(self.step).is_integer()
                                 and float(self.offset).is_integer() and self.step >= 1):
            fail(f"integer samples need an integer step >= 1 and offset, not {self.step}, "
                 f"{self.offset}")
        if self.channel_shifts[0] or self.channel_levels[0] != n_levels or not all(
                0 <= n <= n_levels for n in self.channel_levels):
            fail(f"channel levels {self.channel_levels[1:]} outside 0..{n_levels}")
        if max(self.level_shifts) + max(self.channel_shifts) > MAX_SHIFT or \
                min(self.channel_shifts) < 0:
            fail(f"value shifts {self.level_shifts[1:]} + {self.channel_shifts[1:]} "
                 f"outside 0..{MAX_SHIFT}")
        if stream_length > MAX_STREAM:
            fail(f"stream length {stream_length} over {MAX_STREAM}")

    def _check_values(self):
        if self.integer:
            if abs(int(self.offset)) + int(self.step) * MAX_CODED > MAX_INTEGER_SAMPLE:
                raise TriFormatError(f"value step {self.step:g} and offset {self.offset:g} "
                                     "overflow 63 bits", "value-overflow")
        elif not (np.isfinite(self.step) and self.step > 0 and np.isfinite(self.offset)
                  and abs(self.offset) + self.step * MAX_CODED
                  <= float(np.finfo(self.dtype).max)):
            raise TriFormatError(f"value step {self.step:g} and offset {self.offset:g} "
                                 f"overflow {self.dtype}", "value-overflow")

    def _check_chunks(self):
        total = sum(4 + len(pack_varint(len(p))) + len(p) for _, p in self.chunks)
        if len(self.chunks) > MAX_CHUNKS or total > MAX_CHUNK_BYTES:
            raise TriFormatError(f"{len(self.chunks)} chunks of {total} bytes (at most "
                                 f"{MAX_CHUNKS}, {MAX_CHUNK_BYTES} bytes)", "chunk")
        for kind, _ in self.chunks:
            kind = bytes(kind)
            if len(kind) != 4 or not (kind.isalpha() and kind.isascii()):
                raise TriFormatError(f"chunk type {kind!r} is not four letters", "chunk")
            if kind[:1].isupper() and kind != VOID_CHUNK:
                raise TriFormatError(f"unknown critical chunk {kind!r}", "chunk")

    @property
    def grid_width(self):
        """Grid columns: ``ceil(width / grid)``."""
        return (self.width - 1) // self.grid + 1

    @property
    def grid_height(self):
        return (self.height - 1) // self.grid + 1

    def grid_position(self, cells):
        """``(x, y)`` pixels of grid cells ``(gx, gy)``."""
        return np.asarray(cells, np.int64) * self.grid


class Scan:
    """The scan order of section 3 over a grid of ``wg x hg`` cells: the rank of each
    cell and the cell of each rank. Blocks of `SCAN_BLOCK` cells a side (smaller on
    small grids) are visited in bit-reversed Morton order, cells in raster order inside
    a block; memory follows the blocks, not the cells."""

    def __init__(self, wg, hg):
        side = self.block = SCAN_BLOCK
        while side > 1 and SCAN_SPREAD * side > max(wg, hg):
            side //= 2
        self.block = side
        self.columns = -(-wg // side)
        rows = -(-hg // side)
        bits = max(self.columns, rows).bit_length() - 1
        bits += (1 << bits) < max(self.columns, rows)
        # int32: a 16384 x 16384 grid has 2^18 blocks and 2^28 cells
        by, bx = np.divmod(np.arange(self.columns * rows, dtype=np.int32), self.columns)
        key = np.zeros_like(bx)
        for j in range(bits):  # Morton bit 2j (bx's bit j) goes to key bit 2 bits - 1 - 2j
            key |= ((bx >> j) & 1) << (2 * bits - 1 - 2 * j)
            key |= ((by >> j) & 1) << (2 * bits - 2 - 2 * j)
        order = np.argsort(key, kind="stable").astype(np.int32)  # blocks in visit order
        del key
        self.x0, self.y0 = bx[order] * side, by[order] * side
        del bx, by
        self.widths = np.minimum(side, wg - self.x0)
        sizes = self.widths * np.minimum(side, hg - self.y0)
        self.starts = np.zeros(len(order), np.int32)
        np.cumsum(sizes[:-1], out=self.starts[1:])
        self.visit = np.empty_like(order)  # block number -> its place in the visit order
        self.visit[order] = np.arange(len(order), dtype=np.int32)

    def cells(self, ranks):
        """``(gx, gy)`` of each rank (ranks below the cell count), shape (n, 2)."""
        ranks = np.asarray(ranks, np.int64)
        at = np.searchsorted(self.starts, ranks, side="right") - 1
        dy, dx = np.divmod(ranks - self.starts[at], self.widths[at])
        return np.stack([self.x0[at] + dx, self.y0[at] + dy], axis=1).astype(np.int64)

    def ranks(self, cells):
        """The rank of each cell ``(gx, gy)``, shape (n, 2)."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        gx, gy = cells[:, 0], cells[:, 1]
        at = self.visit[(gy // self.block) * self.columns + gx // self.block]
        return (self.starts[at] + (gy - self.y0[at]) * self.widths[at] + gx
                - self.x0[at]).astype(np.int64)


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
class FileLayout:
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


def _structure(reader):
    """Generator: section 10's steps 1-2, the signature to the header CRC, as the bytes
    arrive: ``(header, crc_at, stream_length, crc)``, the CRC and ranges unchecked."""
    for expected in SIGNATURE:
        if (yield from _field(reader, reader.byte)) != expected:
            raise TriFormatError("not a .tri file (bad signature)", "signature")
    version = yield from _field(reader, reader.byte)
    if version in OLD_VERSIONS:
        raise TriFormatError(f"this is a version-{OLD_VERSIONS[version]} .tri file; this "
                             f"decoder reads version {VERSION} (re-encode it)", "version")
    if version != VERSION:
        raise TriFormatError(f"unsupported format version {version} (this decoder reads "
                             f"version {VERSION})", "version")
    header = yield from Header._read(reader)
    stream_length = yield from _field(reader, reader.varint, "stream length")
    crc_at = reader.pos
    (crc,) = _CRC.unpack((yield from _field(reader, reader.take, _CRC.size)))
    return header, crc_at, stream_length, crc


class HeaderReader:
    """Parses the header at the start of ``data``, a bytearray its owner extends as
    bytes arrive: `resume` goes on from where the bytes ran out, so each byte is parsed
    once however the file is split."""

    def __init__(self, data, max_pixels=MAX_PIXELS):
        self.data, self.max_pixels = data, max_pixels
        self._steps = self._parse(ByteReader(data))
        self.layout = None

    def resume(self):
        """The `FileLayout` once the header has arrived and passed every check, else None.
        Raises `TriFormatError` for a broken header rule or an image over
        ``max_pixels`` (None: no limit)."""
        if self.layout is None:
            try:
                next(self._steps)
            except StopIteration as done:
                self.layout = done.value
        return self.layout

    def _parse(self, reader):
        header, crc_at, stream_length, crc = yield from _structure(reader)
        if crc != crc32(bytes(self.data[:crc_at])):
            raise TriFormatError("header CRC mismatch: the file is corrupt", "header-crc")
        header.validate(self.max_pixels, stream_length)
        return FileLayout(header, crc_at + _CRC.size, stream_length)


def scan_layout(data):
    """The header's structure, its CRC and ranges unchecked: ``(header, crc_at,
    stream_length)`` with ``crc_at`` the offset of the header CRC, or None if more bytes
    are needed. Raises `TriFormatError` only where the bytes cannot be parsed on."""
    steps = _structure(ByteReader(data))
    try:
        next(steps)
    except StopIteration as done:
        return done.value[:3]
    return None


def read_layout(data, max_pixels=MAX_PIXELS):
    """Parse the header at the start of ``data``: a `FileLayout`, or None if more bytes are
    needed. Raises `TriFormatError` for a broken header rule or an image over
    ``max_pixels`` (None: no limit)."""
    return HeaderReader(data, max_pixels).resume()


def read_header(data: bytes | bytearray | memoryview, *,
                max_pixels: int | None = MAX_PIXELS) -> Header:
    """The `Header` of a file, from its first bytes only (nothing decoded).

    Raises `TriFormatError` if ``data`` ends inside the header or breaks a header rule.
    """
    layout = read_layout(bytes(data), max_pixels)
    if layout is None:
        raise TriFormatError("file ends inside its header")
    return layout.header
