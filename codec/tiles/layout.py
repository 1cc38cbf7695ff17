"""Where levels, tiles and their bytes lie in a tile set (`format_spec/tiles.md`)."""
import struct
from dataclasses import dataclass

import numpy as np

from .. import format as fmt
from ..format import TriFormatError

SIGNATURE = b"\x89TTS"
VERSION = 1
MAX_TILE = fmt.MAX_SIDE - 1  # a tile of T + 1 pixels a side is one .tri file
MAX_SIDE = (1 << 32) - 1
MAX_LEVELS = 32
_OFFSET = struct.Struct(">Q")


def level_size(size, level):
    """Samples a side at ``level``: the raster's every ``2**level``-th, and its last."""
    return -(-(size - 1) // (1 << level)) + 1


def level_indices(size, level, start, stop):
    """Raster rows (or columns) of level rows ``start .. stop - 1``."""
    return np.minimum(np.arange(start, stop, dtype=np.int64) << level, size - 1)


def spans(n, tile):
    """``(first, last)`` sample of each tile along a side of ``n`` samples, inclusive:
    tiles ``tile`` samples apart sharing their end samples."""
    count = max(1, -(-(n - 1) // tile))
    return [(k * tile, min((k + 1) * tile, n - 1)) for k in range(count)]


@dataclass(frozen=True)
class Layout:
    """The fixed part of a tile set: raster size, tile step, sample layout, levels."""
    width: int
    height: int
    tile: int
    channels: int
    dtype: np.dtype
    levels: int

    def validate(self):
        if not (2 <= self.width <= MAX_SIDE and 2 <= self.height <= MAX_SIDE):
            raise ValueError(f"a tile set is 2 .. {MAX_SIDE} samples a side, not "
                             f"{self.width}x{self.height}")
        if not 1 <= self.tile <= MAX_TILE:
            raise ValueError(f"tile must be 1 .. {MAX_TILE}, got {self.tile}")
        if not 1 <= self.levels <= MAX_LEVELS:
            raise ValueError(f"levels must be 1 .. {MAX_LEVELS}, got {self.levels}")
        if not 1 <= self.channels <= fmt.MAX_CHANNELS or self.dtype not in fmt.SAMPLE_CODES:
            raise ValueError(f"{self.channels} channels of {self.dtype} cannot be tiled")

    def shape(self, level):
        return level_size(self.height, level), level_size(self.width, level)

    def grid(self, level):
        """Row spans and column spans of the tiles of ``level``."""
        h, w = self.shape(level)
        return spans(h, self.tile), spans(w, self.tile)

    def tiles(self):
        """``(level, row, column)`` of every tile, in index order."""
        out = []
        for level in range(self.levels):
            rows, cols = self.grid(level)
            out += [(level, r, c) for r in range(len(rows)) for c in range(len(cols))]
        return out

    def pack_header(self, offsets):
        """The bytes before the first tile: fields, offset index, header CRC."""
        layout = (self.channels - 1) | fmt.SAMPLE_CODES[np.dtype(self.dtype)] << 2
        body = b"".join([SIGNATURE, bytes([VERSION]), fmt.pack_varint(self.width),
                         fmt.pack_varint(self.height), fmt.pack_varint(self.tile),
                         bytes([layout]), fmt.pack_varint(self.levels)]
                        + [_OFFSET.pack(o) for o in offsets])
        return body + struct.pack(">I", fmt.crc32(body))

    def header_size(self):
        return len(self.pack_header([0] * (len(self.tiles()) + 1)))


def _varint(data, pos, what):
    value, shift = 0, 0
    for i in range(fmt.MAX_VARINT_BYTES):
        if pos + i >= len(data):
            return None, pos
        byte = data[pos + i]
        value |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            if byte == 0 and i > 0:
                raise TriFormatError(f"{what}: varint not minimal", "varint")
            return value, pos + i + 1
    raise TriFormatError(f"{what}: varint longer than 5 bytes", "varint")


def parse_header(data):
    """``(Layout, offsets)`` from a tile set's first bytes, or None if they are too few.

    ``offsets[k]`` is where tile ``k`` (in `Layout.tiles` order) starts and
    ``offsets[-1]`` where the file ends.
    """
    if len(data) < 5:
        return None
    if bytes(data[:4]) != SIGNATURE:
        raise TriFormatError("not a .tri tile set (bad signature)", "signature")
    if data[4] != VERSION:
        raise TriFormatError(f"tile set version {data[4]}; this reader knows {VERSION}",
                             "version")
    pos, fields = 5, []
    for what in ("width", "height", "tile"):
        value, pos = _varint(data, pos, what)
        if value is None:
            return None
        fields.append(value)
    if pos >= len(data):
        return None
    layout_byte = data[pos]
    levels, pos = _varint(data, pos + 1, "levels")
    if levels is None:
        return None
    code = (layout_byte >> 2) & 7
    if layout_byte & 0xE0 or code not in fmt.SAMPLE_TYPES:
        raise TriFormatError(f"layout byte {layout_byte:#04x} out of range", "header-range")
    lay = Layout(fields[0], fields[1], fields[2], (layout_byte & 3) + 1,
                 fmt.SAMPLE_TYPES[code], levels)
    try:
        lay.validate()
    except ValueError as exc:
        raise TriFormatError(str(exc), "header-range") from None
    n = len(lay.tiles()) + 1
    end = pos + 8 * n
    if len(data) < end + 4:
        return None
    offsets = [_OFFSET.unpack_from(data, pos + 8 * k)[0] for k in range(n)]
    if struct.unpack_from(">I", data, end)[0] != fmt.crc32(bytes(data[:end])):
        raise TriFormatError("header CRC mismatch", "header-crc")
    if offsets[0] != end + 4 or any(b <= a for a, b in zip(offsets, offsets[1:])):
        raise TriFormatError("tile offsets must start after the header and increase",
                             "tile-offsets")
    return lay, offsets
