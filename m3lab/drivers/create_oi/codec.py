"""Sans-I/O codec of the iRobot Create Open Interface: commands to bytes, sensor bytes to values.

Everything here is in the device's own units (mm/s, mm, 1/64 s), as on the wire; the device
class converts from SI at its edge. No port is touched, so the simulator, the fuzz tests and
the driver share this code.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum

from m3lab.drivers.create_oi.models import ModelSpec
from m3lab.drivers.create_oi.packets import VALID_RANGES
from m3lab.errors import M3labError, ProtocolError


class CommandRangeError(M3labError, ValueError):
    """A command argument is outside the range the OI spec allows."""


class Opcode(IntEnum):
    RESET = 7  # Create 2 only
    START = 128
    BAUD = 129
    CONTROL = 130
    SAFE = 131
    FULL = 132
    DRIVE = 137
    LEDS = 139
    SONG = 140
    PLAY = 141
    SENSORS = 142
    DRIVE_DIRECT = 145
    STREAM = 148
    QUERY_LIST = 149
    PAUSE_RESUME_STREAM = 150
    STOP = 173  # Create 2 only


BAUD_CODES: dict[int, int] = {
    rate: code
    for code, rate in enumerate((300, 600, 1200, 2400, 4800, 9600, 14400, 19200, 28800, 38400, 57600, 115200))
}

# The special radii of Drive, as signed 16-bit values.
RADIUS_STRAIGHT = -32768  # 0x8000; 0x7FFF also means straight
RADIUS_STRAIGHT_ALT = 32767
RADIUS_SPIN_CW = -1  # 0xFFFF
RADIUS_SPIN_CCW = 1  # 0x0001
MAX_VELOCITY_MM_S = 500
MAX_RADIUS_MM = 2000

STREAM_HEADER = 19
_WORD = struct.Struct(">hh")


def _check(name: str, value: int, low: int, high: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise CommandRangeError(f"{name} {value!r} is outside {low}..{high}")
    return value


def start() -> bytes:
    """Start the OI; from any mode this enters Passive."""
    return bytes([Opcode.START])


passive = start


def safe() -> bytes:
    return bytes([Opcode.SAFE])


def full() -> bytes:
    return bytes([Opcode.FULL])


def reset(model: ModelSpec) -> bytes:
    """Create 2 only: reboot the robot, as if its battery were re-seated; the OI is then off."""
    return _create2_only(model, Opcode.RESET, "Reset")


def stop_oi(model: ModelSpec) -> bytes:
    """Create 2 only: stop the OI (all streams stop; the robot no longer answers commands)."""
    return _create2_only(model, Opcode.STOP, "Stop")


def _create2_only(model: ModelSpec, opcode: Opcode, name: str) -> bytes:
    if model.name != "create2":
        raise CommandRangeError(f"{name} (opcode {int(opcode)}) exists only on the Create 2, not on the {model.name}")
    return bytes([opcode])


def baud(rate: int) -> bytes:
    if rate not in BAUD_CODES:
        raise CommandRangeError(f"baud rate {rate} is not one of {sorted(BAUD_CODES)}")
    return bytes([Opcode.BAUD, BAUD_CODES[rate]])


def drive(velocity_mm_s: int, radius_mm: int) -> bytes:
    """Drive: velocity is the mean of the wheels; positive radius turns left; see the RADIUS_ constants."""
    _check("velocity_mm_s", velocity_mm_s, -MAX_VELOCITY_MM_S, MAX_VELOCITY_MM_S)
    if radius_mm not in (RADIUS_STRAIGHT, RADIUS_STRAIGHT_ALT):
        _check("radius_mm", radius_mm, -MAX_RADIUS_MM, MAX_RADIUS_MM)
    return bytes([Opcode.DRIVE]) + _WORD.pack(velocity_mm_s, radius_mm)


def drive_straight(velocity_mm_s: int) -> bytes:
    return drive(velocity_mm_s, RADIUS_STRAIGHT)


def spin(velocity_mm_s: int, clockwise: bool) -> bytes:
    """Turn in place, each wheel at `velocity_mm_s`."""
    return drive(velocity_mm_s, RADIUS_SPIN_CW if clockwise else RADIUS_SPIN_CCW)


def drive_direct(right_mm_s: int, left_mm_s: int) -> bytes:
    """Drive Direct sends the right wheel first."""
    _check("right_mm_s", right_mm_s, -MAX_VELOCITY_MM_S, MAX_VELOCITY_MM_S)
    _check("left_mm_s", left_mm_s, -MAX_VELOCITY_MM_S, MAX_VELOCITY_MM_S)
    return bytes([Opcode.DRIVE_DIRECT]) + _WORD.pack(right_mm_s, left_mm_s)


def leds(led_bits: int, power_color: int, power_intensity: int) -> bytes:
    """LEDs: the model's bits (ModelSpec.led_bits), power colour 0 green..255 red, intensity 0..255."""
    _check("led_bits", led_bits, 0, 255)
    _check("power_color", power_color, 0, 255)
    _check("power_intensity", power_intensity, 0, 255)
    return bytes([Opcode.LEDS, led_bits, power_color, power_intensity])


