"""Ancillary chunks that carry metadata: ICC profile, EXIF orientation, georeferencing.

The payload layouts are specified in ``format_spec/ancillary-chunks.md``; this module is
that text as code. A chunk is a ``(type, payload)`` pair as `codec.encode` takes them
(``chunks=``) and `codec.read_header` returns them (``Header.chunks``).

Build chunks with `icc_chunk`, `orientation_chunk`, `georef_chunk`, or all of an image's
with `chunks_from_image` (a Pillow image) and `chunks_from_geotiff`; read them back with
`read_metadata` (from a header's chunks) or `metadata_of` (from file bytes). A malformed
chunk of a known type is skipped with a `MetadataWarning`: metadata never costs the
pixels. GeoTIFF reading and writing use tifffile (the ``geo`` extra).
"""
import math
import struct
import warnings
import zlib
from dataclasses import dataclass

import numpy as np

from . import voids
from .format import MAX_PIXELS, read_header

ICC = b"iccp"
ORIENTATION = b"ornt"
GEOREF = b"geor"
EXIF_ORIENTATION = 0x0112  # the EXIF (TIFF) tag number

MAX_ICC = 1 << 24
"""Largest decompressed ICC profile accepted, so a small hostile chunk cannot inflate
into gigabytes (the biggest real profiles are a few megabytes)."""
_ICC_ZLIB = 0
_ICC_HEADER = 128  # an ICC profile starts with a 128-byte header...
_ICC_SIGNATURE = b"acsp"  # ...whose bytes 36-39 are the profile file signature

MODEL_UNKNOWN, MODEL_PROJECTED, MODEL_GEOGRAPHIC, MODEL_GEOCENTRIC = 0, 1, 2, 3
"""Model types, numbered as GeoTIFF's GTModelTypeGeoKey."""
_CRS_NONE, _CRS_EPSG, _CRS_WKT = 0, 1, 2
_AFFINE = struct.Struct(">6d")
_GEO_FIXED = struct.Struct(">6dBB")  # affine, model type, CRS kind

# GeoTIFF tags and keys (GeoTIFF 1.1, OGC 19-008r4)
_TAG_PIXEL_SCALE, _TAG_TIEPOINT, _TAG_TRANSFORMATION, _TAG_GEOKEYS = 33550, 33922, 34264, 34735
_TAG_GDAL_NODATA = 42113  # GDAL's private tag: the nodata value as ASCII text
_KEY_MODEL, _KEY_RASTER, _KEY_GEOGRAPHIC, _KEY_PROJECTED = 1024, 1025, 2048, 3072
_RASTER_PIXEL_IS_AREA, _RASTER_PIXEL_IS_POINT = 1, 2
_USER_DEFINED = 32767


class MetadataWarning(UserWarning):
    """A metadata chunk of a known type was malformed and has been ignored."""


@dataclass(frozen=True)
class Georef:
    """Where the pixels are on the Earth.

    Attributes
    ----------
    transform : tuple of 6 float
        ``(a, b, c, d, e, f)`` in the order of the ``affine`` package and rasterio:
        ``X = a * col + b * row + c``, ``Y = d * col + e * row + f``, where ``(col, row)``
        are pixel-corner coordinates: pixel ``(x, y)`` covers ``[x, x+1) x [y, y+1)`` and
        its centre is ``(x + 0.5, y + 0.5)`` (GeoTIFF's PixelIsArea). A north-up grid of
        ``s``-metre pixels whose top-left corner is at ``(X0, Y0)`` is
        ``(s, 0, X0, 0, -s, Y0)``.
    epsg : int, optional
        EPSG code of the coordinate reference system.
    wkt : str, optional
        The CRS as WKT, for one with no EPSG code (only one of ``epsg`` and ``wkt``).
    model : int
        ``MODEL_PROJECTED``, ``MODEL_GEOGRAPHIC``, ``MODEL_GEOCENTRIC`` or ``MODEL_UNKNOWN``.
    """
    transform: tuple
    epsg: int = None
    wkt: str = None
    model: int = MODEL_UNKNOWN

    def __post_init__(self):
        t = tuple(float(v) for v in self.transform)
        if len(t) != 6 or not all(math.isfinite(v) for v in t):
            raise ValueError(f"transform must be 6 finite numbers, got {self.transform!r}")
        if t[0] * t[4] - t[1] * t[3] == 0:
            raise ValueError(f"transform {t} is singular")
        object.__setattr__(self, "transform", t)
        if self.epsg is not None and self.wkt is not None:
            raise ValueError("give the CRS as an EPSG code or as WKT, not both")
        if self.wkt is not None and (not self.wkt or "\0" in self.wkt):
            raise ValueError("WKT must be a non-empty text with no NUL character")
        if self.epsg is not None and not 1 <= self.epsg < 2 ** 32:
            raise ValueError(f"EPSG code {self.epsg} out of range")
        if self.model not in (MODEL_UNKNOWN, MODEL_PROJECTED, MODEL_GEOGRAPHIC,
                              MODEL_GEOCENTRIC):
            raise ValueError(f"unknown model type {self.model}")

    def pixel_centres(self, xy):
        """CRS coordinates ``(N, 2)`` of the centres of pixels ``xy`` (``(N, 2)`` x, y)."""
        a, b, c, d, e, f = self.transform
        col = np.asarray(xy, np.float64)[:, 0] + 0.5
        row = np.asarray(xy, np.float64)[:, 1] + 0.5
        return np.stack([a * col + b * row + c, d * col + e * row + f], axis=1)


