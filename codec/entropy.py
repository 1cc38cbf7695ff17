"""Adaptive binary range coding of the level data (LZMA-style coder, 12-bit models).

A non-negative integer ``u`` is binarised as Exp-Golomb: with ``v = u + 1`` and
``k = bitlength(v) - 1``, ``k`` ones and a zero (unary), then the ``k`` bits of ``v``
below its top bit, most significant first. Every binary decision has its own adaptive
probability, chosen by a context bank and by the decision's place: unary bit ``i``, or
mantissa bit ``j`` of a ``k``-bit mantissa.

Context banks: bank 0 for position gaps, bank ``1 + c`` for the residuals of channel
``c``. (Banks by the previous gap, by the level's density or by the value spread of the
coarser triangle were measured and cost more than they gained: the models learn slower.)
Models start at probability 1/2 before level 0 and carry over from level to level.
"""
import numpy as np

from ._jit import jit

PROB_BITS = 12
PROB_INIT = 1 << (PROB_BITS - 1)
ADAPT_SHIFT = 5
MAX_K = 48  # unary length limit: values below 2**47
BANK = MAX_K + MAX_K * MAX_K  # unary models, then mantissa models per (k, bit)
TOP = 1 << 24
READ_AHEAD = 4  # bytes past a level's end the decoder may read (as 0), and so may be dropped


def new_models(channels):
    """Fresh probability models: the gap bank, then one bank per value channel."""
    return np.full((1 + channels, BANK), PROB_INIT, np.int32)


@jit
def _bit_length(v):
    b = 0
    while v >> b:
        b += 1
    return b


# ---- encoder ----------------------------------------------------------------------
# state: low, range, cache, cache_size, output position

@jit
def _shift_low(st, out):
    low = st[0]
    if low < 0xFF000000 or low >= (1 << 32):
        carry = low >> 32
        temp = st[2]
        while True:
            out[st[4]] = (temp + carry) & 0xFF
            st[4] += 1
            temp = 0xFF
            st[3] -= 1
            if st[3] == 0:
                break
        st[2] = (low >> 24) & 0xFF
    st[3] += 1
    st[0] = (low & 0x00FFFFFF) << 8


@jit
def _encode_bit(st, out, models, bank, i, bit):
    p = models[bank, i]
    bound = (st[1] >> PROB_BITS) * p
    if bit == 0:
        st[1] = bound
        models[bank, i] = p + (((1 << PROB_BITS) - p) >> ADAPT_SHIFT)
    else:
        st[0] += bound
        st[1] -= bound
        models[bank, i] = p - (p >> ADAPT_SHIFT)
    while st[1] < TOP:
        st[1] <<= 8
        _shift_low(st, out)


@jit
def _encode_uint(st, out, models, bank, u):
    v = u + 1
    k = _bit_length(v) - 1
    for i in range(k):
        _encode_bit(st, out, models, bank, i, 1)
    _encode_bit(st, out, models, bank, k, 0)
    for j in range(k - 1, -1, -1):
        _encode_bit(st, out, models, bank, MAX_K + k * MAX_K + j, (v >> j) & 1)


@jit
def _encode_level(gaps, values_u, models, out):
    st = np.zeros(5, np.int64)
    st[1] = 0xFFFFFFFF
    st[3] = 1
    for g in gaps:
        _encode_uint(st, out, models, 0, g)
    for i in range(values_u.shape[0]):
        for c in range(values_u.shape[1]):
            _encode_uint(st, out, models, 1 + c, values_u[i, c])
    # Any code in [low, low + range) decodes the same; the one with the most trailing
    # zero bits ends the stream in zero bytes, which `encode_level` drops.
    for k in range(32, -1, -1):
        v = ((st[0] + st[1] - 1) >> k) << k
        if v >= st[0]:
            st[0] = v
            break
    for _ in range(5):
        _shift_low(st, out)
    return st[4]


def encode_level(gaps, values_u, models):
    """Range-coded bytes of one level: ``gaps``, then ``values_u`` (n, channels) point by
    point; ``models`` are updated in place."""
    gaps = np.asarray(gaps, np.int64)
    values_u = np.asarray(values_u, np.int64)
    if (len(gaps) and gaps.max() >= 1 << (MAX_K - 2)) or (
            values_u.size and values_u.max() >= 1 << (MAX_K - 2)):
        raise ValueError("level values out of the codable range")
    # each bit costs at most 12 bits of output; generous room, trimmed after
    out = np.zeros(16 + 12 * (len(gaps) + values_u.size) * 2 * MAX_K // 8, np.uint8)
    end = _encode_level(gaps, values_u, models, out)
    # Decoders read bytes past the end as 0, up to READ_AHEAD of them.
    trimmed = end
    while trimmed > end - READ_AHEAD and out[trimmed - 1] == 0:
        trimmed -= 1
    return out[:trimmed].tobytes()


# ---- decoder ----------------------------------------------------------------------
# state: code, range, input position

@jit
def _next_byte(st, data):
    pos = st[2]
    st[2] = pos + 1
    return np.int64(data[pos]) if pos < data.shape[0] else np.int64(0)


@jit
def _decode_bit(st, data, models, bank, i):
    p = models[bank, i]
    bound = (st[1] >> PROB_BITS) * p
    if st[0] < bound:
        st[1] = bound
        models[bank, i] = p + (((1 << PROB_BITS) - p) >> ADAPT_SHIFT)
        bit = 0
    else:
        st[0] -= bound
        st[1] -= bound
        models[bank, i] = p - (p >> ADAPT_SHIFT)
        bit = 1
    while st[1] < TOP:
        st[1] <<= 8
        st[0] = ((st[0] << 8) | _next_byte(st, data)) & 0xFFFFFFFF
    return bit


@jit
def _decode_uint(st, data, models, bank):
    k = 0
    while _decode_bit(st, data, models, bank, k):
        k += 1
        if k >= MAX_K - 2:
            return -1
    v = np.int64(1)
    for j in range(k - 1, -1, -1):
        v = (v << 1) | _decode_bit(st, data, models, bank, MAX_K + k * MAX_K + j)
    return v - 1


@jit
def _decode_level(data, models, n_gaps, channels, limit, gaps, values_u):
    st = np.zeros(3, np.int64)
    st[1] = 0xFFFFFFFF
    for _ in range(5):
        st[0] = ((st[0] << 8) | _next_byte(st, data)) & 0xFFFFFFFF
    for i in range(n_gaps):
        gaps[i] = _decode_uint(st, data, models, 0)
        if gaps[i] < 0 or gaps[i] >= limit:
            return False
    for i in range(values_u.shape[0]):
        for c in range(channels):
            values_u[i, c] = _decode_uint(st, data, models, 1 + c)
            if values_u[i, c] < 0:
                return False
    # the coder reads READ_AHEAD bytes ahead of what it decodes; more ran off the end
    return st[2] <= data.shape[0] + READ_AHEAD


def decode_level(data, models, n_gaps, n_values, channels, limit):
    """Inverse of `encode_level`: ``(gaps, values_u)``, or None if the data is corrupt.

    ``limit`` bounds each gap (the number of grid positions).
    """
    gaps = np.empty(n_gaps, np.int64)
    values_u = np.empty((n_values, channels), np.int64)
    ok = _decode_level(np.frombuffer(data, np.uint8), models, n_gaps, channels, limit, gaps,
                       values_u)
    return (gaps, values_u) if ok else None
