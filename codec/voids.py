"""Voids: samples that hold no data (NaN in a float grid, a GeoTIFF's nodata value).

A file carries them in its ``VOID`` chunk (``format_spec/ancillary-chunks.md`` section 4):
the value void samples decode to and the void mask, its rows each XORed with the row
above and coded as run lengths with the core's range coder. The chunk is critical: a
decoder that does not know it refuses the file instead of showing the fill as data.

Encoder side: `prepare` finds the voids (NaN, or the mask of a ``VOID`` chunk passed in,
from `nodata_chunk` or `codec.metadata.read_geotiff`), fills them with a smooth surface
(`fill`: the mesh then spends few points there) and gives the chunk;
`valid_targets` restates an RMSE or PSNR target so that it holds over the valid samples
alone; `unmask` lets the encoder compare a decoded file with what it coded.
Decoder side: `read` parses the chunk of a header and `apply` puts the void value back.
"""
import math
import struct
from dataclasses import dataclass

import numpy as np

from . import format as fmt
from .format import TriFormatError

VOID = fmt.VOID_CHUNK
RULE = "voids"
_VALUE = struct.Struct(">d")
_QUIET_NAN = 0x7FF8000000000000  # the one NaN a chunk may hold
_ZEROS_BANK, _ONES_BANK = 1, 2  # the runs of 0s and of 1s: their own models each
_PAIR = np.array([_ZEROS_BANK, _ONES_BANK], np.int64)
_BANKS = 2  # `entropy` models of 2 channels: banks 1 and 2 exist (bank 0, unused, is gaps')
BATCH = 1 << 16  # pairs decoded (and painted) at a time: memory follows the mask
SWEEPS = 12  # Jacobi sweeps a level of `fill` (coarse to fine)


@dataclass(frozen=True)
class Voids:
    """Where a picture has no data and what its void samples hold.

    ``mask`` is (h, w) (a void pixel is void in every channel) or (h, w, channels);
    ``value`` a float (NaN for a float grid's voids).
    """
    mask: np.ndarray
    value: float


# ---- the chunk ------------------------------------------------------------------------