def song(model: ModelSpec, number: int, notes: Sequence[tuple[int, int]]) -> bytes:
    """Define a song: notes are (MIDI note 31..127, duration in 1/64 s 0..255), at most 16."""
    _check("song number", number, 0, model.song_slots - 1)
    _check("song length", len(notes), 1, 16)
    out = bytearray([Opcode.SONG, number, len(notes)])
    for note, duration in notes:
        out += bytes([_check("note", note, 31, 127), _check("duration_64th_s", duration, 0, 255)])
    return bytes(out)


def play(model: ModelSpec, number: int) -> bytes:
    return bytes([Opcode.PLAY, _check("song number", number, 0, model.song_slots - 1)])


def _packet_ids(model: ModelSpec, ids: Sequence[int]) -> bytes:
    for pid in ids:
        if not model.is_known(pid):
            raise CommandRangeError(f"packet id {pid} is not a {model.name} sensor packet")
    return bytes(ids)


def sensors(model: ModelSpec, packet_id: int) -> bytes:
    return bytes([Opcode.SENSORS]) + _packet_ids(model, [packet_id])


def query_list(model: ModelSpec, ids: Sequence[int]) -> bytes:
    _check("number of packets", len(ids), 1, 255)
    return bytes([Opcode.QUERY_LIST, len(ids)]) + _packet_ids(model, ids)


def stream(model: ModelSpec, ids: Sequence[int]) -> bytes:
    _check("number of packets", len(ids), 1, 255)
    return bytes([Opcode.STREAM, len(ids)]) + _packet_ids(model, ids)


def pause_stream() -> bytes:
    return bytes([Opcode.PAUSE_RESUME_STREAM, 0])


def resume_stream() -> bytes:
    return bytes([Opcode.PAUSE_RESUME_STREAM, 1])


# Bytes after the opcode, for the commands this driver sends; None means variable length.
COMMAND_ARGS: dict[int, int | None] = {
    Opcode.RESET: 0, Opcode.START: 0, Opcode.BAUD: 1, Opcode.CONTROL: 0, Opcode.SAFE: 0, Opcode.FULL: 0,
    Opcode.DRIVE: 4, Opcode.LEDS: 3, Opcode.SONG: None, Opcode.PLAY: 1, Opcode.SENSORS: 1,
    Opcode.DRIVE_DIRECT: 4, Opcode.STREAM: None, Opcode.QUERY_LIST: None, Opcode.PAUSE_RESUME_STREAM: 1,
    Opcode.STOP: 0,
}


def command_length(buf: bytes | bytearray) -> int | None:
    """Length of the command at the start of `buf`, None until enough bytes say; unknown opcodes are 1."""
    if not buf:
        return None
    opcode = buf[0]
    if opcode not in COMMAND_ARGS:
        return 1
    fixed = COMMAND_ARGS[opcode]
    if fixed is not None:
        return 1 + fixed
    if opcode == Opcode.SONG:
        return None if len(buf) < 3 else 3 + 2 * buf[2]
    return None if len(buf) < 2 else 2 + buf[1]


