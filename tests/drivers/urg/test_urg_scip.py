"""SCIP 2.0 codec: the field notes' examples, the real URG-04LX recordings, and fuzzing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from m3lab.drivers.urg_lrf import scip
from m3lab.errors import DeviceError, ProtocolError

GD_FILE = "urg04lx-ug01-gd0044072501.bin"
VV_FILE = "urg04lx-ug01-vv.bin"


# --- golden examples from the field notes / the SCIP 2.0 specification ---------------------
@pytest.mark.parametrize("value, width, chars", [(1234, 2, b"CB"), (5432, 3, b"1Dh"), (16_000_000, 4, b"m2@0")])
def test_encoding_examples(value: int, width: int, chars: bytes) -> None:
    assert scip.encode_value(value, width) == chars
    assert scip.decode_value(chars) == value
    assert scip.decode_values(np.frombuffer(chars, np.uint8), width).tolist() == [value]


@pytest.mark.parametrize("line", [b"DMIN:20;4", b"DMAX:5600;_", b"ARES:1024;\\", b"AMIN:44;7", b"AMAX:725;o", b"AFRT:384;6", b"SCAN:600;e"])
def test_pp_sums_cover_label_and_value(line: bytes) -> None:
    label_value, sums = line[:-2], line[-1]
    assert scip.checksum(label_value) == sums
    reply = scip.parse_reply([b"PP", b"00P", line])
    label, value = label_value.decode().split(":")
    assert scip.parse_info(reply) == {label: value}


@pytest.mark.parametrize("status, line", [("00", b"00P"), ("99", b"99b"), ("0E", b"0Ee"), ("02", b"02R")])
def test_status_sums(status: str, line: bytes) -> None:
    assert scip.add_sum(status.encode()) == line


def test_commands_with_and_without_tag() -> None:
    assert scip.encode_command("VV") == b"VV\n"
    assert scip.encode_command("SCIP2.0") == b"SCIP2.0\n"
    assert scip.encode_command("BM", tag="abc") == b"BM;abc\n"
    assert scip.scan_command("GD", 44, 725, 1) == b"GD0044072501\n"
    assert scip.scan_command("MD", 44, 725, 1, 0, 0, tag="t1") == b"MD0044072501000;t1\n"
    with pytest.raises(ValueError):
        scip.encode_command("BM", tag="x" * 17)
    with pytest.raises(ValueError):
        scip.encode_command("BM", tag="a;b")


def test_status_codes_map_to_clear_errors() -> None:
    reply = scip.parse_reply([b"GD0044072501", b"10Q"])
    with pytest.raises(scip.StatusError, match="laser is off") as info:
        scip.parse_scan(reply)
    assert isinstance(info.value, DeviceError) and info.value.code == "10"
    assert "hardware trouble" in scip.status_meaning("MD", "55")
    assert "already on" in scip.status_meaning("BM", "02")
    assert "non-numeric" in scip.status_meaning("MS", "07")
    assert "undefined command" in scip.status_meaning("XX", "0E")


def test_bad_status_sum_is_a_checksum_error() -> None:
    with pytest.raises(scip.ChecksumError, match="expected 'P'"):
        scip.parse_reply([b"QT", b"00Q"])


def test_non_ascii_status_with_a_matching_sum_is_a_protocol_error() -> None:
    """Found by the bench's 1% corruption run: a corrupted status whose sum still matched."""
    status = scip.add_sum(b"\xb90")
    with pytest.raises(ProtocolError, match="bad status line"):
        scip.parse_reply([b"MD0044072501000", status])


# --- the real URG-04LX-UG01 recordings ---------------------------------------------------------
def _replies(path: Path) -> list[list[bytes]]:
    return scip.ReplyFramer().feed(path.read_bytes())


def test_real_gd_scan_decodes_exactly(recordings_dir: Path) -> None:
    raw = (recordings_dir / GD_FILE).read_bytes()
    assert len(raw) == 2134
    (lines,) = _replies(recordings_dir / GD_FILE)
    reply = scip.parse_reply(lines)
    assert (reply.command, reply.params, reply.status) == ("GD", "0044072501", "00")
    assert len(reply.lines) == 1 + 32  # time stamp, then 31 full data lines and one of 62 characters
    assert [len(x) for x in reply.lines[1:]] == [65] * 31 + [63]
    scan = scip.parse_scan(reply)
    assert scan.timestamp_ms == 11_149_560
    assert scan.values.size == 682
    assert scan.values[:6].tolist() == [6, 6, 6, 4190, 6, 7]
    assert scan.values.tolist() == scip.decode_data_lines_pure(reply.lines[1:], 3)
    for line in reply.lines:  # every line sum is right
        assert scip.checksum(line[:-1]) == line[-1]