@dataclass(frozen=True)
class Metadata:
    """What the metadata chunks of a file say; None where a file has no such chunk.

    ``nodata`` is the value the file's voids decode to (its ``VOID`` chunk, `codec.voids`;
    NaN for a float grid's), None if it has none."""
    icc_profile: bytes = None
    orientation: int = None
    georef: Georef = None
    nodata: float = None


def icc_chunk(profile):
    """The ``iccp`` chunk of an ICC profile (bytes), deflated."""
    profile = bytes(profile)
    if not _is_icc(profile):
        raise ValueError("not an ICC profile (no 'acsp' signature at byte 36)")
    if len(profile) > MAX_ICC:
        raise ValueError(f"ICC profile of {len(profile)} bytes exceeds {MAX_ICC}")
    return ICC, bytes([_ICC_ZLIB]) + zlib.compress(profile, 9)


def orientation_chunk(orientation):
    """The ``ornt`` chunk: the EXIF Orientation value, 1 (as stored) .. 8."""
    if orientation not in range(1, 9):
        raise ValueError(f"EXIF orientation must be 1..8, got {orientation!r}")
    return ORIENTATION, bytes([orientation])


def georef_chunk(georef):
    """The ``geor`` chunk of a `Georef`."""
    fixed_crs = _CRS_NONE if georef.epsg is None and georef.wkt is None else (
        _CRS_EPSG if georef.epsg is not None else _CRS_WKT)
    payload = _GEO_FIXED.pack(*georef.transform, georef.model, fixed_crs)
    if fixed_crs == _CRS_EPSG:
        payload += struct.pack(">I", georef.epsg)
    elif fixed_crs == _CRS_WKT:
        payload += georef.wkt.encode("utf-8")
    return GEOREF, payload


def chunks_for(icc_profile=None, orientation=None, georef=None):
    """The metadata chunks of whichever of these are given.

    Orientation 1 (the pixels are stored upright) is left out: it is what a file without
    the chunk means.
    """
    chunks = []
    if icc_profile:
        chunks.append(icc_chunk(icc_profile))
    if orientation not in (None, 1):
        chunks.append(orientation_chunk(orientation))
    if georef is not None:
        chunks.append(georef_chunk(georef))
    return chunks


def chunks_from_image(image):
    """Metadata chunks of a Pillow image: its ICC profile and EXIF orientation."""
    return chunks_for(image.info.get("icc_profile"),
                      image.getexif().get(EXIF_ORIENTATION))


def read_metadata(chunks):
    """`Metadata` from a header's chunks; unknown types are ignored."""
    found = {}
    for kind, payload in chunks:
        if bytes(kind) not in _READERS:
            continue
        name, reader = _READERS[bytes(kind)]
        if name in found:
            warnings.warn(f"second {bytes(kind)!r} chunk ignored", MetadataWarning,
                          stacklevel=2)
            continue
        try:
            found[name] = reader(bytes(payload))
        except ValueError as exc:
            warnings.warn(f"{bytes(kind)!r} chunk ignored: {exc}", MetadataWarning,
                          stacklevel=2)
    return Metadata(found.get("icc_profile"), found.get("orientation"), found.get("georef"),
                    found.get("nodata"))


