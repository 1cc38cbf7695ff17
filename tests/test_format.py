"""The version-5 layout: varints, header, scan order, stream, prefixes, bounded decoding and
the order of checks."""
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest

import codec
from codec import encoder, entropy, format as fmt
from codec.mesh import ProgressiveMesh


def gray_header(width=16, height=12, levels=(4, 3), metric=0, **kw):
    return fmt.Header(width, height, 1, np.dtype(np.uint8), 0, metric, 1.0, 0.0, list(levels),
                      **kw)


@pytest.mark.parametrize("value", [0, 1, 127, 128, 300, 16383, 16384, (1 << 35) - 1])
def test_varints_round_trip_minimally(value):
    packed = fmt.pack_varint(value)
    assert len(packed) == max(1, -(-value.bit_length() // 7))
    reader = fmt.ByteReader(packed)
    assert reader.varint("x") == value and reader.pos == len(packed)


def test_varints_that_are_not_minimal_or_too_long_are_refused():
    for raw in (b"\x80\x00", b"\xff\x80\x00", b"\x80\x80\x80\x80\x80\x01"):
        with pytest.raises(fmt.TriFormatError) as err:
            fmt.ByteReader(raw).varint("x")
        assert err.value.rule == "varint"
    with pytest.raises(ValueError):
        fmt.pack_varint(1 << 35)


def test_headers_round_trip_with_floats_chunks_and_value_units():
    headers = [
        gray_header(),
        gray_header(metric=None),  # no params at all
        fmt.Header(300, 2, 3, np.dtype(np.uint16), 1, 11, 4.0, -7.0, [4, 9, 70], grid=2,
                   chunks=[(b"iccp", b"\x00" * 300), (b"zzzz", b"")],
                   level_shifts=[0, 5, 0], corrections=[False, True, True],
                   channel_shifts=[0, 2, 10], channel_levels=[2, 1, 0]),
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
    units = headers[2].units(1).tolist(), headers[2].coded(1).tolist()
    assert units == ([32, 128, 32768], [True, True, False])


@pytest.mark.parametrize("channels", [1, 3])
def test_a_constant_picture_takes_at_most_24_bytes(channels):
    img = np.full((64, 64, channels), 77, np.uint8).squeeze()
    data = codec.encode(img)
    info = codec.read_info(data)
    assert len(data) <= 24 and info["points"] == 4
    np.testing.assert_array_equal(codec.decode(data), img)
    overhead = len(data) - info["header_bytes"] - info["stream_bytes"]
    assert overhead == 4  # the stream CRC; the header's bytes count the rest


def test_header_rules_are_named():
    two = dict(width=10, height=10, channels=2, dtype=np.dtype(np.uint8), transform=0,
               metric=0, step=1.0, offset=0.0, level_points=[4, 3])
    cases = {
        "header-range": [gray_header(width=0), gray_header(width=16385), gray_header(grid=0),
                         fmt.Header(10, 10, 1, np.dtype(np.uint8), 1, 0, 1.0, 0.0, [4]),
                         fmt.Header(10, 10, 1, np.dtype(np.uint8), 0, 12, 1.0, 0.0, [4]),
                         fmt.Header(10, 10, 1, np.dtype(np.uint8), 0, 0, 1.5, 0.0, [4]),
                         gray_header(levels=(4, 0)), gray_header(levels=[4] + [1] * 256),
                         gray_header(level_shifts=[0, 16]),
                         gray_header(level_shifts=[0, 0x20 | 1]),
                         fmt.Header(**two, level_shifts=[0, 8], channel_shifts=[0, 8]),
                         fmt.Header(**two, channel_levels=[1, 2])],
        "too-many-points": [gray_header(3, 3, (4, 6)), gray_header(10, 10, (4, 26), grid=2)],
        "value-overflow": [fmt.Header(4, 4, 1, np.dtype(np.float32), 0, 0, 1e30, 0.0, [4]),
                           fmt.Header(4, 4, 1, np.dtype(np.int16), 0, 0, 2.0 ** 32, 0.0, [4])],
        "chunk": [gray_header(chunks=[(b"ab1d", b"")]), gray_header(chunks=[(b"ABCD", b"")]),
                  gray_header(chunks=[(b"abcd", b"")] * 65)],
    }
    for rule, headers in cases.items():
        for header in headers:
            with pytest.raises(fmt.TriFormatError) as err:
                header.validate()
            assert err.value.rule == rule, header


def test_header_rules_are_checked_in_the_order_of_section_10():
    critical = [(b"ABCD", b"")]
    for header, rule in ((gray_header(width=0, levels=(4, 2000), chunks=critical), "header-range"),
                         (gray_header(levels=(4, 2000), chunks=critical), "too-many-points"),
                         (fmt.Header(4, 4, 1, np.dtype(np.float32), 0, 0, 1e30, 0.0, [4],
                                     chunks=critical), "value-overflow")):
        with pytest.raises(fmt.TriFormatError) as err:
            header.validate()
        assert err.value.rule == rule


def test_version_3_and_4_files_are_refused_by_name():
    with pytest.raises(codec.TriFormatError, match="version-3") as err:
        codec.decode(fmt.V3_SIGNATURE + bytes(40))
    assert err.value.rule == "version"
    with pytest.raises(codec.TriFormatError, match="version-4") as err:
        codec.decode(fmt.SIGNATURE + b"\x04" + bytes(30))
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
            out, status = dec.records(data + padding, True, len(values), [1])
            assert status == entropy.DONE and (out[:, 0] == values).all()
        trimmed += data[-1:] != b"\0"
    assert trimmed >= 280  # fixed seed: 283 of 300


def test_stream_integers_at_the_coder_limits():
    big = entropy.MAX_TOKEN - 1  # the largest codable integer: a unary run of 45
    data = entropy.encode_stream([1, 1, 1], [big, 0, big], 1)
    dec = entropy.StreamDecoder(1)
    values, status = dec.records(data, True, 3, [1])
    assert status == entropy.DONE and values[:, 0].tolist() == [big, 0, big]
    with pytest.raises(ValueError, match="codable range"):
        entropy.encode_stream([1], [entropy.MAX_TOKEN], 1)
    # a unary run of 46 ones is refused by the decoder
    out = np.zeros(64, np.uint8)
    end = entropy._encode_tokens(np.array([1]), np.array([entropy.MAX_TOKEN]),
                                 entropy.new_models(1), out)
    tokens, status = entropy.StreamDecoder(1).records(out[:end].tobytes(), True, 1, [1])
    assert status == entropy.BAD_UNARY and tokens.tolist() == [[-1]]


def test_records_need_all_their_bytes_and_wait_for_more():
    rng = np.random.default_rng(0)
    gaps = rng.integers(0, 50, 200)
    values = rng.integers(0, 300, 200)
    banks = np.tile([0, 1], 200)
    data = entropy.encode_stream(banks, np.column_stack([gaps, values]).ravel(), 1)
    seen = 0
    dec = entropy.StreamDecoder(1)
    for cut in range(len(data) + 1):
        t, status = dec.records(data[:cut], cut == len(data), 200 - seen,
                                entropy.point_syntax(gray_header(), 1))
        assert (t[:, 0] == gaps[seen:seen + len(t)]).all()
        assert (t[:, 1] == values[seen:seen + len(t)]).all()
        seen += len(t)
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

    def counted(mesh, *how):
        draws.append(mesh.n)
        return draw(mesh, *how)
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
    assert header.level_points == header.levels == [4]  # levels: the old, documented name
    with pytest.raises(codec.TriFormatError, match="inside its header"):
        codec.read_header(data[:6])


@pytest.mark.parametrize("wg,hg,block", [(1, 1, 1), (15, 3, 1), (16, 16, 2), (100, 37, 8),
                                         (300, 20, 32), (512, 512, 32)])
def test_the_scan_order_is_a_permutation_of_the_grid(wg, hg, block):
    scan = fmt.Scan(wg, hg)
    cells = scan.cells(np.arange(wg * hg))
    assert scan.block == block
    assert len(np.unique(cells[:, 1] * wg + cells[:, 0])) == wg * hg
    assert (cells >= 0).all() and (cells[:, 0] < wg).all() and (cells[:, 1] < hg).all()
    np.testing.assert_array_equal(scan.ranks(cells), np.arange(wg * hg))


def test_the_first_quarter_of_the_scan_covers_every_part_of_the_grid():
    scan = fmt.Scan(256, 256)  # 8 x 8 blocks of 32 cells
    first = scan.cells(np.arange(256 * 256 // 4))
    blocks = np.unique(first // 32, axis=0)
    assert len(blocks) == 16 and set(blocks[:, 0]) == {0, 2, 4, 6} == set(blocks[:, 1])
    half = scan.cells(np.arange(256 * 256 // 2))
    assert (np.bincount(half[:, 1] // 64) == 256 * 256 // 8).all()  # each horizontal quarter


def test_a_chunk_count_bomb_is_refused_at_its_count():
    chunks = fmt.pack_varint(200_000) + b"abcd\x00" * 200_000  # 1 MB of empty chunks
    head = (fmt.SIGNATURE + bytes([fmt.VERSION]) + fmt.pack_varint(16) + fmt.pack_varint(12)
            + bytes([0x40, 0]) + chunks)
    dec = codec.Decoder()
    with pytest.raises(codec.TriFormatError, match="200000 chunks") as err:
        for at in range(0, len(head), 4096):
            dec.feed(head[at:at + 4096])
    assert err.value.rule == "chunk" and at == 0  # on the first piece
    too_big = head[:-len(chunks)] + b"\x02abcd\x00abcd" + fmt.pack_varint(1 << 24)
    with pytest.raises(codec.TriFormatError, match="past 16777216") as err:
        codec.Decoder().feed(too_big)  # before any payload arrives
    assert err.value.rule == "chunk"


def test_a_header_fed_in_pieces_is_parsed_once(monkeypatch):
    chunks = [(bytes([122, 97 + i // 26, 97 + i % 26, 122]), bytes(range(256)) * 40)
              for i in range(64)]  # 655 KB
    data = codec.encode(np.full((9, 7), 5, np.uint8), chunks=chunks)
    taken, take = [], fmt.ByteReader.take

    def counted(reader, n):
        out = take(reader, n)
        taken.append(n)
        return out
    monkeypatch.setattr(fmt.ByteReader, "take", counted)
    dec = codec.Decoder(draw=False)
    pieces = range(0, len(data), 4096)
    for at in pieces:
        dec.feed(data[at:at + 4096])
    assert dec.complete and dec.header.chunks == chunks
    header_bytes = dec.layout.stream_start
    # a field cut by a piece's end is read again from its start: a varint at most
    assert header_bytes <= sum(taken) <= header_bytes + 5 * len(pieces)


def test_level_corrections_and_chroma_levels_decode_as_written():
    rng = np.random.default_rng(4)
    cells = rng.choice(28 * 38, 60, replace=False)
    points = np.array(fmt.corners(40, 30) + [(c % 38 + 1, c // 38 + 1) for c in cells])
    final = rng.integers(-300, 300, (64, 3))
    earlier = [rng.normal(0, 200, (4, 3)), rng.normal(0, 200, (14, 3))]
    header = fmt.Header(40, 30, 3, np.dtype(np.int16), 0, 1, 1.0, 0.0, [4, 10, 50],
                        level_shifts=[0, 3, 0], corrections=[False, True, True],
                        channel_shifts=[0, 1, 0], channel_levels=[2, 2, 1])
    xy, values, _ = codec.decode_mesh(encoder.write(points, final, header, earlier=earlier))
    at = {tuple(p): i for i, p in enumerate(points)}
    got = np.empty_like(final)
    got[[at[tuple(p)] for p in xy]] = values
    # the last level corrects channels 0 and 1 to the final values, to half their unit
    np.testing.assert_array_equal(got[:, 0], final[:, 0])
    assert (np.abs(got[:, 1] - final[:, 1]) <= 1).all()
    # channel 2 stops at level 1 (unit 8): as level 1 left it, then predicted
    assert (np.abs(got[:14, 2] - earlier[1][:, 2]) <= 4).all()
    assert (got[14:, 2] != final[14:, 2]).any()


def test_a_broken_record_is_refused_once_its_bytes_have_arrived():
    """Section 10: a record's rules are checked when it ends with its bytes received;
    the points before it are shown until then."""
    header = gray_header(16, 12, (4, 3))
    banks = [1, 1, 1, 1, 0, 1, 0, 1, 0, 1]
    stream = entropy.encode_stream(banks, [20, 0, 0, 0, 5, 2, 300, 7, 3, 1], 1)
    data = fmt.pack_file(header, stream)
    start = fmt.read_layout(data).stream_start
    outcomes = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", codec.TruncatedFileWarning)
        for cut in range(start + 1, len(data) + 1):
            try:
                codec.decode(data[:cut])
                outcomes.append("shown")
            except codec.TriFormatError as exc:
                outcomes.append(exc.rule)
    first = outcomes.index("position")
    assert set(outcomes[first:]) == {"position"} and "shown" in outcomes[:first]


def test_every_record_without_the_stream_crc_is_still_a_truncated_file():
    # a stream with bytes after its last record: a cut there holds every point but no CRC
    invalid = Path(__file__).parent / "data" / "conformance" / "invalid"
    data = (invalid / "stream-extra-bytes.tri").read_bytes()[:29]
    with pytest.raises(codec.TriFormatError, match="before its stream CRC"):
        codec.decode(data, strict=True)
    with pytest.warns(codec.TruncatedFileWarning, match="before its stream CRC"):
        codec.decode(data)
