"""The .tri codec for numcodecs and zarr: chunks of images or elevation grids as meshes.

`Tri` is a numcodecs codec (``codec_id = "tri"``, registered through numcodecs' entry
point, so ``numcodecs.get_codec({"id": "tri", "max_error": 5})`` finds it); zarr format 2
arrays take it as their compressor. `TriZarr3` wraps it for zarr format 3 arrays, as their
serializer (array -> bytes), in the way zarr wraps numcodecs' own codecs
(``zarr.codecs.numcodecs``)::

    import zarr
    from codec.zarr_codec import TriZarr3
    z = zarr.create_array("dem.zarr", shape=dem.shape, chunks=(256, 256), dtype=dem.dtype,
                          serializer=TriZarr3(max_error=5), compressors=None)
    z[:] = dem

Each chunk is one .tri file. A chunk must be one image: (h, w) or (h, w, channels),
after leading axes of length 1 (chunk those axes by 1) are dropped.
"""
import numpy as np
from numcodecs.abc import Codec
from numcodecs.compat import ensure_bytes, ensure_ndarray_like, ndarray_copy

from .decoder import decode
from .encoder import DEFAULT_EFFORT, encode
from .format import MAX_CHANNELS


class Tri(Codec):
    """numcodecs codec: each chunk encoded by `codec.encode`.

    Parameters
    ----------
    max_error, psnr, rmse : float, optional
        Error targets on every decoded chunk (see `codec.encode`); ``max_error`` bounds
        every sample.
    points, density : int, float, optional
        Point budget of each chunk, or the share of its pixels.
    effort : int
        Vertex relocation passes (0 is fastest).
    metric : str, optional
        Refinement metric.
    """
    codec_id = "tri"

    def __init__(self, max_error=None, psnr=None, rmse=None, points=None, density=None,
                 effort=DEFAULT_EFFORT, metric=None):
        self.max_error = max_error
        self.psnr = psnr
        self.rmse = rmse
        self.points = points
        self.density = density
        self.effort = effort
        self.metric = metric

    def get_config(self):
        config = {"id": self.codec_id}
        config.update((name, value) for name, value in vars(self).items()
                      if value is not None)
        return config

    def encode(self, buf):
        arr = np.asarray(ensure_ndarray_like(buf))
        while arr.ndim > 2 and arr.shape[0] == 1:
            arr = arr[0]
        if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] > MAX_CHANNELS):
            raise ValueError(f"a .tri chunk must be one (h, w) or (h, w, channels <= "
                             f"{MAX_CHANNELS}) image, "
                             f"got shape {np.shape(buf)}: chunk the leading axes by 1")
        return encode(arr, **{name: value for name, value in vars(self).items()
                              if value is not None})

    def decode(self, buf, out=None):
        image = decode(ensure_bytes(buf), strict=True)
        return image if out is None else ndarray_copy(image, out)


try:
    from zarr.codecs.numcodecs import _NumcodecsArrayBytesCodec
    from zarr.registry import register_codec
except ImportError:  # zarr 3 not installed: the numcodecs codec alone
    pass
else:
    class TriZarr3(_NumcodecsArrayBytesCodec, codec_name=Tri.codec_id):
        """`Tri` as a zarr format 3 serializer, named ``numcodecs.tri`` in the metadata."""

    register_codec(TriZarr3.codec_name, TriZarr3)