def metadata_of(data, max_pixels=MAX_PIXELS):
    """`Metadata` of .tri file bytes (only the header is read)."""
    return read_metadata(read_header(data, max_pixels=max_pixels).chunks)


def _read_icc_profile(payload):
    if len(payload) < 1 or payload[0] != _ICC_ZLIB:
        raise ValueError("unknown compression method")
    inflater = zlib.decompressobj()
    try:
        profile = inflater.decompress(payload[1:], MAX_ICC + 1)
    except zlib.error as exc:
        raise ValueError(f"corrupt deflate stream ({exc})") from None
    if len(profile) > MAX_ICC:
        raise ValueError(f"profile larger than {MAX_ICC} bytes")
    if not inflater.eof or inflater.unused_data:
        raise ValueError("deflate stream incomplete or followed by extra bytes")
    if not _is_icc(profile):
        raise ValueError("not an ICC profile")
    return profile


def _is_icc(profile):
    return len(profile) >= _ICC_HEADER and profile[36:40] == _ICC_SIGNATURE


def _read_orientation(payload):
    if len(payload) != 1 or payload[0] not in range(1, 9):
        raise ValueError("orientation must be one byte, 1..8")
    return payload[0]


def read_georef(payload):
    """The `Georef` of a ``geor`` payload; `ValueError` if it breaks a rule."""
    if len(payload) < _GEO_FIXED.size:
        raise ValueError("too short")
    *transform, model, crs = _GEO_FIXED.unpack_from(payload)
    rest = payload[_GEO_FIXED.size:]
    epsg = wkt = None
    if crs == _CRS_EPSG:
        if len(rest) != 4:
            raise ValueError("an EPSG code takes 4 bytes")
        (epsg,) = struct.unpack(">I", rest)
    elif crs == _CRS_WKT:
        try:
            wkt = rest.decode("utf-8")
        except UnicodeDecodeError:
            raise ValueError("WKT is not UTF-8") from None
        if not wkt or "\0" in wkt:
            raise ValueError("empty WKT, or WKT with a NUL character")
    elif crs != _CRS_NONE or rest:
        raise ValueError(f"unknown CRS kind {crs} or extra bytes")
    return Georef(tuple(transform), epsg, wkt, model)


def _read_nodata(payload):
    value = voids.value_of(payload)  # the mask is the decoder's to check, [voids]
    if value is None:
        raise ValueError("too short")
    return value


_READERS = {ICC: ("icc_profile", _read_icc_profile),
            ORIENTATION: ("orientation", _read_orientation),
            GEOREF: ("georef", read_georef),
            voids.VOID: ("nodata", _read_nodata)}


def _tifffile():
    try:
        import tifffile
    except ImportError:
        raise ImportError("GeoTIFF support needs tifffile: pip install 'tri-codec[geo]'") \
            from None
    return tifffile


def georef_from_geotiff(path):
    """The `Georef` of a GeoTIFF file (path or file object), or None if it has none.

    The CRS is taken from the EPSG code of the GeoKeys (projected or geographic); a
    user-defined CRS gives ``epsg=None`` (tifffile reads keys, it does not build WKT).
    """
    with _tifffile().TiffFile(path) as tif:
        return _georef_of(tif)


def _georef_of(tif):
    tags = tif.pages.first.geotiff_tags
    if not tags:
        return None
    if "ModelTransformation" in tags:
        m = [float(v) for v in np.ravel(tags["ModelTransformation"])[:8]]
        transform = [m[0], m[1], m[3], m[4], m[5], m[7]]
    elif "ModelTiepoint" in tags and "ModelPixelScale" in tags:
        i, j, _, x0, y0, _ = (float(v) for v in tags["ModelTiepoint"][:6])
        sx, sy = (float(v) for v in tags["ModelPixelScale"][:2])
        transform = [sx, 0.0, x0 - i * sx, 0.0, -sy, y0 + j * sy]
    else:
        return None
    if int(tags.get("GTRasterTypeGeoKey", _RASTER_PIXEL_IS_AREA)) == _RASTER_PIXEL_IS_POINT:
        # the model point of raster (0, 0) is the first pixel's centre: move to its corner
        a, b, c, d, e, f = transform
        transform = [a, b, c - 0.5 * (a + b), d, e, f - 0.5 * (d + e)]
    model = int(tags.get("GTModelTypeGeoKey", MODEL_UNKNOWN))
    key = {MODEL_PROJECTED: "ProjectedCSTypeGeoKey",
           MODEL_GEOGRAPHIC: "GeographicTypeGeoKey"}.get(model)
    epsg = int(tags[key]) if key in tags else None
    if epsg == _USER_DEFINED:
        epsg = None
    return Georef(tuple(transform), epsg, None,
                  model if model in (MODEL_PROJECTED, MODEL_GEOGRAPHIC, MODEL_GEOCENTRIC)
                  else MODEL_UNKNOWN)


