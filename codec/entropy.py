"""Adaptive binary range coding of the vertex stream (LZMA-style coder, 12-bit models).

A non-negative integer ``u`` is binarised as Exp-Golomb: with ``v = u + 1`` and
``k = bitlength(v) - 1``, ``k`` ones and a zero (unary), then the ``k`` bits of ``v``
below its top bit, most significant first. Every binary decision has its own adaptive
probability, chosen by a context bank and by the decision's place: unary bit ``i``, or
mantissa bit ``j`` of a ``k``-bit mantissa.

Context banks: bank 0 for position gaps, bank ``1 + c`` for the values of channel ``c``,
bank ``1 + channels + c`` for its corrections (format version 5). (Banks by the previous
gap, by the level's density or by the value spread of the coarser triangle were measured
and cost more than they gained: the models learn slower.) Models start at probability 1/2
when the stream starts and carry over from level to level. Which tokens a level's records
hold, and in which banks, is the level syntax: `point_syntax` and `correction_syntax`.
"""
import numpy as np

from ._jit import jit

PROB_BITS = 12
PROB_INIT = 1 << (PROB_BITS - 1)
ADAPT_SHIFT = 5
MAX_K = 48  # models per bank: unary U[0..47], mantissas M[k][j] for j < k < 48
MAX_UNARY = 46  # a decoder rejects a unary run this long
MAX_TOKEN = (1 << MAX_UNARY) - 1  # so every token is below this
BANK = MAX_K + MAX_K * MAX_K  # unary models, then mantissa models per (k, bit)
TOP = 1 << 24
READ_AHEAD = 4  # bytes past the stream's end the decoder may read (as 0), and so may be dropped

GAP_BANK = 0  # position gaps

# why `StreamDecoder.records` stopped
DONE, NEED_BYTES, BAD_UNARY = range(3)


def value_bank(channel):
    return 1 + channel


def correction_bank(channel, channels):
    return 1 + channels + channel


def point_syntax(header, level):
    """The level syntax (spec section 4): the context banks of one record's tokens in
    stream order. A point's (a corner's: level 0) are its position gap (none for a
    corner), then a value per channel coded at ``level``. `codec.encoder.write` writes
    by it and `codec.decoder.Decoder` reads by it."""
    values = [value_bank(c) for c in np.flatnonzero(header.coded(level))]
    return np.array(values if level == 0 else [GAP_BANK] + values, np.int64)


def correction_syntax(header, level):
    """The context banks of one correction record of ``level``: a token per channel
    coded at that level."""
    return np.array([correction_bank(c, header.channels)
                     for c in np.flatnonzero(header.coded(level))], np.int64)


def new_models(channels):
    """Fresh probability models: the gap bank, a value bank per channel, then a
    correction bank per channel."""
    return np.full((1 + 2 * channels, BANK), PROB_INIT, np.int32)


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
def _encode_tokens(banks, values, models, out):
    st = np.zeros(5, np.int64)
    st[1] = 0xFFFFFFFF
    st[3] = 1
    for i in range(values.shape[0]):
        _encode_uint(st, out, models, banks[i], values[i])
    # Any code in [low, low + range) decodes the same; the one with the most trailing
    # zero bits ends the stream in zero bytes, which `encode_stream` drops.
    for k in range(32, -1, -1):
        v = ((st[0] + st[1] - 1) >> k) << k
        if v >= st[0]:
            st[0] = v
            break
    for _ in range(5):
        _shift_low(st, out)
    return st[4]


