"""A simulated iRobot Create 1 or Create 2 that speaks the Open Interface on a pty.

It parses OI commands, keeps the OI mode, ramps its wheels toward the requested speeds at a
finite acceleration, integrates them into a true pose, and answers Sensors, Query List and
the 15 ms stream. Like the real Create 1, its angle packet rounds each read to whole degrees
and drops the fraction, so the odometry fix is tested against the fault it fixes. The
Create 2's encoder counters are 16-bit and wrap; `encoder_start` puts them near the wrap.
"""

from __future__ import annotations

import argparse
import math
import struct
from collections.abc import Iterable

from m3lab.cli.argtypes import bounded, positive_float
from m3lab.drivers.create_oi import codec
from m3lab.drivers.create_oi.codec import Opcode
from m3lab.drivers.create_oi.models import ModelSpec, model_spec

FRAME_PERIOD_S = 0.015
SUBSTEP_S = 0.001
MODES = {"off": 0, "passive": 1, "safe": 2, "full": 3}

# Values of the packets the simulation does not compute: a healthy robot on the floor.
_STATIC_SENSORS: dict[str, int] = {
    "infrared_character": 255,
    "charging_state": 0,
    "voltage_mv": 15200,
    "battery_temperature_c": 24,
    "battery_capacity_mah": 2700,
    "cliff_left_signal": 1024,
    "cliff_front_left_signal": 980,
    "cliff_front_right_signal": 1010,
    "cliff_right_signal": 1001,
    "infrared_character_left": 255,
    "infrared_character_right": 255,
}
_IDLE_CURRENT_MA = 180
_MOTOR_CURRENT_MA_PER_MM_S = 1.2


def _round_half_away(x: float) -> int:
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


def _clip(value: int, fmt: str) -> int:
    bits = 8 * struct.calcsize(">" + fmt)
    low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if fmt.islower() else (0, (1 << bits) - 1)
    return min(max(value, low), high)


