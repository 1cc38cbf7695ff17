"""Pillow plugin: ``import codec.pillow``, then `PIL.Image.open` and ``im.save`` know .tri.

Laid out as Pillow's own plugins (``QoiImagePlugin``): `_accept` checks the signature,
`TriImageFile._open` reads only the header (size, mode, metadata), and the ``"tri"``
decoder decodes the levels when the pixels are loaded. ``draft`` and ``reduce`` (so also
``thumbnail``) decode only the levels a smaller picture needs. Saving takes the
encoder's options, the fields of `codec.EncodeOptions` (`SAVE_OPTIONS`):
``im.save("x.tri", quality=80)`` (0..100, as other plugins' ``quality``), ``psnr=``,
``max_error=``, ``max_bytes=``...; the ICC profile, EXIF orientation (and a ``georef=``
`codec.metadata.Georef`) are kept as ancillary chunks (`METADATA_OPTIONS`). Any other
option is refused (a `ValueError`), not ignored.

Errors as Pillow's own plugins raise them: `PIL.UnidentifiedImageError` from
``Image.open`` for what is not a readable .tri (a broken header, a layout with no Pillow
mode), `OSError` from ``load`` for broken or cut data.

Modes: ``L``, ``LA``, ``RGB``, ``RGBA`` (8-bit), ``I;16`` (16-bit), ``I`` (written as
16-bit, unsigned or signed, whichever holds the values; int16 files open as ``I``) and
``F`` (float32; float64 files open as ``F``, rounded to float32).
"""
import math

import numpy as np
from PIL import Image, ImageFile, UnidentifiedImageError

from . import metadata
from .decoder import decode
from .encoder import encode
from .format import SIGNATURE, TriFormatError, read_header
from .io import TRI
from .options import EncodeOptions

FORMAT = "TRI"
EXTENSION = TRI
MIME = "image/x-tri"
SAVE_OPTIONS = EncodeOptions.names()
METADATA_OPTIONS = ("icc_profile", "exif", "georef", "chunks")
_FIRST_READ = 64  # bytes read for the header at first, doubled while it is incomplete

# (sample dtype, channels) -> (Pillow mode, raw mode, dtype of the raw samples)
_MODES = {
    ("uint8", 1): ("L", "L", np.uint8),
    ("uint8", 2): ("LA", "LA", np.uint8),
    ("uint8", 3): ("RGB", "RGB", np.uint8),
    ("uint8", 4): ("RGBA", "RGBA", np.uint8),
    ("uint16", 1): ("I;16", "I;16", np.dtype("<u2")),
    ("int16", 1): ("I", "I", np.dtype("<i4")),
    ("float32", 1): ("F", "F", np.dtype("<f4")),
    ("float64", 1): ("F", "F", np.dtype("<f4")),
}


def _accept(prefix):
    return prefix[:len(SIGNATURE)] == SIGNATURE


def _read_header(fp):
    """The header of the file at ``fp``, reading little more than the header's bytes."""
    data = fp.read(_FIRST_READ)
    while True:
        try:
            return read_header(data)
        except TriFormatError as exc:
            more = fp.read(len(data)) if exc.rule is None else b""  # None: cut short
            if not more:
                raise
            data += more


def level_for(header, size):
    """The coarsest level whose points are enough for a picture of ``size`` (w, h).

    A picture ``s`` times smaller on a side shows about ``1/s^2`` of the detail, so it
    needs that share of the points; levels hold cumulative counts, and the first level
    that reaches the share is the answer (the last one for the full size).
    """
    scale = max(size[0] / header.width, size[1] / header.height)
    cumulative = np.cumsum(header.level_points)
    wanted = cumulative[-1] * min(1.0, scale) ** 2
    return int(np.searchsorted(cumulative, wanted))