class SensorValues(Mapping[str, int]):
    """Decoded packets by device-unit name, a read-only view on the unpacked tuple.

    Building a dict of 52 names for every frame would cost more than the whole decode, so a
    frame keeps its tuple and a name-to-index map shared by every frame of the same layout.
    """

    __slots__ = ("_index", "_raw")

    def __init__(self, index: Mapping[str, int], raw: tuple[int, ...]) -> None:
        self._index = index
        self._raw = raw

    def __getitem__(self, name: str) -> int:
        return self._raw[self._index[name]]

    def __iter__(self) -> Iterator[str]:
        return iter(self._index)

    def __len__(self) -> int:
        return len(self._index)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __repr__(self) -> str:
        return f"SensorValues({dict(self)!r})"


@dataclass(frozen=True)
class Layout:
    """The byte layout of the values of a packet list, with its struct format compiled once.

    `names[i]` is the device-unit name of `values[i]`; `ids` are the requested ids (a group
    id stands for its members).
    """

    model: ModelSpec
    ids: tuple[int, ...]
    names: tuple[str, ...]
    data: struct.Struct

    @classmethod
    def of(cls, model: ModelSpec, ids: Sequence[int]) -> Layout:
        _packet_ids(model, ids)
        members = [model.packets[p] for pid in ids for p in model.members(pid)]
        fmt = ">" + "".join(p.fmt for p in members)
        return cls(model, tuple(ids), tuple(p.name for p in members), struct.Struct(fmt))

    @property
    def size(self) -> int:
        return self.data.size

    def decode(self, data: bytes | bytearray) -> SensorValues:
        """Decode a bare reply to Sensors (142) or Query List (149). It carries no checksum: its
        length and the values' ranges (`VALID_RANGES`) are the checks there are."""
        if len(data) != self.data.size:
            raise ProtocolError(f"sensor reply for packets {list(self.ids)} has {len(data)} bytes, expected {self.data.size}")
        raw = self.data.unpack(data)
        bad = out_of_range(range_checks(self.names, range(len(self.names))), raw)
        if bad is not None:
            raise ProtocolError(f"sensor reply for packets {list(self.ids)}: {bad}")
        return SensorValues({n: i for i, n in enumerate(self.names)}, raw)


def range_checks(names: Sequence[str], indices: Iterable[int]) -> tuple[tuple[int, int, int, str], ...]:
    """(tuple index, lowest, highest, name) for each value whose range the OI restricts."""
    return tuple((i, *VALID_RANGES[n], n) for n, i in zip(names, indices) if n in VALID_RANGES)


def out_of_range(checks: tuple[tuple[int, int, int, str], ...], raw: tuple[int, ...]) -> str | None:
    """What is out of its range in an unpacked reply, or None."""
    for i, lo, hi, name in checks:
        if not lo <= raw[i] <= hi:
            return f"{name} = {raw[i]} is outside {lo}..{hi}"
    return None