def read_geotiff(path):
    """``(array, chunks)`` of a GeoTIFF (path or file object): its first image, its
    ``geor`` chunk (if any) and, if its ``GDAL_NODATA`` value is found in the image, the
    ``VOID`` chunk of those samples (`codec.voids.nodata_chunk`)."""
    with _tifffile().TiffFile(path) as tif:
        array = tif.asarray(key=0)
        georef = _georef_of(tif)
        nodata = _nodata_of(tif)
    chunks = [georef_chunk(georef)] if georef is not None else []
    void = voids.nodata_chunk(array, nodata) if nodata is not None else None
    return array, chunks + ([void] if void is not None else [])


def nodata_of_geotiff(path):
    """The ``GDAL_NODATA`` value of a GeoTIFF (path or file object), or None."""
    with _tifffile().TiffFile(path) as tif:
        return _nodata_of(tif)


def _nodata_of(tif):
    """The ``GDAL_NODATA`` value of the first page, or None (no tag, or not a number)."""
    tag = tif.pages.first.tags.get(_TAG_GDAL_NODATA)
    try:
        return float(str(tag.value).strip("\x00 ")) if tag is not None else None
    except ValueError:
        return None


def nodata_text(value):
    """``GDAL_NODATA`` text as GDAL writes it (``%.18g``, ``nan``): a GDAL-written tag
    comes back as it was."""
    return "nan" if math.isnan(value) else "%.18g" % value


def write_geotiff(path, array, georef=None, nodata=None):
    """Write ``array`` to ``path`` (or a file object) as a GeoTIFF with the transform and
    EPSG CRS of ``georef`` (if given) and the ``GDAL_NODATA`` tag of ``nodata`` (if given).

    Axis-aligned transforms are written as a tie point and pixel scale (what most readers
    expect), others as a ModelTransformation matrix. A WKT-only CRS, or an EPSG code
    past GeoKey's 16 bits, is not written; the transform still is.
    """
    tifffile = _tifffile()
    tags = [] if nodata is None else [(_TAG_GDAL_NODATA, "s", 0, nodata_text(nodata), True)]
    if georef is not None:
        tags += _georef_tags(georef)
    tifffile.imwrite(path, array, extratags=tags)


def _georef_tags(georef):
    a, b, c, d, e, f = georef.transform
    if b == 0 and d == 0 and a > 0 and e < 0:
        tags = [(_TAG_PIXEL_SCALE, "d", 3, (a, -e, 0.0), True),
                (_TAG_TIEPOINT, "d", 6, (0.0, 0.0, 0.0, c, f, 0.0), True)]
    else:
        tags = [(_TAG_TRANSFORMATION, "d", 16,
                 (a, b, 0.0, c, d, e, 0.0, f, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), True)]
    keys = [(_KEY_MODEL, georef.model or _USER_DEFINED),
            (_KEY_RASTER, _RASTER_PIXEL_IS_AREA)]
    if georef.epsg is not None and georef.epsg < _USER_DEFINED and georef.model in (
            MODEL_PROJECTED, MODEL_GEOGRAPHIC):
        keys.append((_KEY_PROJECTED if georef.model == MODEL_PROJECTED else _KEY_GEOGRAPHIC,
                     georef.epsg))
    directory = [1, 1, 0, len(keys)]
    for key, value in keys:
        directory += [key, 0, 1, value]
    return tags + [(_TAG_GEOKEYS, "H", len(directory), tuple(directory), True)]
