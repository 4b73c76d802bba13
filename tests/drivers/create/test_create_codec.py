"""Golden tests of the Create OI codec: the spec's examples (../shared/field-notes.md) byte for byte."""

from __future__ import annotations

import math

import pytest

from m3lab.drivers.create_oi import codec
from m3lab.drivers.create_oi.codec import CommandRangeError, FrameLayout, Layout
from m3lab.drivers.create_oi.models import CREATE1, CREATE2, model_spec
from m3lab.errors import ConfigError, M3labError, ProtocolError


def test_drive_reverse_200_at_500_mm_radius_is_the_spec_example() -> None:
    assert list(codec.drive(-200, 500)) == [137, 255, 56, 1, 244]


def test_special_radii_are_0x8000_straight_0xffff_clockwise_0x0001_counter_clockwise() -> None:
    assert codec.drive_straight(200) == bytes([137, 0, 200, 0x80, 0x00])
    assert codec.drive(200, codec.RADIUS_STRAIGHT_ALT) == bytes([137, 0, 200, 0x7F, 0xFF])
    assert codec.spin(100, clockwise=True) == bytes([137, 0, 100, 0xFF, 0xFF])
    assert codec.spin(100, clockwise=False) == bytes([137, 0, 100, 0x00, 0x01])


def test_drive_direct_sends_the_right_wheel_first() -> None:
    assert codec.drive_direct(right_mm_s=100, left_mm_s=-100) == bytes([145, 0, 100, 0xFF, 0x9C])


def test_mode_and_stream_control_opcodes() -> None:
    assert codec.start() == codec.passive() == bytes([128])
    assert codec.safe() == bytes([131])
    assert codec.full() == bytes([132])
    assert codec.pause_stream() == bytes([150, 0])
    assert codec.resume_stream() == bytes([150, 1])


def test_baud_codes_10_is_57600_and_11_is_115200() -> None:
    assert codec.baud(57600) == bytes([129, 10])
    assert codec.baud(115200) == bytes([129, 11])
    assert codec.baud(300) == bytes([129, 0])
    with pytest.raises(CommandRangeError, match="9601"):
        codec.baud(9601)


def test_stream_query_and_sensors_commands() -> None:
    assert codec.stream(CREATE1, [29, 13]) == bytes([148, 2, 29, 13])
    assert codec.query_list(CREATE1, [29, 13]) == bytes([149, 2, 29, 13])
    assert codec.sensors(CREATE1, 7) == bytes([142, 7])
    with pytest.raises(CommandRangeError, match="43"):
        codec.sensors(CREATE1, 43)  # encoder counts exist only on the Create 2
    assert codec.sensors(CREATE2, 43) == bytes([142, 43])


def test_stream_29_13_frame_is_the_spec_example() -> None:
    layout = FrameLayout(CREATE1, [29, 13])
    values = layout.decode(bytes([19, 5, 29, 2, 25, 13, 0, 163]))
    assert dict(values) == {"cliff_front_left_signal": 0x0219, "virtual_wall": 0}
    assert codec.encode_frame(CREATE1, [(29, bytes([2, 25])), (13, bytes([0]))]) == bytes([19, 5, 29, 2, 25, 13, 0, 163])


@pytest.mark.parametrize("position", range(8))
def test_any_single_corrupted_byte_of_the_spec_frame_is_a_protocol_error(position: int) -> None:
    frame = bytearray([19, 5, 29, 2, 25, 13, 0, 163])
    frame[position] ^= 0x10
    with pytest.raises(ProtocolError):
        FrameLayout(CREATE1, [29, 13]).decode(frame)


def test_leds_advance_and_power_led() -> None:
    bits = CREATE1.led_bits["advance"]
    assert codec.leds(bits, 0, 128) == bytes([139, 8, 0, 128])
    assert CREATE1.led_bits["play"] == 2
    assert CREATE2.led_bits["check_robot"] == 8


def test_song_and_play() -> None:
    notes = [(62, 12), (66, 12), (69, 12), (74, 36)]
    assert codec.song(CREATE1, 0, notes) == bytes([140, 0, 4, 62, 12, 66, 12, 69, 12, 74, 36])
    assert codec.play(CREATE1, 15) == bytes([141, 15])
    with pytest.raises(CommandRangeError):
        codec.play(CREATE2, 5)  # the Create 2 has 5 song slots
    with pytest.raises(CommandRangeError):
        codec.song(CREATE1, 0, [(30, 10)])


@pytest.mark.parametrize(
    "call",
    [lambda: codec.drive(501, 0), lambda: codec.drive(-501, 100), lambda: codec.drive(100, 2001),
     lambda: codec.drive(100, -2001), lambda: codec.drive_direct(0, 501), lambda: codec.leds(256, 0, 0)],
)
def test_out_of_range_arguments_are_refused_with_an_m3lab_error(call) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(M3labError):
        call()