def void_chunk(mask, value, dtype):
    """The ``VOID`` chunk of a (h, w) or (h, w, channels) bool ``mask`` (one plane when
    every channel of each pixel agrees) whose samples decode to ``value``."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        raise ValueError("a VOID chunk needs at least one void sample")
    _check_value(value, np.dtype(dtype))
    if mask.ndim == 3 and (mask == mask[:, :, :1]).all():
        mask = mask[:, :, 0]
    planes = mask[None] if mask.ndim == 2 else np.moveaxis(mask, 2, 0)
    bits = planes.reshape(-1, mask.shape[1])
    coded = bits.copy()
    coded[1:] ^= bits[:-1]  # each row XOR the row above: a void's edges cost only where they move
    zeros, ones = _runs(coded.ravel())
    tokens = np.stack([zeros - (np.arange(len(zeros)) > 0), ones - 1], axis=1).ravel()
    from . import entropy  # numba: imported by the mask's coding alone, not by reading chunks
    stream = entropy.encode_stream(np.tile(_PAIR, len(zeros)), tokens, _BANKS)
    payload = b"".join([_pack_value(value), bytes([len(planes)]),
                        fmt.pack_varint(len(zeros)), stream])
    if len(payload) > fmt.MAX_CHUNK_BYTES:
        raise ValueError(f"the void mask takes {len(payload)} bytes coded, more than a "
                         f"header's chunks hold ({fmt.MAX_CHUNK_BYTES}): too many scattered "
                         "voids")
    return VOID, payload


def _runs(flat):
    """Lengths of the runs of 0s and of the 1s after each (the first 0-run may be empty;
    the 0s after the last 1 are left out)."""
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [flat.size]])
    ones = flat[starts]
    one_starts, one_ends = starts[ones], ends[ones]
    zeros = one_starts - np.concatenate([[0], one_ends[:-1]])
    return zeros.astype(np.int64), (one_ends - one_starts).astype(np.int64)


def _pack_value(value):
    if math.isnan(value):
        return _QUIET_NAN.to_bytes(8, "big")
    return _VALUE.pack(value)


def _check_value(value, dtype):
    """A void value the sample type holds exactly (NaN only for float types)."""
    value = float(value)
    if dtype.kind == "f":
        with np.errstate(over="ignore"):  # a value past the type's range rounds to inf: refused
            exact = math.isnan(value) or float(dtype.type(value)) == value
        if not exact:
            raise ValueError(f"void value {value!r} is not a {dtype} number")
    elif not (value.is_integer() and np.iinfo(dtype).min <= value <= np.iinfo(dtype).max):
        raise ValueError(f"void value {value!r} is not a {dtype} integer")
    return value


def value_of(payload):
    """The void value a ``VOID`` payload states (its mask not decoded), or None if it
    is too short to hold one."""
    return _VALUE.unpack_from(payload)[0] if len(payload) >= _VALUE.size else None


def read(header):
    """The `Voids` of a `codec.format.Header`, or None without a ``VOID`` chunk.

    Raises `TriFormatError` [voids] for a malformed chunk, or a second one.
    """
    found = [payload for kind, payload in header.chunks if bytes(kind) == VOID]
    if not found:
        return None
    if len(found) > 1:
        raise TriFormatError("more than one VOID chunk", RULE)
    return _parse(bytes(found[0]), header.width, header.height, header.channels,
                  header.dtype)


def _parse(payload, width, height, channels, dtype):
    reader = fmt.ByteReader(payload)
    try:
        (value,) = _VALUE.unpack(reader.take(_VALUE.size))
        planes = reader.byte()
        pairs = reader.varint("VOID pair count")
    except (fmt.NeedBytes, TriFormatError):
        raise TriFormatError("VOID chunk too short, or its pair count a bad varint",
                             RULE) from None
    if math.isnan(value) and payload[:8] != _QUIET_NAN.to_bytes(8, "big"):
        raise TriFormatError("VOID value is a NaN other than 0x7FF8000000000000", RULE)
    try:
        _check_value(value, np.dtype(dtype))
    except ValueError as exc:
        raise TriFormatError(str(exc), RULE) from None
    if planes not in (1, channels):
        raise TriFormatError(f"VOID chunk of {planes} planes for {channels} channels", RULE)
    total = planes * width * height
    if not 1 <= pairs <= (total + 1) // 2:
        raise TriFormatError(f"{pairs} VOID runs of 1s in {total} samples", RULE)
    stream = payload[reader.pos:]
    coded = np.zeros(total, bool)
    from . import entropy  # numba: as in void_chunk
    decoder = entropy.StreamDecoder(_BANKS)
    at, done = 0, 0
    while done < pairs:
        tokens, status = decoder.records(stream, True, min(BATCH, pairs - done), _PAIR)
        if status != entropy.DONE:
            raise TriFormatError("VOID runs cut short or too long to code", RULE)
        zeros = tokens[:, 0] + (np.arange(done, done + len(tokens)) > 0)
        ones = tokens[:, 1] + 1
        runs = np.stack([zeros, ones], axis=1).ravel()
        end = at + int(runs.sum())
        if end > total:
            raise TriFormatError(f"VOID runs cover more than the {total} samples", RULE)
        coded[at:end] = np.repeat(np.tile([False, True], len(tokens)), runs)
        at = end
        done += len(tokens)
    if not len(stream) <= decoder.bytes_read <= len(stream) + entropy.READ_AHEAD:
        raise TriFormatError(f"VOID runs take {decoder.bytes_read} bytes of a stream of "
                             f"{len(stream)}", RULE)
    mask = coded.reshape(planes * height, width)
    for row in range(1, len(mask)):  # in place: no second bitmap the size of the image
        mask[row] ^= mask[row - 1]
    mask = mask.reshape(planes, height, width)
    return Voids(mask[0] if planes == 1 else np.moveaxis(mask, 0, 2), value)


# ---- decoder side -------------------------------------------------------------------

def apply(voids, picture):
    """``picture`` with its void samples set to the void value (NaN as the sample
    type's quiet NaN). A picture drawn at another size than the coded one takes the
    mask of the coded pixel holding each pixel's centre."""
    if voids is None:
        return picture
    mask = voids.mask
    h, w = picture.shape[:2]
    if (h, w) != mask.shape[:2]:
        rows = (2 * np.arange(h) + 1) * mask.shape[0] // (2 * h)
        cols = (2 * np.arange(w) + 1) * mask.shape[1] // (2 * w)
        mask = mask[np.ix_(rows, cols)]
    picture[mask] = voids.value
    return picture


# ---- encoder side -------------------------------------------------------------------

def mask_of(array, nodata=None):
    """The voids of ``array``: its NaN samples and those equal to ``nodata``; none for a
    ``nodata`` that is no value of the array's type (as GDAL reads it)."""
    arr = np.asarray(array)
    mask = np.isnan(arr) if arr.dtype.kind == "f" else np.zeros(arr.shape, bool)
    try:
        value = _check_value(nodata, arr.dtype) if nodata is not None else math.nan
    except (ValueError, TypeError):
        return mask
    return mask if math.isnan(value) else mask | (arr == arr.dtype.type(value))


def nodata_chunk(array, nodata):
    """The ``VOID`` chunk of the samples of ``array`` equal to ``nodata`` (NaN: the NaN
    samples), or None if there are none or ``nodata`` is no value of the array's type
    (as GDAL, which then finds no void)."""
    arr = np.asarray(array)
    mask = mask_of(arr, nodata)
    return void_chunk(mask, float(nodata), arr.dtype) if mask.any() else None


def prepare(image, chunks):
    """``(filled, chunks, voids)``: the image with its voids filled (`fill`), the chunks
    with the ``VOID`` chunk of the voids, and the `Voids` (None if the image has none:
    then ``image`` and ``chunks`` come back as given).

    The voids are the NaN samples of a float image and the mask of a ``VOID`` chunk in
    ``chunks``, whose value they decode to (NaN without one).
    """
    arr = np.asarray(image)
    chunks = list(chunks)
    given = [payload for kind, payload in chunks if bytes(kind) == VOID]
    if len(given) > 1:
        raise ValueError("more than one VOID chunk given")
    if arr.ndim not in (2, 3) or arr.dtype not in fmt.SAMPLE_CODES or (
            not given and arr.dtype.kind != "f"):
        return image, chunks, None  # no voids, or not an image (the encoder says so)
    channels = 1 if arr.ndim == 2 else arr.shape[2]
    mask = np.isnan(arr) if arr.dtype.kind == "f" else np.zeros(arr.shape, bool)
    value = math.nan
    if given:
        try:
            voids = _parse(bytes(given[0]), arr.shape[1], arr.shape[0], channels, arr.dtype)
        except TriFormatError as exc:
            raise ValueError(f"the VOID chunk given does not fit the image: {exc}") from None
        mask |= voids.mask if voids.mask.ndim == arr.ndim else voids.mask[:, :, None]
        value = voids.value
    if not mask.any():
        return image, chunks, None
    chunk = void_chunk(mask, value, arr.dtype)
    chunks = [c for c in chunks if bytes(c[0]) != VOID] + [chunk]
    voids = Voids(mask, value)
    return fill(arr, mask), chunks, voids


def valid_targets(voids, rmse, psnr):
    """``(rmse, psnr)`` to ask of the filled image so that the valid samples alone meet
    ``rmse`` and ``psnr``: the squared error of the voids can only add to theirs, so the
    whole is held to the valid samples' share of the budget (PSNR's peak is that of the
    valid samples: the fill stays within their range)."""
    if voids is None:
        return rmse, psnr
    share = 1.0 - float(np.mean(voids.mask))
    if share == 0:
        return rmse, psnr
    return (None if rmse is None else rmse * math.sqrt(share),
            None if psnr is None else psnr - 10.0 * math.log10(share))


def unmask(decoded, filled, voids):
    """``decoded`` with the void samples of ``filled``: what the encoder coded, so that
    its checks measure the valid samples only."""
    if voids is None:
        return decoded
    out = np.array(decoded)
    out[voids.mask] = np.asarray(filled)[voids.mask]
    return out


def fill(image, mask):
    """``image`` with the samples under ``mask`` replaced by the harmonic surface that
    meets the valid ones (each filled sample the mean of its four neighbours),
    solved coarse to fine; a channel with no valid sample becomes 0. Same dtype."""
    arr = np.asarray(image)
    planar = arr.reshape(arr.shape[:2] + (-1,))
    holes = np.broadcast_to(mask.reshape(mask.shape[:2] + (-1,)), planar.shape)
    out = np.empty(planar.shape, arr.dtype)
    for c in range(planar.shape[2]):
        known = ~holes[:, :, c]
        values = np.where(known, planar[:, :, c], 0).astype(np.float64)
        surface = _harmonic(values, known) if known.any() else values
        if arr.dtype.kind != "f":
            info = np.iinfo(arr.dtype)
            surface = np.clip(np.rint(surface), info.min, info.max)
        out[:, :, c] = np.where(known, planar[:, :, c], surface.astype(arr.dtype))
    return out.reshape(arr.shape)


def _harmonic(values, known):
    """Laplace's equation on the unknown samples (edges mirrored), the known ones fixed:
    the solution of the grid at half size (each 2x2 block the mean of its known samples)
    as the start, then `SWEEPS` Jacobi sweeps."""
    h, w = values.shape
    if known.all():
        return values
    if h > 2 or w > 2:
        ph, pw = h + h % 2, w + w % 2
        weight = np.zeros((ph, pw))
        total = np.zeros((ph, pw))
        weight[:h, :w] = known
        total[:h, :w] = values * known
        weight = weight.reshape(ph // 2, 2, pw // 2, 2).sum(axis=(1, 3))
        total = total.reshape(ph // 2, 2, pw // 2, 2).sum(axis=(1, 3))
        coarse = _harmonic(total / np.maximum(weight, 1), weight > 0)
        start = coarse.repeat(2, axis=0).repeat(2, axis=1)[:h, :w]
    else:
        start = np.full((h, w), values[known].mean())
    out = np.where(known, values, start)
    rows, cols = np.flatnonzero(~known.all(axis=1)), np.flatnonzero(~known.all(axis=0))
    y0, y1 = max(rows[0] - 1, 0), min(rows[-1] + 2, h)  # sweep the unknowns' box only
    x0, x1 = max(cols[0] - 1, 0), min(cols[-1] + 2, w)
    box, free = out[y0:y1, x0:x1], ~known[y0:y1, x0:x1]
    for _ in range(SWEEPS):
        padded = np.pad(box, 1, mode="edge")
        mean = 0.25 * (padded[:-2, 1:-1] + padded[2:, 1:-1] + padded[1:-1, :-2]
                       + padded[1:-1, 2:])
        box[free] = mean[free]
    return out