def test_real_gd_scan_with_any_byte_flipped_is_rejected(recordings_dir: Path) -> None:
    """One flipped bit anywhere past the echo never yields a wrong scan (sums, ranges, counts)."""
    raw = (recordings_dir / GD_FILE).read_bytes()
    good = scip.parse_scan(scip.parse_reply(_replies(recordings_dir / GD_FILE)[0]))
    rng = np.random.default_rng(3)
    for i in rng.choice(np.arange(len(b"GD0044072501\n"), len(raw)), 300, replace=False):
        damaged = bytearray(raw)
        damaged[i] ^= 1 << int(rng.integers(8))
        for lines in scip.ReplyFramer().feed(bytes(damaged)):
            try:
                scan = scip.parse_scan(scip.parse_reply(lines))
            except ProtocolError:
                continue
            assert scan.timestamp_ms == good.timestamp_ms and np.array_equal(scan.values, good.values), f"byte {i}"


def test_real_vv_reply(recordings_dir: Path) -> None:
    (lines,) = _replies(recordings_dir / VV_FILE)
    values = scip.parse_info(scip.parse_reply(lines))
    assert values == {
        "VEND": "Hokuyo Automatic Co.,Ltd.",
        "PROD": "SOKUIKI Sensor URG-04LX-UG01(Simple-URG)",
        "FIRM": "3.4.03(17/Dec./2012)",
        "PROT": "SCIP 2.0",
        "SERI": "H1510998",
    }


def test_readme_replies(recordings_dir: Path) -> None:
    """The replies quoted in the recordings' README."""
    for text, command, status in [(b"SCIP2.0\n0Ee\n\n", "SCIP2.0", "0E"), (b"BM\n00P\n\n", "BM", "00"),
                                  (b"BM\n02R\n\n", "BM", "02"), (b"QT\n00P\n\n", "QT", "00")]:
        (lines,) = scip.ReplyFramer().feed(text)
        reply = scip.parse_reply(lines)
        assert (reply.command, reply.status) == (command, status)


# --- framing ----------------------------------------------------------------------------------
def test_framer_is_incremental_and_resynchronises_on_echo() -> None:
    frame = scip.build_reply(b"MD0044004500000", "99", [scip.timestamp_line(7)] + scip.data_lines(np.array([100, 200]), 3))
    stream = frame + frame[:-1] + frame  # the second frame lost its closing LF
    framer = scip.ReplyFramer()
    framer.echoes = (b"MD00440045000",)
    replies = []
    for i in range(0, len(stream), 5):
        replies += framer.feed(stream[i:i + 5])
    assert len(replies) == 3
    for lines in replies:
        assert scip.parse_scan(scip.parse_reply(lines)).values.tolist() == [100, 200]


class _LineByLineFramer(scip.ReplyFramer):
    """The framer as it was: every line looked into for an echo (the oracle of the fast path)."""

    def _echoes_where_replies_start(self, text: bytes) -> bool:
        return False


@settings(max_examples=1500, deadline=None)
@given(st.lists(st.one_of(st.sampled_from([b"\n", b"\n\n", b"MD00440045000", b"MD0044004500000\n", b"99b\n", b"X"]),
                          st.binary(max_size=20)), max_size=16).map(b"".join),
       st.lists(st.integers(1, 40), min_size=1, max_size=8))
