"""The stream parser: chunking, resynchronisation after every kind of single bad byte, and its counters."""

from __future__ import annotations

import random

import pytest

from m3lab.drivers.create_oi import codec
from m3lab.drivers.create_oi.codec import FrameLayout
from m3lab.drivers.create_oi.models import CREATE1
from m3lab.drivers.create_oi.stream import StreamParser

IDS = [7, 19, 20, 22, 35]


def _frames(n: int, seed: int = 1) -> list[tuple[bytes, dict[str, int]]]:
    """n frames of the IDS layout with varied values, and the values each carries."""
    rng = random.Random(seed)
    layout = FrameLayout(CREATE1, IDS)
    out = []
    for _ in range(n):
        values = {"bumps_wheel_drops": rng.randrange(32), "distance_mm": rng.randrange(-40, 40),
                  "angle_deg": rng.randrange(-3, 4), "voltage_mv": rng.randrange(14000, 16000), "oi_mode": 2}
        frame = codec.encode_frame(CREATE1, [
            (7, bytes([values["bumps_wheel_drops"]])),
            (19, values["distance_mm"].to_bytes(2, "big", signed=True)),
            (20, values["angle_deg"].to_bytes(2, "big", signed=True)),
            (22, values["voltage_mv"].to_bytes(2, "big")),
            (35, bytes([2])),
        ])
        assert dict(layout.decode(frame)) == values
        out.append((frame, values))
    return out


def test_any_chunking_gives_the_same_frames() -> None:
    frames = _frames(30)
    stream = b"".join(f for f, _ in frames)
    for chunk in (1, 2, 3, 7, 13, len(stream)):
        parser = StreamParser(FrameLayout(CREATE1, IDS))
        got = []
        for i in range(0, len(stream), chunk):
            got += [dict(v) for v in parser.feed(stream[i : i + chunk])]
        held = [v for f, v in frames if f[-1] == codec.STREAM_HEADER][-1:]  # an ambiguous last frame waits
        assert got + (held if len(got) < len(frames) else []) == [v for _, v in frames]
        assert parser.stats.frames_bad == 0


def test_garbage_before_the_first_frame_is_skipped_not_counted_as_bad_frames() -> None:
    frames = _frames(3)
    parser = StreamParser(FrameLayout(CREATE1, IDS))
    got = parser.feed(bytes([0, 19, 4, 200]) + b"".join(f for f, _ in frames))
    assert [dict(v) for v in got][:2] == [v for _, v in frames][:2]
    assert parser.stats.frames_bad == 0
    assert parser.stats.bytes_before_sync == 4


@pytest.mark.parametrize("fault", ["drop", "corrupt"])
def test_one_bad_byte_at_every_position_loses_exactly_that_frame(fault: str) -> None:
    frames = _frames(3, seed=5)
    length = len(frames[0][0])
    for position in range(length):
        for flip in (0x01, 0x80) if fault == "corrupt" else (None,):
            bad = bytearray(frames[1][0])
            if fault == "drop":
                del bad[position]
            else:
                bad[position] ^= flip  # type: ignore[operator]
            parser = StreamParser(FrameLayout(CREATE1, IDS))
            got = [dict(v) for v in parser.feed(frames[0][0] + bytes(bad) + frames[2][0] + frames[0][0])]
            assert got[:2] == [frames[0][1], frames[2][1]], (fault, position)
            assert parser.stats.frames_bad == 1, (fault, position)


def test_a_dropped_data_byte_of_value_19_cannot_shift_a_frame_into_a_wrong_reading() -> None:
    # The hazard: without the 19 the frame, closed by the next header 19, still sums to zero.
    layout = FrameLayout(CREATE1, [19])
    frame_a = codec.encode_frame(CREATE1, [(19, bytes([0, 19]))])  # distance 19 mm
    frame_b = codec.encode_frame(CREATE1, [(19, bytes([0, 5]))])
    damaged = frame_a[:4] + frame_a[5:]  # the data byte 19 dropped
    assert sum(damaged + frame_b[:1]) % 256 == 0 and damaged[:4] == bytes([19, 3, 19, 0])
    parser = StreamParser(layout)
    got = [dict(v) for v in parser.feed(frame_b + damaged + frame_b + frame_b + frame_b)]
    assert {"distance_mm": frame_a[-1]} not in got  # what the shifted frame would read
    assert all(v == {"distance_mm": 5} for v in got) and len(got) >= 3
    assert parser.stats.frames_bad == 1