class TriImageFile(ImageFile.ImageFile):
    format = FORMAT
    format_description = "Triangulated image (.tri)"

    def _open(self):
        try:
            header = _read_header(self.fp)
        except TriFormatError as exc:  # Pillow's word for a file it cannot read
            raise UnidentifiedImageError(f"cannot identify .tri image: {exc}") from exc
        key = (str(header.dtype), header.channels)
        if key not in _MODES:
            raise UnidentifiedImageError(
                f".tri image of {header.channels} {header.dtype} channels has no Pillow "
                "mode; decode it with codec.decode")
        self._mode = _MODES[key][0]
        self._size = (header.width, header.height)
        self.tri_header = header
        meta = metadata.read_metadata(header.chunks)
        if meta.icc_profile is not None:
            self.info["icc_profile"] = meta.icc_profile
        if meta.orientation is not None:
            exif = Image.Exif()
            exif[metadata.EXIF_ORIENTATION] = meta.orientation
            self.info["exif"] = exif.tobytes()
        if meta.georef is not None:
            self.info["georef"] = meta.georef
        self._set_level(len(header.level_points) - 1)

    def _set_level(self, level):
        self.tri_level = level
        self.tile = [ImageFile._Tile("tri", (0, 0) + self.size, 0,
                                     (level, str(self.tri_header.dtype), self.tri_header.channels))]

    def draft(self, mode, size):
        """Decode only the levels a picture of ``size`` needs; the size stays the same.

        The mode cannot change. Returns ``(mode, box)`` as Pillow's ``draft`` does, the
        box being the whole image, or None once the pixels are loaded.
        """
        if not self.tile or size is None:
            return None
        self._set_level(level_for(self.tri_header, size))
        return self.mode, (0, 0) + self.size

    def reduce(self, factor, box=None):
        """`PIL.Image.Image.reduce`, decoding only the levels the smaller picture needs."""
        fx, fy = (factor, factor) if isinstance(factor, int) else factor
        self.draft(None, (math.ceil(self.width / fx), math.ceil(self.height / fy)))
        return super().reduce(factor, box)


class TriDecoder(ImageFile.PyDecoder):
    _pulls_fd = True

    def decode(self, buffer):
        level, dtype, channels = self.args
        try:
            image = decode(self.fd.read(), level=level,
                           strict=not ImageFile.LOAD_TRUNCATED_IMAGES)
        except ValueError as exc:  # TriFormatError among them: Pillow callers catch OSError
            raise OSError(f"broken .tri file: {exc}") from exc
        _, rawmode, raw = _MODES[(dtype, channels)]
        # the array's own buffer, not a bytes copy: Pillow's image is the only other copy
        samples = np.ascontiguousarray(image, raw)
        del image
        self.set_as_raw(memoryview(samples).cast("B"), rawmode)
        return -1, 0


def _array(im):
    """The samples of a Pillow image as the array `codec.encode` takes."""
    if im.mode == "1":
        im = im.convert("L")
    elif im.mode == "P":
        im = im.convert("RGBA" if "transparency" in im.info else "RGB")
    if im.mode not in ("L", "LA", "RGB", "RGBA", "I", "I;16", "I;16L", "I;16B", "F"):
        raise ValueError(f"cannot write mode {im.mode} as .tri; convert it to L, RGB, "
                         "I;16 or F")
    arr = np.asarray(im)
    if im.mode == "I":
        lo, hi = int(arr.min()), int(arr.max())
        for dtype in (np.uint16, np.int16):
            info = np.iinfo(dtype)
            if info.min <= lo and hi <= info.max:
                return arr.astype(dtype)
        raise ValueError(f"mode I values {lo}..{hi} fit neither 16-bit type")
    return arr.astype(np.uint16) if im.mode.startswith("I;16") else arr


def _save(im, fp, filename):
    info = im.encoderinfo
    unknown = sorted(set(info) - set(SAVE_OPTIONS) - set(METADATA_OPTIONS))
    if unknown:  # refused, not ignored: a misspelt quality= would give the default file
        raise ValueError(f"unknown .tri save option(s) {', '.join(unknown)}; the options are "
                         f"{', '.join(SAVE_OPTIONS + METADATA_OPTIONS)}")
    options = EncodeOptions(**{name: info[name] for name in SAVE_OPTIONS
                               if info.get(name) is not None})
    exif = info.get("exif")
    if exif is None:
        exif = im.getexif()
    elif not isinstance(exif, Image.Exif):
        loaded = Image.Exif()
        loaded.load(exif)
        exif = loaded
    chunks = metadata.chunks_for(info.get("icc_profile", im.info.get("icc_profile")),
                                 exif.get(metadata.EXIF_ORIENTATION),
                                 info.get("georef", im.info.get("georef")))
    fp.write(encode(_array(im), options, chunks=chunks + list(info.get("chunks", ()))))


def register():
    """Register the plugin with Pillow (done on import; calling it again is harmless)."""
    Image.register_open(FORMAT, TriImageFile, _accept)
    Image.register_decoder("tri", TriDecoder)
    Image.register_save(FORMAT, _save)
    Image.register_extension(FORMAT, EXTENSION)
    Image.register_mime(FORMAT, MIME)


register()
