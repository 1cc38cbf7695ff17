"""The version-4 layout: varints, header, stream, prefixes and bounded decoding."""
import tracemalloc
import warnings

import numpy as np
import pytest

import codec
from codec import encoder, entropy, format as fmt
from codec.mesh import ProgressiveMesh


def gray_header(width=16, height=12, levels=(4, 3), **kw):
    return fmt.Header(width, height, 1, np.dtype(np.uint8), 0, 0, 1.0, 0.0, list(levels), **kw)


@pytest.mark.parametrize("value", [0, 1, 127, 128, 300, 16383, 16384, (1 << 35) - 1])
def test_varints_round_trip_minimally(value):
    packed = fmt.pack_varint(value)
    assert len(packed) == max(1, -(-value.bit_length() // 7))
    reader = fmt._Reader(packed)
    assert reader.varint("x") == value and reader.pos == len(packed)


def test_varints_that_are_not_minimal_or_too_long_are_refused():
    for raw in (b"\x80\x00", b"\xff\x80\x00", b"\x80\x80\x80\x80\x80\x01"):
        with pytest.raises(fmt.TriFormatError) as err:
            fmt._Reader(raw).varint("x")
        assert err.value.rule == "varint"
    with pytest.raises(ValueError):
        fmt.pack_varint(1 << 35)


def test_headers_round_trip_with_floats_and_chunks():
    headers = [
        gray_header(),
        fmt.Header(300, 2, 3, np.dtype(np.uint16), 1, 11, 4.0, -7.0, [4, 9, 70], grid=2,
                   chunks=[(b"iccp", b"\x00" * 300), (b"zzzz", b"")]),
        fmt.Header(5, 1, 1, np.dtype(np.float32), 0, 3, 0.125, -1e3, [2, 3]),
        fmt.Header(1, 1, 4, np.dtype(np.float64), 0, 0, 1e-300, 5.5, [1]),
    ]
    for header in headers:
        data = fmt.pack_file(header, b"\x01\x02")
        layout = fmt.read_layout(data)
        assert layout.header == header
        assert layout.stream_length == 2 and layout.end == len(data)
        for cut in range(layout.stream_start):  # every shorter prefix: wait for more
            assert fmt.read_layout(data[:cut]) is None


def test_container_overhead_of_a_small_file_is_at_most_16_bytes():
    img = np.full((40, 30), 77, np.uint8)
    data = codec.encode(img)
    info = codec.read_info(data)
    fields = len(gray_header(30, 40, [4]).pack())
    overhead = len(data) - fields - info["stream_bytes"]
    assert overhead == 13 and len(data) < 30  # a stream under 128 bytes


def test_header_rules_are_named():
    cases = {
        "header-range": [gray_header(width=0), gray_header(width=16385), gray_header(grid=0),
                         fmt.Header(10, 10, 1, np.dtype(np.uint8), 1, 0, 1.0, 0.0, [4]),
                         fmt.Header(10, 10, 1, np.dtype(np.uint8), 0, 12, 1.0, 0.0, [4]),
                         fmt.Header(10, 10, 1, np.dtype(np.uint8), 0, 0, 1.5, 0.0, [4]),
                         gray_header(levels=(4, 0)), gray_header(levels=[4] + [1] * 256)],
        "too-many-points": [gray_header(3, 3, (4, 6)), gray_header(10, 10, (4, 26), grid=2)],
        "value-overflow": [fmt.Header(4, 4, 1, np.dtype(np.float32), 0, 0, 1e30, 0.0, [4]),
                           fmt.Header(4, 4, 1, np.dtype(np.int16), 0, 0, 2.0 ** 32, 0.0, [4])],
        "chunk": [gray_header(chunks=[(b"ab1d", b"")]), gray_header(chunks=[(b"ABCD", b"")])],
    }
    for rule, headers in cases.items():
        for header in headers:
            with pytest.raises(fmt.TriFormatError) as err:
                header.validate()
            assert err.value.rule == rule, header


def test_version_3_files_are_refused_by_name():
    with pytest.raises(codec.TriFormatError, match="version-3") as err:
        codec.decode(fmt.V3_SIGNATURE + bytes(40))
    assert err.value.rule == "version"
    with pytest.raises(codec.TriFormatError, match="version 9"):
        codec.decode(fmt.SIGNATURE + b"\x09" + bytes(30))
    with pytest.raises(codec.TriFormatError) as err:
        codec.Decoder().feed(b"\x89P")  # a wrong start is refused at once
    assert err.value.rule == "signature"


def test_stream_round_trip_drops_trailing_zero_bytes():
    rng = np.random.default_rng(3)
    trimmed = 0
    for _ in range(300):
        values = rng.geometric(rng.choice([0.01, 0.3, 0.9]), int(rng.integers(1, 80))) - 1
        data = entropy.encode_stream(np.ones(len(values)), values, 1)
        for padding in (b"", bytes(entropy.READ_AHEAD)):  # the dropped bytes were zeros
            dec = entropy.StreamDecoder(1)
            _, out, status = dec.points(data + padding, True, len(values), [1], 1)
            assert status == entropy.DONE and (out[:, 0] == values).all()
        trimmed += data[-1:] != b"\0"
    assert trimmed >= 280  # fixed seed: 283 of 300


def test_stream_integers_at_the_coder_limits():
    big = entropy.MAX_TOKEN - 1  # the largest codable integer: a unary run of 45
    data = entropy.encode_stream([1, 1, 1], [big, 0, big], 1)
    dec = entropy.StreamDecoder(1)
    _, values, status = dec.points(data, True, 3, [1], 1)
    assert status == entropy.DONE and values[:, 0].tolist() == [big, 0, big]
    with pytest.raises(ValueError, match="codable range"):
        entropy.encode_stream([1], [entropy.MAX_TOKEN], 1)
    # a unary run of 46 ones is refused by the decoder
    out = np.zeros(64, np.uint8)
    end = entropy._encode_tokens(np.array([1]), np.array([entropy.MAX_TOKEN]),
                                 entropy.new_models(1), out)
    _, _, status = entropy.StreamDecoder(1).points(out[:end].tobytes(), True, 1, [1], 1)
    assert status == entropy.BAD_VALUE


def test_points_need_all_their_bytes_and_wait_for_more():
    rng = np.random.default_rng(0)
    gaps = rng.integers(0, 50, 200)
    values = rng.integers(0, 300, 200)
    banks = np.tile([0, 1], 200)
    data = entropy.encode_stream(banks, np.column_stack([gaps, values]).ravel(), 1)
    seen = 0
    dec = entropy.StreamDecoder(1)
    for cut in range(len(data) + 1):
        g, v, status = dec.points(data[:cut], cut == len(data), 200 - seen,
                                  fmt.point_syntax(1, 1), 1 << 40)
        assert (g == gaps[seen:seen + len(g)]).all() and (v[:, 0] == values[seen:seen + len(v)]).all()
        seen += len(g)
        assert status in (entropy.NEED_BYTES, entropy.DONE)
    assert seen == 200 and dec.bytes_read - entropy.READ_AHEAD <= len(data) <= dec.bytes_read


def test_every_prefix_shows_a_growing_set_of_points():
    img = np.asarray(np.random.default_rng(2).integers(0, 255, (30, 40)), np.uint8)
    data = codec.encode(img, points=150, effort=0)
    info = codec.read_info(data)
    counts = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", codec.TruncatedFileWarning)
        for cut in range(info["header_bytes"], len(data) + 1):
            dec = codec.Decoder(draw=False)
            dec.feed(data[:cut])
            counts.append(dec.points_done)
    assert counts == sorted(counts) and counts[-1] == 150
    assert len(set(counts)) > 100  # points arrive a few bytes apart, not level by level


def test_a_header_alone_allocates_nothing_for_its_point_count():
    width = height = 8192
    header = fmt.Header(width, height, 1, np.dtype(np.uint8), 0, 0, 1.0, 0.0,
                        [4] + [1 << 18] * 255)
    data = fmt.pack_file(header, bytes(1 << 20))
    start = fmt.read_layout(data, None).stream_start
    for prefix, error in ((data[:start], "truncated"), (data[:start + 3000], "repeats")):
        tracemalloc.start()
        with pytest.raises(codec.TriFormatError, match=error):
            codec.decode(prefix, max_pixels=None)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert header.n_points > 60_000_000 and peak < 5_000_000


def test_many_small_levels_cost_one_picture_per_feed(monkeypatch):
    img = np.random.default_rng(5).integers(0, 255, (64, 64)).astype(np.uint8)
    res = encoder.Refiner(img[:, :, None].astype(np.float64), "SVS", 1)
    res.run(1000)
    points = res.result().points
    values = img[points[:, 1], points[:, 0]][:, None].astype(np.int64)
    header = gray_header(64, 64, [4] + [4] + [1] * 250 + [len(points) - 258])
    data = encoder.write(points, values, header)
    draws, draw = [], ProgressiveMesh.draw

    def counted(mesh):
        draws.append(mesh.n)
        return draw(mesh)
    monkeypatch.setattr(ProgressiveMesh, "draw", counted)
    dec = codec.Decoder()
    picture = dec.feed(data)
    assert dec.complete and picture is not None
    assert draws == [len(points)]  # 252 levels in one feed: one picture, of every point
    np.testing.assert_array_equal(picture, codec.decode(data))


def test_read_header_reads_only_the_header():
    data = codec.encode(np.full((9, 7), 5, np.uint8), chunks=[(b"zzzz", b"hello")])
    header = codec.read_header(data[:-3])
    assert (header.width, header.height, header.chunks) == (7, 9, [(b"zzzz", b"hello")])
    with pytest.raises(codec.TriFormatError, match="inside its header"):
        codec.read_header(data[:6])
