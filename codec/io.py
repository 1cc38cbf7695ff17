"""Reading and writing image files; the only module that imports Pillow.

Conversions on reading: bilevel images become 8-bit gray; palette images without
transparency, CMYK and YCbCr become RGB; an alpha channel is dropped when it is fully
opaque and refused otherwise (a mesh of colour cannot carry transparency). ``.npy``
files are read as they are (numpy arrays, e.g. elevation grids).
"""
import io as _io
import os
import sys
import tempfile

import numpy as np
from PIL import Image, UnidentifiedImageError

NPY = ".npy"
_WRITERS = {".png": "PNG", ".tif": "TIFF", ".tiff": "TIFF"}


def read_image(path):
    """Read ``path`` (``-`` for stdin) into an (h, w) or (h, w, 3) array."""
    data = sys.stdin.buffer.read() if path == "-" else None
    if data is None and str(path).lower().endswith(NPY):
        return _read_npy(path)
    source = _io.BytesIO(data) if data is not None else path
    if data is not None and data[:6] == b"\x93NUMPY":
        return _read_npy(source)
    try:
        with Image.open(source) as img:
            img.load()
            return _to_array(img)
    except (UnidentifiedImageError, OSError, Image.DecompressionBombError) as exc:
        raise ValueError(f"cannot read image {path}: {exc}") from None


def _read_npy(source):
    try:
        return np.load(source, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise ValueError(f"cannot read array {source}: {exc}") from None


def _to_array(img):
    mode = img.mode
    if mode == "1":
        img = img.convert("L")
    elif mode == "P":
        img = img.convert("RGBA" if "transparency" in img.info else "RGB")
    elif mode in ("CMYK", "YCbCr", "LAB", "HSV"):
        img = img.convert("RGB")
    if img.mode in ("RGBA", "LA", "PA"):
        arr = np.asarray(img)
        if (arr[..., -1] != 255).any():
            raise ValueError(f"image has transparency ({img.mode}); flatten it onto a "
                             "background first")
        img = img.convert("RGB" if img.mode == "RGBA" else "L")
    arr = np.asarray(img)
    if img.mode in ("I", "I;16", "I;16B", "I;16L"):
        if arr.min() < 0 or arr.max() > 65535:
            raise ValueError("32-bit integer images are not supported; use .npy with int16")
        arr = arr.astype(np.uint16)
    if img.mode not in ("L", "RGB", "I", "I;16", "I;16B", "I;16L", "F"):
        raise ValueError(f"unsupported image mode {img.mode}")
    return np.ascontiguousarray(arr)


def encode_image(array, suffix):
    """Bytes of ``array`` in the format named by ``suffix`` (.png, .tif, .tiff, .npy)."""
    suffix = suffix.lower()
    buf = _io.BytesIO()
    if suffix == NPY:
        np.save(buf, array, allow_pickle=False)
        return buf.getvalue()
    if suffix not in _WRITERS:
        raise ValueError(f"unknown output format {suffix!r}; use .png, .tif or .npy")
    arr = np.asarray(array)
    if (arr.ndim == 2 and arr.dtype == np.uint16) or (
            arr.dtype == np.uint8 and (arr.ndim == 2 or arr.shape[2] == 3)):
        img = Image.fromarray(arr)
    elif arr.ndim == 2 and arr.dtype.kind == "f" and _WRITERS[suffix] == "TIFF":
        img = Image.fromarray(arr.astype(np.float32), mode="F")
    else:
        raise ValueError(f"{arr.dtype} with shape {arr.shape} cannot be written as {suffix}; "
                         "use .npy")
    img.save(buf, format=_WRITERS[suffix])
    return buf.getvalue()


def write_bytes(path, data):
    """Write ``data`` to ``path`` atomically (temporary file, then rename); ``-``: stdout."""
    if path == "-":
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tri-", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_image(path, array, suffix=None):
    """Write ``array`` to ``path`` in the format of its extension (or ``suffix``)."""
    write_bytes(path, encode_image(array, suffix or os.path.splitext(str(path))[1]))