def encode_stream(banks, values, channels):
    """Range-coded bytes of the tokens ``values`` (non-negative integers), each coded
    with the models of bank ``banks[i]``, from fresh models."""
    banks = np.asarray(banks, np.int64)
    values = np.asarray(values, np.int64)
    if values.size and (values.min() < 0 or values.max() >= MAX_TOKEN):
        raise ValueError(f"token out of the codable range 0..{MAX_TOKEN - 1}")
    # each binary decision costs at most 12 bits of output (p >= 2**-12 after adaptation)
    decisions = 2 * np.frexp(values.astype(np.float64) + 1)[1].sum() if values.size else 0
    out = np.zeros(16 + int(decisions) * 12 // 8, np.uint8)
    end = _encode_tokens(banks, values, new_models(channels), out)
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
def _decode_uint(st, data, models, bank, log):
    """Exp-Golomb integer from ``bank``, or -1 for a unary run of ``MAX_UNARY`` ones.

    Every model update is logged in ``log`` (flat model index, old probability), so
    that a point that turns out to need bytes not yet received can be undone."""
    k = 0
    while _decode_logged(st, data, models, bank, k, log):
        k += 1
        if k >= MAX_UNARY:
            return -1
    v = np.int64(1)
    for j in range(k - 1, -1, -1):
        v = (v << 1) | _decode_logged(st, data, models, bank, MAX_K + k * MAX_K + j, log)
    return v - 1


@jit
def _decode_logged(st, data, models, bank, i, log):
    n = log[0, 0] + 1
    log[n, 0] = bank * BANK + i
    log[n, 1] = models[bank, i]
    log[0, 0] = n
    return _decode_bit(st, data, models, bank, i)


@jit
def _undo(st, saved, models, log):
    for j in range(log[0, 0], 0, -1):
        models[log[j, 0] // BANK, log[j, 0] % BANK] = log[j, 1]
    st[:] = saved


@jit
def _decode_records(data, avail, st, models, syntax, tokens, log):
    """Decode up to ``len(tokens)`` records, each a token per bank of ``syntax``, from
    the decoder state ``st`` (code, range, bytes read) into the rows of ``tokens``.

    Returns ``(count, status)``: the records decoded whose bytes all lie in the first
    ``avail``, and why decoding stopped there: `DONE`, `NEED_BYTES` (the next record
    needs more bytes; the state is as before it) or `BAD_UNARY` (the next record ended
    at a unary run of `MAX_UNARY` ones, its bytes received; row ``count`` holds its
    tokens before that one, and -1 from it on).
    """
    saved = np.empty(3, np.int64)
    for n in range(tokens.shape[0]):
        saved[:] = st
        log[0, 0] = 0
        status = DONE
        for t in range(syntax.shape[0]):
            tokens[n, t] = _decode_uint(st, data, models, syntax[t], log)
            if tokens[n, t] < 0:  # the record ends at its 46th one (spec section 10)
                tokens[n, t:] = -1
                status = BAD_UNARY
                break
        # decisions made on received bytes are exact, so are the errors they find
        if st[2] > avail:
            _undo(st, saved, models, log)
            return n, NEED_BYTES
        if status != DONE:
            return n, status
    return tokens.shape[0], DONE


class StreamDecoder:
    """Range decoder over a stream that arrives in pieces (section 4 and 6 of the spec).

    `records` decodes the records whose bytes have all arrived; the models and the coder
    state carry over from call to call.
    """

    def __init__(self, channels):
        self.channels = channels
        self.models = new_models(channels)
        self.state = np.array([0, 0xFFFFFFFF, 0], np.int64)
        self._log = np.zeros((2 + (1 + channels) * 2 * MAX_K, 2), np.int64)
        self._started = False

    @property
    def bytes_read(self):
        """``P``: bytes the range decoder has read, its first five included."""
        return int(self.state[2])

    def records(self, data, complete, n, syntax):
        """Up to ``n`` records of token banks ``syntax`` (`point_syntax`)
        from the stream bytes ``data`` received so far (any buffer; not copied).

        ``complete``: ``data`` is the whole stream (missing bytes then read as 0, up to
        `READ_AHEAD` of them: a record that needs more stops with `NEED_BYTES`, which for
        a complete stream means it is too short).
        Returns ``(tokens, status)``: a row of tokens per record decoded, and, for
        `BAD_UNARY`, one row more, the broken record's (see `_decode_records`).
        """
        data = np.frombuffer(data, np.uint8)
        syntax = np.asarray(syntax, np.int64)
        tokens = np.empty((n, len(syntax)), np.int64)
        if not self._started:
            if not complete and len(data) < 5:
                return tokens[:0], NEED_BYTES
            _start(self.state, data)
            self._started = True
        avail = len(data) + (READ_AHEAD if complete else 0)
        count, status = _decode_records(data, avail, self.state, self.models, syntax,
                                        tokens, self._log)
        return tokens[:count + (status == BAD_UNARY)], status


@jit
def _start(st, data):
    st[0], st[1], st[2] = 0, 0xFFFFFFFF, 0
    for _ in range(5):
        st[0] = ((st[0] << 8) | _next_byte(st, data)) & 0xFFFFFFFF
