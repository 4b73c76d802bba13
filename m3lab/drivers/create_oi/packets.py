"""The Open Interface sensor packets of the Create 1 and the Create 2, declared as data.

Each row gives the packet id, its snake_case name in the device's own unit (what a person
compares against the datasheet), its struct format (size and sign, big-endian on the wire),
and the name and scale of its SI value. The group packets are the id ranges the OI spec
lists; their sizes follow from the rows, so a table typo shows up as a wrong group size.
Battery quantities stay in the units of ROS's BatteryState (V, A, Ah, degrees Celsius).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

MM = 1e-3
DEG = math.pi / 180.0


@dataclass(frozen=True, slots=True)
class Packet:
    """One sensor packet: `raw * si_scale` is its value under `si_name`."""

    id: int
    name: str
    fmt: str
    si_name: str
    si_scale: float

    @property
    def size(self) -> int:
        return struct.calcsize(">" + self.fmt)

    @property
    def signed(self) -> bool:
        return self.fmt.islower()


# id, device-unit name, struct format (B/b one byte, H/h two bytes; lower case is signed), SI name, SI scale
_COMMON_ROWS: tuple[tuple[int, str, str, str | None, float], ...] = (
    (7, "bumps_wheel_drops", "B", None, 1.0),
    (8, "wall", "B", None, 1.0),
    (9, "cliff_left", "B", None, 1.0),
    (10, "cliff_front_left", "B", None, 1.0),
    (11, "cliff_front_right", "B", None, 1.0),
    (12, "cliff_right", "B", None, 1.0),
    (13, "virtual_wall", "B", None, 1.0),
    (14, "overcurrents", "B", None, 1.0),
    (15, "unused_15", "B", None, 1.0),
    (16, "unused_16", "B", None, 1.0),
    (17, "infrared_character", "B", None, 1.0),
    (18, "buttons", "B", None, 1.0),
    (19, "distance_mm", "h", "distance_m", MM),
    (20, "angle_deg", "h", "angle_rad", DEG),
    (21, "charging_state", "B", None, 1.0),
    (22, "voltage_mv", "H", "voltage_v", 1e-3),
    (23, "current_ma", "h", "current_a", 1e-3),
    (24, "battery_temperature_c", "b", None, 1.0),
    (25, "battery_charge_mah", "H", "battery_charge_ah", 1e-3),
    (26, "battery_capacity_mah", "H", "battery_capacity_ah", 1e-3),
    (27, "wall_signal", "H", None, 1.0),
    (28, "cliff_left_signal", "H", None, 1.0),
    (29, "cliff_front_left_signal", "H", None, 1.0),
    (30, "cliff_front_right_signal", "H", None, 1.0),
    (31, "cliff_right_signal", "H", None, 1.0),
    (32, "cargo_bay_digital_inputs", "B", None, 1.0),
    (33, "cargo_bay_analog_signal", "H", None, 1.0),
    (34, "charging_sources_available", "B", None, 1.0),
    (35, "oi_mode", "B", None, 1.0),
    (36, "song_number", "B", None, 1.0),
    (37, "song_playing", "B", None, 1.0),
    (38, "number_of_stream_packets", "B", None, 1.0),
    (39, "requested_velocity_mm_s", "h", "requested_velocity_m_s", MM),
    (40, "requested_radius_mm", "h", "requested_radius_m", MM),
    (41, "requested_right_velocity_mm_s", "h", "requested_right_velocity_m_s", MM),
    (42, "requested_left_velocity_mm_s", "h", "requested_left_velocity_m_s", MM),
)

# The Create 2 (Roomba 600 OI) renames a few of the Create 1's packets and adds 43-58.
_CREATE2_RENAMES = {14: "wheel_overcurrents", 15: "dirt_detect", 32: "unused_32", 33: "unused_33"}
_CREATE2_ROWS: tuple[tuple[int, str, str, str | None, float], ...] = (
    (43, "left_encoder_counts", "h", None, 1.0),
    (44, "right_encoder_counts", "h", None, 1.0),
    (45, "light_bumper", "B", None, 1.0),
    (46, "light_bump_left_signal", "H", None, 1.0),
    (47, "light_bump_front_left_signal", "H", None, 1.0),
    (48, "light_bump_center_left_signal", "H", None, 1.0),
    (49, "light_bump_center_right_signal", "H", None, 1.0),
    (50, "light_bump_front_right_signal", "H", None, 1.0),
    (51, "light_bump_right_signal", "H", None, 1.0),
    (52, "infrared_character_left", "B", None, 1.0),
    (53, "infrared_character_right", "B", None, 1.0),
    (54, "left_motor_current_ma", "h", "left_motor_current_a", 1e-3),
    (55, "right_motor_current_ma", "h", "right_motor_current_a", 1e-3),
    (56, "main_brush_motor_current_ma", "h", "main_brush_motor_current_a", 1e-3),
    (57, "side_brush_motor_current_ma", "h", "side_brush_motor_current_a", 1e-3),
    (58, "stasis", "B", None, 1.0),
)

# Group packet id -> the single packet ids it stands for, in wire order.
_COMMON_GROUPS: dict[int, range] = {
    0: range(7, 27),
    1: range(7, 17),
    2: range(17, 21),
    3: range(21, 27),
    4: range(27, 35),
    5: range(35, 43),
    6: range(7, 43),
}
_CREATE2_GROUPS: dict[int, range] = {100: range(7, 59), 101: range(43, 59), 106: range(46, 52), 107: range(54, 59)}


def _table(rows: Iterable[tuple[int, str, str, str | None, float]], renames: Mapping[int, str]) -> dict[int, Packet]:
    table: dict[int, Packet] = {}
    for pid, name, fmt, si_name, scale in rows:
        name = renames.get(pid, name)
        table[pid] = Packet(pid, name, fmt, si_name or name, scale)
    return table


CREATE1_PACKETS: Mapping[int, Packet] = _table(_COMMON_ROWS, {})
CREATE2_PACKETS: Mapping[int, Packet] = _table(_COMMON_ROWS + _CREATE2_ROWS, _CREATE2_RENAMES)
CREATE1_GROUPS: Mapping[int, tuple[int, ...]] = {g: tuple(r) for g, r in _COMMON_GROUPS.items()}
CREATE2_GROUPS: Mapping[int, tuple[int, ...]] = {g: tuple(r) for g, r in (_COMMON_GROUPS | _CREATE2_GROUPS).items()}

# The values the OI specification allows, by device-unit name (packets not named take any value
# their size holds). The replies to Sensors (142) and Query List (149) carry no checksum, and an
# 8-bit stream sum lets some damaged frames through, so a value outside these is a damaged reply.
VALID_RANGES: Mapping[str, tuple[int, int]] = {
    "bumps_wheel_drops": (0, 31), "wall": (0, 1), "cliff_left": (0, 1), "cliff_front_left": (0, 1),
    "cliff_front_right": (0, 1), "cliff_right": (0, 1), "virtual_wall": (0, 1), "overcurrents": (0, 31),
    "wheel_overcurrents": (0, 31), "charging_state": (0, 5), "wall_signal": (0, 4095),
    "cliff_left_signal": (0, 4095), "cliff_front_left_signal": (0, 4095), "cliff_front_right_signal": (0, 4095),
    "cliff_right_signal": (0, 4095), "cargo_bay_digital_inputs": (0, 31), "cargo_bay_analog_signal": (0, 1023),
    "charging_sources_available": (0, 3), "oi_mode": (0, 3), "song_number": (0, 15), "song_playing": (0, 1),
    "requested_velocity_mm_s": (-500, 500), "light_bumper": (0, 63),
    "light_bump_left_signal": (0, 4095), "light_bump_front_left_signal": (0, 4095),
    "light_bump_center_left_signal": (0, 4095), "light_bump_center_right_signal": (0, 4095),
    "light_bump_front_right_signal": (0, 4095), "light_bump_right_signal": (0, 4095), "stasis": (0, 3),
}