def test_a_frame_whose_checksum_is_19_is_held_until_the_next_frame_vouches_for_it() -> None:
    layout = FrameLayout(CREATE1, [19])
    data = next(bytes([0, d]) for d in range(256) if codec.encode_frame(CREATE1, [(19, bytes([0, d]))])[-1] == 19)
    ambiguous = codec.encode_frame(CREATE1, [(19, data)])
    plain = codec.encode_frame(CREATE1, [(19, bytes([0, 1]))])
    parser = StreamParser(layout)
    assert parser.feed(ambiguous) == []
    assert [dict(v) for v in parser.feed(plain)] == [{"distance_mm": data[1]}, {"distance_mm": 1}]


def test_checksum_errors_are_told_apart_from_noise() -> None:
    frames = _frames(3)
    bad = bytearray(frames[1][0])
    bad[5] ^= 0x04  # a data byte: header and ids intact
    parser = StreamParser(FrameLayout(CREATE1, IDS))
    parser.feed(frames[0][0] + bytes(bad) + frames[2][0])
    assert parser.stats.checksum_errors == 1
    assert parser.stats.frames_ok == 2


def test_a_checksum_19_frame_followed_by_a_corrupted_frame_is_still_returned() -> None:
    layout = FrameLayout(CREATE1, [6])
    data = next(bytes(8) + bytes([d]) + bytes(43) for d in range(256)  # byte 8: unused_15, any value
                if codec.encode_frame(CREATE1, [(6, bytes(8) + bytes([d]) + bytes(43))])[-1] == codec.STREAM_HEADER)
    ambiguous = codec.encode_frame(CREATE1, [(6, data)])
    corrupted = bytearray(codec.encode_frame(CREATE1, [(6, bytes(52))]))
    corrupted[20] ^= 0x40  # a data byte: its header, length and id still say where it starts
    after = codec.encode_frame(CREATE1, [(6, bytes(8) + bytes([7]) + bytes(43))])
    parser = StreamParser(layout)
    got = [v["unused_15"] for v in parser.feed(after + ambiguous + bytes(corrupted) + after)]
    assert got == [7, data[8], 7]
    assert parser.stats.frames_bad == 1 and parser.stats.checksum_errors == 1


@pytest.mark.parametrize("seed", range(6))
def test_a_whole_frame_read_on_its_own_decodes_as_the_general_path_would(seed: int) -> None:
    """feed() of exactly one frame into an empty parser skips the search; with faults and
    every chunking it must return the same frames and counters as the general path."""
    rng = random.Random(seed)
    frames = _frames(200, seed)
    stream = bytearray()
    for frame, _ in frames:
        frame = bytearray(frame)
        fault = rng.random()
        if fault < 0.05:
            del frame[rng.randrange(len(frame))]
        elif fault < 0.1:
            frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
        elif fault < 0.12:
            frame[-1] = 19  # a checksum byte of 19: the shifted-frame hazard
        stream += frame
    fast = StreamParser(FrameLayout(CREATE1, IDS))
    general_layout = FrameLayout(CREATE1, IDS)
    general_layout.decode_if_frame = lambda frame: None  # type: ignore[method-assign]
    general = StreamParser(general_layout)
    length = fast.layout.length
    i = 0
    while i < len(stream):
        step = length if rng.random() < 0.8 else rng.randrange(1, 2 * length)
        chunk = bytes(stream[i:i + step])
        assert [dict(v) for v in fast.feed(chunk)] == [dict(v) for v in general.feed(chunk)]
        i += step
    assert fast.stats == general.stats and fast.pending == general.pending
    assert fast.stats.frames_ok > 150
