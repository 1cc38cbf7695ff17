"""Triangulated-image codec: images and elevation grids as adaptive Delaunay meshes.

``encode(array) -> bytes`` and ``decode(bytes) -> array`` are the whole job; `Decoder`
decodes a stream level by level for progressive display; `EncodeOptions` holds the
encoder's options as one object, `TileOptions` a tile set's (`codec.tiles`).

The names are imported when first used (PEP 562), so that ``import codec`` and the
command line's ``--help`` do not load numba.
"""
from typing import TYPE_CHECKING

from ._lazy import lazy_names
from .options import EncodeOptions, TileOptions

if TYPE_CHECKING:
    from .decoder import Decoder, TruncatedFileWarning, decode, decode_mesh, read_info
    from .encoder import DEFAULT_METRIC, encode
    from .format import METRICS, TriFormatError, read_header

_HOMES = {
    "Decoder": "decoder", "TruncatedFileWarning": "decoder", "decode": "decoder",
    "decode_mesh": "decoder", "read_header": "format", "read_info": "decoder",
    "DEFAULT_METRIC": "encoder", "encode": "encoder",
    "METRICS": "format", "TriFormatError": "format",
}

__all__ = ["DEFAULT_METRIC", "METRICS", "Decoder", "EncodeOptions", "TileOptions",
           "TriFormatError", "TruncatedFileWarning", "decode", "decode_mesh", "encode",
           "read_header", "read_info"]


__getattr__ = lazy_names(__name__, _HOMES)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