class FrameLayout:
    """A stream frame `[19][N]([id][data])…[checksum]` for one packet list, checked and decoded in one unpack."""

    def __init__(self, model: ModelSpec, ids: Sequence[int]) -> None:
        self.layout = Layout.of(model, ids)
        fmt = ">BB"
        id_positions: list[int] = []  # (byte offset) of each packet id in the frame
        value_indices: list[int] = []  # tuple index of each value in the unpacked frame
        offset, index = 2, 2
        for pid in ids:
            id_positions.append(offset)
            fmt += "B"
            offset += 1
            index += 1
            for member in model.members(pid):
                packet = model.packets[member]
                fmt += packet.fmt
                offset += packet.size
                value_indices.append(index)
                index += 1
        fmt += "B"
        self.frame = struct.Struct(fmt)
        self.length = self.frame.size
        self.body_length = self.length - 3
        if self.body_length > 255:
            raise CommandRangeError(f"a stream of packets {list(ids)} needs {self.body_length} bytes, more than 255")
        self.header = bytes([STREAM_HEADER, self.body_length])
        self.id_checks = tuple(zip(id_positions, ids))
        self.names = self.layout.names
        self.index: Mapping[str, int] = dict(zip(self.names, value_indices))
        # header, length and ids as they sit in the unpacked tuple (ids are single bytes, 'B')
        id_indices = [2 + k + sum(len(model.members(pid)) for pid in ids[:k]) for k in range(len(ids))]
        self._structure = operator.itemgetter(0, 1, *id_indices)
        self._expected = (STREAM_HEADER, self.body_length, *ids)
        self._ranges = range_checks(self.names, value_indices)
        self.range_errors = 0  # frames whose sum was right but a value out of its range

    def in_range(self, raw: tuple[int, ...]) -> bool:
        """Are the values of an unpacked frame within what the OI allows? (counted when not)"""
        for i, lo, hi, _ in self._ranges:
            if not lo <= raw[i] <= hi:
                self.range_errors += 1
                return False
        return True

    def is_frame_at(self, buf: bytes | bytearray, i: int) -> bool:
        """True when `buf[i:i+length]` has this layout's header and ids and a zero checksum."""
        if buf[i] != STREAM_HEADER or buf[i + 1] != self.body_length:
            return False
        for pos, pid in self.id_checks:
            if buf[i + pos] != pid:
                return False
        return sum(buf[i : i + self.length]) & 0xFF == 0 and self.in_range(self.frame.unpack_from(buf, i))

    def has_structure_at(self, buf: bytes | bytearray, i: int) -> bool:
        """Header and ids match (used to tell a checksum error from bytes that are no frame at all)."""
        return buf[i + 1] == self.body_length and all(buf[i + pos] == pid for pos, pid in self.id_checks)

    def decode_if_frame(self, frame: bytes | bytearray) -> SensorValues | None:
        """`frame` (exactly `length` bytes) decoded if it is one of this layout (is_frame_at), else None."""
        raw = self.frame.unpack(frame)
        if self._structure(raw) != self._expected or sum(frame) & 0xFF or not self.in_range(raw):
            return None
        return SensorValues(self.index, raw)

    def decode_at(self, buf: bytes | bytearray, i: int) -> SensorValues:
        return SensorValues(self.index, self.frame.unpack_from(buf, i))

    def decode(self, frame: bytes | bytearray) -> SensorValues:
        """Check and decode one whole frame; anything else is a ProtocolError."""
        if len(frame) != self.length:
            raise ProtocolError(f"stream frame has {len(frame)} bytes, expected {self.length}")
        if frame[0] != STREAM_HEADER:
            raise ProtocolError(f"stream frame starts with {frame[0]}, expected {STREAM_HEADER}")
        if not self.has_structure_at(frame, 0):
            raise ProtocolError(f"stream frame does not carry packets {list(self.layout.ids)} with N={self.body_length}")
        if sum(frame) & 0xFF:
            raise ProtocolError(f"stream frame checksum error: bytes sum to {sum(frame) & 0xFF} mod 256, expected 0")
        bad = out_of_range(self._ranges, self.frame.unpack(frame))
        if bad is not None:
            raise ProtocolError(f"stream frame: {bad}")
        return self.decode_at(frame, 0)


def encode_frame(model: ModelSpec, values_by_id: Sequence[tuple[int, bytes]]) -> bytes:
    """Build a stream frame from (requested id, its data bytes); the simulator sends these."""
    body = b"".join(bytes([pid]) + data for pid, data in values_by_id)
    if len(body) > 255:
        raise CommandRangeError(f"stream frame body of {len(body)} bytes is more than 255")
    frame = bytes([STREAM_HEADER, len(body)]) + body
    return frame + bytes([(-sum(frame)) & 0xFF])


def decode_stream_body(model: ModelSpec, body: bytes | bytearray) -> dict[str, int]:
    """Decode a frame body of any packet list by walking its id/data pairs (slow path, for tools)."""
    values: dict[str, int] = {}
    i = 0
    while i < len(body):
        pid = body[i]
        if not model.is_known(pid):
            raise ProtocolError(f"stream frame names unknown packet id {pid} at body offset {i}")
        layout = Layout.of(model, [pid])
        chunk = body[i + 1 : i + 1 + layout.size]
        if len(chunk) != layout.size:
            raise ProtocolError(f"stream frame ends inside packet {pid} at body offset {i}")
        values.update(layout.decode(chunk))
        i += 1 + layout.size
    return values


def to_si(model: ModelSpec, values: Mapping[str, int]) -> dict[str, float]:
    """Device-unit values to SI names and values (metres, radians, volts, amperes, ampere-hours)."""
    by_name = {p.name: p for p in model.packets.values()}
    return {by_name[n].si_name: v * by_name[n].si_scale for n, v in values.items()}
