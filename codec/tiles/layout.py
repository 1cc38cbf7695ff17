"""Where levels, tiles and their bytes lie in a tile set (`format_spec/tiles.md`)."""
import dataclasses
import struct
import warnings
from dataclasses import dataclass

import numpy as np

from .. import format as fmt
from .. import metadata
from ..format import TriFormatError

SIGNATURE = b"\x89TTS"
VERSION = 1
MAX_TILE = fmt.MAX_SIDE - 1  # a tile of T + 1 pixels a side is one .tri file
MAX_SIDE = (1 << 32) - 1
MAX_LEVELS = 32
MAX_TILES = 1 << 24  # an index of 128 MiB
MAX_GEOREF = 1 << 24  # as a core file's chunks
_GEOREF_BIT = 0x20  # layout byte: a georeferencing field follows `levels`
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
    """The fixed part of a tile set: raster size, tile step, sample layout, pyramid
    levels (``levels``: the tile-set spec's field, not a .tri file's levels of points),
    and where the raster is (a `codec.metadata.Georef` of its level 0, or None)."""
    width: int
    height: int
    tile: int
    channels: int
    dtype: np.dtype
    levels: int
    georef: metadata.Georef = None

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
        if self.count() > MAX_TILES:
            raise ValueError(f"{self.count()} tiles: more than {MAX_TILES}; use larger tiles")

    def count(self):
        """Tiles in all levels (computed, not listed: a hostile header may ask for 2^60)."""
        total = 0
        for level in range(self.levels):
            h, w = self.shape(level)
            total += max(1, -(-(h - 1) // self.tile)) * max(1, -(-(w - 1) // self.tile))
        return total

    def shape(self, level):
        return level_size(self.height, level), level_size(self.width, level)

    def grid(self, level):
        """Row spans and column spans of the tiles of ``level``."""
        h, w = self.shape(level)
        return spans(h, self.tile), spans(w, self.tile)

    def index(self, level, row, col):
        """Tile number of ``(level, row, col)`` in the index, or None if there is none."""
        if not 0 <= level < self.levels:
            return None
        rows, cols = self.grid(level)
        if not (0 <= row < len(rows) and 0 <= col < len(cols)):
            return None
        before = sum(len(r) * len(c) for r, c in map(self.grid, range(level)))
        return before + row * len(cols) + col

    def pack_header(self, offsets):
        """The bytes before the first tile: fields, offset index, header CRC."""
        layout = (self.channels - 1) | fmt.SAMPLE_CODES[np.dtype(self.dtype)] << 2
        georef = b""
        if self.georef is not None:
            layout |= _GEOREF_BIT
            payload = metadata.georef_chunk(self.georef)[1]
            georef = fmt.pack_varint(len(payload)) + payload
        body = b"".join([SIGNATURE, bytes([VERSION]), fmt.pack_varint(self.width),
                         fmt.pack_varint(self.height), fmt.pack_varint(self.tile),
                         bytes([layout]), fmt.pack_varint(self.levels), georef]
                        + [_OFFSET.pack(o) for o in offsets])
        return body + struct.pack(">I", fmt.crc32(body))

    def header_size(self):
        return len(self.pack_header([0] * (self.count() + 1)))


def parse_header(data):
    """``(Layout, offsets)`` from a tile set's first bytes, or None if they are too few.

    ``offsets[k]`` is where tile ``k`` (`Layout.index`) starts and
    ``offsets[-1]`` where the file ends.
    """
    if len(data) < 5:
        return None
    if bytes(data[:4]) != SIGNATURE:
        raise TriFormatError("not a .tri tile set (bad signature)", "signature")
    if data[4] != VERSION:
        raise TriFormatError(f"tile set version {data[4]}; this reader knows {VERSION}",
                             "version")
    # the core header's reader: the same varints, and `NeedBytes` past the bytes given
    reader = fmt.ByteReader(data)
    reader.pos = 5
    try:
        width, height, tile = (reader.varint(name) for name in ("width", "height", "tile"))
        layout_byte = reader.byte()
        levels = reader.varint("levels")
        code = (layout_byte >> 2) & 7
        if layout_byte & 0xC0 or code not in fmt.SAMPLE_TYPES:
            raise TriFormatError(f"layout byte {layout_byte:#04x} out of range",
                                 "header-range")
        georef = None
        if layout_byte & _GEOREF_BIT:
            length = reader.varint("georef length")
            if length > MAX_GEOREF:
                raise TriFormatError(f"georeferencing of {length} bytes (at most "
                                     f"{MAX_GEOREF})", "header-range")
            georef = reader.take(length)
        lay = Layout(width, height, tile, (layout_byte & 3) + 1, fmt.SAMPLE_TYPES[code],
                     levels)
        try:
            lay.validate()
        except ValueError as exc:
            raise TriFormatError(str(exc), "header-range") from None
        offsets = [_OFFSET.unpack(reader.take(8))[0] for _ in range(lay.count() + 1)]
        end = reader.pos
        crc = struct.unpack(">I", reader.take(4))[0]
    except fmt.NeedBytes:
        return None
    if crc != fmt.crc32(bytes(data[:end])):
        raise TriFormatError("header CRC mismatch", "header-crc")
    if offsets[0] != end + 4 or any(b <= a for a, b in zip(offsets, offsets[1:])):
        raise TriFormatError("tile offsets must start after the header and increase",
                             "tile-offsets")
    if georef is not None:
        try:
            lay = dataclasses.replace(lay, georef=metadata.read_georef(georef))
        except ValueError as exc:  # as the core's geor chunk: ignored, the samples read on
            warnings.warn(f"tile set georeferencing ignored: {exc}", metadata.MetadataWarning,
                          stacklevel=2)
    return lay, offsets