def test_field_notes_packet_sizes_and_signs() -> None:
    expected = {19: (2, True), 20: (2, True), 21: (1, False), 22: (2, False), 23: (2, True), 24: (1, True),
                25: (2, False), 26: (2, False), 32: (1, False), 33: (2, False), 35: (1, False)}
    for pid in list(range(7, 19)) + list(range(34, 39)):
        expected.setdefault(pid, (1, False))
    for pid in range(27, 32):
        expected[pid] = (2, False)
    for pid in range(39, 43):
        expected[pid] = (2, True)
    for model in (CREATE1, CREATE2):
        for pid, (size, signed) in expected.items():
            packet = model.packets[pid]
            assert (packet.size, packet.signed) == (size, signed), (model.name, pid)
    assert set(CREATE1.packets) == set(range(7, 43))
    assert set(CREATE2.packets) == set(range(7, 59))


@pytest.mark.parametrize("group,size", [(0, 26), (1, 10), (2, 6), (3, 10), (4, 14), (5, 12), (6, 52)])
def test_group_sizes_follow_from_the_packet_table(group: int, size: int) -> None:
    assert CREATE1.size(group) == size
    assert CREATE2.size(group) == size


@pytest.mark.parametrize("group,size", [(100, 80), (101, 28), (106, 12), (107, 9)])
def test_create2_group_sizes(group: int, size: int) -> None:
    assert CREATE2.size(group) == size
    assert not CREATE1.is_known(group)


def test_names_carry_units_and_si_scales_convert_them() -> None:
    names = {p.name for p in CREATE1.packets.values()}
    assert {"distance_mm", "angle_deg", "voltage_mv", "current_ma", "battery_charge_mah", "battery_capacity_mah",
            "oi_mode"} <= names
    si = codec.to_si(CREATE1, {"distance_mm": -250, "angle_deg": 90, "voltage_mv": 15200})
    assert si == pytest.approx({"distance_m": -0.25, "angle_rad": math.pi / 2, "voltage_v": 15.2})


def test_encoder_distance_per_count_is_pi_72_over_508_8() -> None:
    assert CREATE2.encoder_mm_per_count == pytest.approx(0.44456, abs=1e-5)
    assert CREATE1.encoder_mm_per_count is None


def test_query_reply_decodes_big_endian_with_sign() -> None:
    layout = Layout.of(CREATE1, [19, 20, 22])
    assert dict(layout.decode(bytes([0xFF, 0x38, 0x00, 0x5A, 0x3B, 0x60]))) == {
        "distance_mm": -200, "angle_deg": 90, "voltage_mv": 15200}
    with pytest.raises(ProtocolError, match="5 bytes, expected 6"):
        layout.decode(bytes(5))


def test_group_6_frame_round_trip() -> None:
    layout = FrameLayout(CREATE1, [6])
    data = bytes(i % 2 for i in range(52))  # within every packet's range
    frame = codec.encode_frame(CREATE1, [(6, data)])
    assert len(frame) == layout.length == 56 and frame[:3] == bytes([19, 53, 6])
    assert dict(layout.decode(frame)) == dict(Layout.of(CREATE1, [6]).decode(data))


def test_a_frame_with_a_value_out_of_its_range_is_refused() -> None:
    layout = FrameLayout(CREATE1, [6])
    data = bytearray(52)
    data[40] = 7  # oi_mode (packet 35): 0..3
    frame = codec.encode_frame(CREATE1, [(6, bytes(data))])  # its checksum is right
    assert layout.decode_if_frame(frame) is None and layout.range_errors == 1
    with pytest.raises(ProtocolError, match="oi_mode = 7 is outside 0..3"):
        layout.decode(frame)
    with pytest.raises(ProtocolError, match="oi_mode = 7"):
        Layout.of(CREATE1, [35]).decode(bytes([7]))  # a Query List reply: no checksum, the range is the check


def test_command_length_knows_variable_commands() -> None:
    assert codec.command_length(bytes([137, 0])) == 5
    assert codec.command_length(bytes([148])) is None
    assert codec.command_length(bytes([148, 3])) == 5
    assert codec.command_length(bytes([140, 0, 4])) == 11
    assert codec.command_length(bytes([200])) == 1


def test_decode_stream_body_walks_id_data_pairs() -> None:
    assert codec.decode_stream_body(CREATE1, bytes([29, 2, 25, 13, 0])) == {"cliff_front_left_signal": 537,
                                                                          "virtual_wall": 0}
    with pytest.raises(ProtocolError, match="unknown packet id 99"):
        codec.decode_stream_body(CREATE1, bytes([99, 0]))


def test_unknown_model_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="create3"):
        model_spec("create3")


def test_create2_adds_reset_7_and_stop_173() -> None:
    assert codec.reset(CREATE2) == bytes([7])
    assert codec.stop_oi(CREATE2) == bytes([173])
    for call in (codec.reset, codec.stop_oi):
        with pytest.raises(CommandRangeError, match="only on the Create 2"):
            call(CREATE1)