def test_framer_cuts_like_the_line_by_line_one(data: bytes, cuts: list[int]) -> None:
    frame = scip.build_reply(b"MD0044004500000", "99", [scip.timestamp_line(7)] + scip.data_lines(np.array([100, 200]), 3))
    stream = frame + data + frame + frame[:-1] + data[: len(data) // 2] + frame
    fast, slow = scip.ReplyFramer(), _LineByLineFramer()
    fast.echoes = slow.echoes = (b"MD00440045000",)
    i = k = 0
    while i < len(stream):
        step = cuts[k % len(cuts)]
        assert fast.feed(stream[i:i + step]) == slow.feed(stream[i:i + step])
        i, k = i + step, k + 1
    assert bytes(fast._partial) == bytes(slow._partial) and fast._lines == slow._lines


def test_framer_splits_garbage_before_an_echo() -> None:
    frame = scip.build_reply(b"MD0044004500000", "99", [scip.timestamp_line(7)] + scip.data_lines(np.array([100, 200]), 3))
    damaged = frame[:-1] + b"X" + frame  # the closing LF corrupted into 'X'
    framer = scip.ReplyFramer()
    framer.echoes = (b"MD00440045000",)
    first, second = framer.feed(damaged)
    with pytest.raises(ProtocolError):
        scip.parse_scan(scip.parse_reply(first))
    assert scip.parse_scan(scip.parse_reply(second)).values.tolist() == [100, 200]


def test_round_trip_through_the_simulator_side() -> None:
    values = np.arange(20, 20 + 682 * 7, 7)
    lines = [scip.timestamp_line(123456)] + scip.data_lines(values, 3)
    (framed,) = scip.ReplyFramer().feed(scip.build_reply(b"GD0044072501", "00", lines))
    scan = scip.parse_scan(scip.parse_reply(framed))
    assert scan.values.tolist() == values.tolist() and scan.timestamp_ms == 123456


def test_wrong_count_is_rejected() -> None:
    lines = [scip.timestamp_line(1)] + scip.data_lines(np.array([100, 200, 300]), 3)
    with pytest.raises(ProtocolError, match="3 values, expected 2"):
        scip.parse_scan(scip.Reply(b"GD0044004501", "GD", "0044004501", "", "00", lines))


def _gd_reply(values: np.ndarray) -> list[bytes]:
    lines = [scip.timestamp_line(123456)] + scip.data_lines(values, 3)
    (framed,) = scip.ReplyFramer().feed(scip.build_reply(b"GD0044072501", "00", lines))
    return framed


@pytest.mark.parametrize("damage", ["sum", "dropped", "range"])
def test_salvage_refuses_the_readings_of_a_damaged_line_only(damage: str) -> None:
    values = np.arange(20, 20 + 682 * 7, 7)
    framed = _gd_reply(values)
    line = bytearray(framed[3 + 4])  # data line 5 (after the echo, status and time stamp): characters 256..319, values 85..106
    if damage == "sum":
        line[10] ^= 0x01
    elif damage == "dropped":
        del line[10]
    else:  # two characters out of range whose changes cancel in the 6-bit sum
        line[10] ^= 0x40
        line[11] ^= 0x40
    framed[3 + 4] = bytes(line)
    reply = scip.parse_reply(framed)
    with pytest.raises(ProtocolError):
        scip.parse_scan(reply)
    scan = scip.parse_scan(reply, salvage=True)
    rejected = np.flatnonzero(scan.rejected)
    assert rejected.tolist() == list(range(256 // 3, 320 // 3 + 1))  # the first and last straddle lines 4 / 6
    kept = ~scan.rejected
    assert scan.values[kept].tolist() == values[kept].tolist()


def test_salvage_needs_the_right_number_of_lines() -> None:
    framed = _gd_reply(np.arange(20, 20 + 682 * 7, 7))
    framed[6:8] = [framed[6][:-1] + framed[7]]  # a lost LF joins two lines: every line after it moves
    with pytest.raises(ProtocolError, match="31 data lines, expected 32"):
        scip.parse_scan(scip.parse_reply(framed), salvage=True)


# --- fuzz: the decoders raise nothing but ProtocolError -------------------------------------
def _decode_everything(data: bytes) -> None:
    for lines in scip.ReplyFramer().feed(data):
        try:
            reply = scip.parse_reply(lines)
        except ProtocolError:
            continue
        for parse in (scip.parse_scan, lambda r: scip.parse_scan(r, salvage=True), scip.parse_info, scip.parse_timestamp):
            try:
                parse(reply)
            except ProtocolError:
                pass


SCIPISH = st.lists(
    st.one_of(st.sampled_from([b"\n", b"\n\n", b"GD0044004501", b"MD0044004500000", b"00P", b"99b", b"VV", b"A:B;", b";"]),
              st.binary(max_size=12), st.binary(min_size=1, max_size=66).map(scip.add_sum), st.text("0123456789:;@ABCDEFGHIJKLMNO_`abcdefgho", max_size=70).map(str.encode)),
    max_size=12,
).map(b"".join)


def _fuzz_decoders(data: bytes) -> None:
    try:
        _decode_everything(data)
    except ProtocolError:
        pass


@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(SCIPISH)
def test_fuzz_decoders_raise_only_protocol_errors(data: bytes) -> None:
    _fuzz_decoders(data)


@pytest.mark.slow
@settings(max_examples=100_000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(SCIPISH)
def test_fuzz_decoders_raise_only_protocol_errors_100k(data: bytes) -> None:
    _fuzz_decoders(data)


@settings(max_examples=2000, deadline=None)
@given(st.binary(max_size=40))
def test_fuzz_value_decoders(data: bytes) -> None:
    for decode in (lambda: scip.decode_value(data), lambda: scip.decode_values(np.frombuffer(data, np.uint8), 3),
                   lambda: scip.decode_data_lines(data.split(b"\n"), 2)):
        try:
            decode()
        except ProtocolError:
            pass


def test_line_lengths_that_add_up_are_still_checked_line_by_line() -> None:
    lines = scip.data_lines(np.arange(100, 100 + 64), 3)  # 192 characters: three full lines
    shifted = [lines[0][:-1], lines[0][-1:] + lines[1], lines[2]]  # same total, lines misaligned
    with pytest.raises(ProtocolError, match="data line 1 has 63 characters, expected 64"):
        scip.decode_data_lines(shifted, 3)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([2, 3]).flatmap(lambda w: st.tuples(st.just(w), st.lists(st.integers(0, (1 << (6 * w)) - 1), min_size=1, max_size=800))))
def test_numpy_decoder_agrees_with_the_per_character_one(case: tuple[int, list[int]]) -> None:
    width, values = case
    lines = scip.data_lines(np.array(values), width)
    assert scip.decode_data_lines(lines, width).tolist() == scip.decode_data_lines_pure(lines, width) == values


@settings(max_examples=300, deadline=None)
@given(st.integers(2, 4).flatmap(lambda w: st.tuples(st.just(w), st.integers(0, (1 << (6 * w)) - 1))))
def test_value_encoding_round_trips(case: tuple[int, int]) -> None:
    width, value = case
    chars = scip.encode_value(value, width)
    assert len(chars) == width and all(0x30 <= c <= 0x6F for c in chars)
    assert scip.decode_value(chars) == value
