"""The image in the coded value domain as the kernels read it.

Refinement and relocation take the image their caller has put in the coded value domain
(integers for 8 and 16-bit data, ``(v - offset) / step`` for float grids, `codec.quantize`)
and read it through `image3`: one validated, C-contiguous (h, w, channels) array.
"""
import numpy as np

# Integer-valued images are scanned in the smallest of these types that holds them: the
# scans then read up to 8x less memory than float64, which is what big images wait on.
_COMPACT_TYPES = (np.uint8, np.int16, np.int32)


def image3(image):
    """The image as a C-contiguous (h, w, channels) array the kernels read, validated:
    integral values in the smallest of `_COMPACT_TYPES` that holds them, else float64.

    Raises
    ------
    ValueError
        For a shape other than (h, w) or (h, w, channels), an empty image, NaN or
        infinite values, values beyond +-2**31 or an unsupported dtype.
    """
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] < 1 or arr.size == 0:
        raise ValueError(f"expected an (h, w) or (h, w, channels) image, got shape {arr.shape}")
    if np.issubdtype(arr.dtype, np.integer):
        lo, hi, integral = int(arr.min()), int(arr.max()), True
    elif np.issubdtype(arr.dtype, np.floating):
        arr = np.ascontiguousarray(arr, dtype=np.float64)
        if not np.isfinite(arr).all():
            raise ValueError("image has NaN or infinite values")
        lo, hi, integral = float(arr.min()), float(arr.max()), bool((np.floor(arr) == arr).all())
    else:
        raise ValueError(f"unsupported image dtype {arr.dtype}")
    if max(-lo, hi) >= 2 ** 31:
        raise ValueError("image values must lie within +-2**31 in the coded domain")
    if integral:  # int32 holds every value the check above lets through
        for t in _COMPACT_TYPES:
            if np.iinfo(t).min <= lo and hi <= np.iinfo(t).max:
                return np.ascontiguousarray(arr, dtype=t)
    return arr