class FakeCreate:
    """The device model: `feed(bytes, now)` answers commands, `tick(now)` streams frames."""

    def __init__(self, model: ModelSpec | str = "create1", accel_mm_s2: float = 1500.0, encoder_start: int = 0,
                 angle_drops_fraction: bool | None = None, speedup: float = 1.0) -> None:
        """`speedup`: the Create's own time runs this many times faster than real time (a simulated
        lab's --wheel-speedup): the wheels cover K times the distance, and the stream sends a frame
        every 15 ms of that time (15/K ms of real time), so that each frame holds as much motion as
        at 1x and the odometry, which integrates a frame as 15 ms of the commanded speeds, stays
        right. The frames keep the OI's format, so the driver is unchanged."""
        self.speedup = speedup
        self.spec = model_spec(model) if isinstance(model, str) else model
        self.accel_mm_s2 = accel_mm_s2
        self.angle_drops_fraction = self.spec.name == "create1" if angle_drops_fraction is None else angle_drops_fraction
        self.axle_mm = self.spec.axle_m * 1000.0
        self.mode = MODES["off"]
        self.requested = {"velocity": 0, "radius": 0, "right": 0, "left": 0}
        self.wheel_mm_s = [0.0, 0.0]  # actual right, left
        self.x = self.y = self.yaw = 0.0  # the truth, REP-103, metres and radians
        self.sensors: dict[str, int] = dict(_STATIC_SENSORS)
        self.charge_mah = 2500.0
        self.leds = (0, 0, 0)
        self.songs: dict[int, bytes] = {}
        self.song_number = 0
        self.baudrate = self.spec.baudrate
        self.received: list[bytes] = []  # every command, for tests of what the driver sent
        self.frames_sent = 0
        self._distance_mm = 0.0
        self._angle_deg = 0.0
        self._encoders = [float(encoder_start), float(encoder_start)]  # left, right
        self._stream_ids: list[int] = []
        self._streaming = False
        self._next_frame: float | None = None
        self._t: float | None = None
        self._rx = bytearray()
        self._computed = {
            "oi_mode": lambda: self.mode,
            "battery_charge_mah": lambda: int(self.charge_mah),
            "song_number": lambda: self.song_number,
            "number_of_stream_packets": lambda: len(self._stream_ids),
            "requested_velocity_mm_s": lambda: self.requested["velocity"],
            "requested_radius_mm": lambda: self.requested["radius"],
            "requested_right_velocity_mm_s": lambda: self.requested["right"],
            "requested_left_velocity_mm_s": lambda: self.requested["left"],
        }

    # -- DeviceModel ---------------------------------------------------------------------------
    def feed(self, data: bytes, now: float) -> bytes:
        out = bytearray(self._due_frames(now))
        self._advance(now)
        self._rx += data
        while True:
            n = codec.command_length(self._rx)
            if n is None or len(self._rx) < n:
                break
            command = bytes(self._rx[:n])
            del self._rx[:n]
            out += self._execute(command, now)
        return bytes(out)

    def tick(self, now: float) -> bytes:
        out = self._due_frames(now)
        self._advance(now)
        return out

    # -- the truth, for tests and benchmarks (drivers never see it) -----------------------------
    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw

    def set_sensor(self, name: str, value: int) -> None:
        if name not in {p.name for p in self.spec.packets.values()}:
            raise KeyError(name)
        self.sensors[name] = value

    # -- commands -------------------------------------------------------------------------------
    def _execute(self, command: bytes, now: float) -> bytes:
        self.received.append(command)
        op, args = command[0], command[1:]
        if op == Opcode.START:
            self.mode = MODES["passive"]
            self._set_wheels(0, 0)
            return b""
        if self.mode == MODES["off"]:
            return b""  # the OI ignores everything until Start
        if self.spec.name == "create2" and op in (Opcode.RESET, Opcode.STOP):
            self.mode = MODES["off"]
            self._set_wheels(0, 0)
            self._streaming = False
            return b""
        if op == Opcode.BAUD:
            self.baudrate = {code: rate for rate, code in codec.BAUD_CODES.items()}.get(args[0], self.baudrate)
        elif op in (Opcode.SAFE, Opcode.CONTROL):
            self.mode = MODES["safe"]
        elif op == Opcode.FULL:
            self.mode = MODES["full"]
        elif op == Opcode.DRIVE and self.mode >= MODES["safe"]:
            velocity, radius = struct.unpack(">hh", args)
            self.requested["velocity"], self.requested["radius"] = velocity, radius
            self._set_wheels(*self._wheels_for(velocity, radius))
        elif op == Opcode.DRIVE_DIRECT and self.mode >= MODES["safe"]:
            self._set_wheels(*struct.unpack(">hh", args))
        elif op == Opcode.LEDS:
            self.leds = (args[0], args[1], args[2])
        elif op == Opcode.SONG and args[0] < self.spec.song_slots:
            self.songs[args[0]] = bytes(args[2:])
        elif op == Opcode.PLAY and self.mode >= MODES["safe"] and args[0] in self.songs:
            self.song_number = args[0]
        elif op == Opcode.SENSORS:
            return self._data([args[0]])
        elif op == Opcode.QUERY_LIST:
            return self._data(args[1:])
        elif op == Opcode.STREAM:
            ids = list(args[1:])
            if all(self.spec.is_known(p) for p in ids):
                self._stream_ids = ids
                self._streaming = bool(ids)
                self._next_frame = now
                return self._due_frames(now)
        elif op == Opcode.PAUSE_RESUME_STREAM:
            self._streaming = bool(args[0]) and bool(self._stream_ids)
            self._next_frame = now
            return self._due_frames(now)
        return b""

    def _wheels_for(self, velocity: int, radius: int) -> tuple[float, float]:
        if radius in (codec.RADIUS_STRAIGHT, codec.RADIUS_STRAIGHT_ALT):
            return velocity, velocity
        if radius == codec.RADIUS_SPIN_CW:
            return -velocity, velocity
        if radius == codec.RADIUS_SPIN_CCW:
            return velocity, -velocity
        half = self.axle_mm / 2.0
        return velocity * (radius + half) / radius, velocity * (radius - half) / radius

    def _set_wheels(self, right: float, left: float) -> None:
        self.requested["right"], self.requested["left"] = int(round(right)), int(round(left))

    # -- physics --------------------------------------------------------------------------------
    def _advance(self, t: float) -> None:
        if self._t is None:
            self._t = t
        while self._t < t:
            h = min(SUBSTEP_S, t - self._t)
            self._step(h * self.speedup)
            self._t += h

    def _step(self, h: float) -> None:
        dv = self.accel_mm_s2 * h
        for i, target in enumerate((self.requested["right"], self.requested["left"])):
            self.wheel_mm_s[i] += min(max(target - self.wheel_mm_s[i], -dv), dv)
        right, left = self.wheel_mm_s
        ds_mm = (right + left) / 2.0 * h
        dtheta = (right - left) / self.axle_mm * h
        mid = self.yaw + dtheta / 2.0
        self.x += ds_mm * 1e-3 * math.cos(mid)
        self.y += ds_mm * 1e-3 * math.sin(mid)
        self.yaw = math.atan2(math.sin(self.yaw + dtheta), math.cos(self.yaw + dtheta))
        self._distance_mm += ds_mm
        self._angle_deg += math.degrees(dtheta)
        if self.spec.encoder_mm_per_count:
            self._encoders[0] += left * h / self.spec.encoder_mm_per_count
            self._encoders[1] += right * h / self.spec.encoder_mm_per_count
        current = _IDLE_CURRENT_MA + _MOTOR_CURRENT_MA_PER_MM_S * (abs(right) + abs(left))
        self.charge_mah = max(0.0, self.charge_mah - current * h / 3600.0)
        self.sensors["current_ma"] = -int(current)

    # -- sensor data ----------------------------------------------------------------------------
    @property
    def frame_period_s(self) -> float:
        """Real seconds between two stream frames: the OI's 15 ms of the Create's own time."""
        return FRAME_PERIOD_S / self.speedup

    def _due_frames(self, now: float) -> bytes:
        out = bytearray()
        while self._streaming and self._next_frame is not None and self._next_frame <= now:
            self._advance(self._next_frame)  # each frame holds exactly one period of motion
            out += codec.encode_frame(self.spec, [(pid, self._data([pid])) for pid in self._stream_ids])
            self.frames_sent += 1
            self._next_frame += self.frame_period_s
        return bytes(out)

    def _data(self, ids: Iterable[int]) -> bytes:
        out = bytearray()
        for pid in ids:
            if not self.spec.is_known(pid):
                return b""  # the real OI ignores a request it cannot parse
            for member in self.spec.members(pid):
                packet = self.spec.packets[member]
                out += struct.pack(">" + packet.fmt, _clip(self._value(packet.name), packet.fmt))
        return bytes(out)

    def _value(self, name: str) -> int:
        if name == "distance_mm":
            reading = _round_half_away(self._distance_mm)
            self._distance_mm -= reading  # the distance keeps its remainder
            return reading
        if name == "angle_deg":
            reading = _round_half_away(self._angle_deg)
            self._angle_deg = 0.0 if self.angle_drops_fraction else self._angle_deg - reading
            return reading
        if name in ("left_encoder_counts", "right_encoder_counts"):
            counts = math.floor(self._encoders[0 if name.startswith("left") else 1])
            return ((counts + 32768) & 0xFFFF) - 32768
        computed = self._computed.get(name)
        if computed is not None:
            return computed()
        return self.sensors.get(name, 0)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", choices=("create1", "create2"), default="create1", help="which Create to simulate")
    parser.add_argument("--accel-mm-s2", type=positive_float, default=1500.0, help="wheel acceleration limit, mm/s^2")
    parser.add_argument("--encoder-start", type=bounded(int, lo=0, hi=65535), default=0,
                        help="initial Create 2 encoder count (near 32767 to exercise the wrap)")


def build_model(args: argparse.Namespace) -> FakeCreate:
    return FakeCreate(args.model, accel_mm_s2=args.accel_mm_s2, encoder_start=args.encoder_start)
