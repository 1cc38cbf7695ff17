"""Triangulated-image codec: images and elevation grids as adaptive Delaunay meshes.

``encode(array) -> bytes`` and ``decode(bytes) -> array`` are the whole job; `Decoder`
decodes a stream level by level for progressive display.
"""
from .decoder import (Decoder, TruncatedFileWarning, decode, decode_mesh, read_header,
                      read_info)
from .encoder import DEFAULT_METRIC, encode
from .format import METRICS, TriFormatError

__all__ = ["DEFAULT_METRIC", "METRICS", "Decoder", "TriFormatError", "TruncatedFileWarning",
           "decode", "decode_mesh", "encode", "read_header", "read_info"]
