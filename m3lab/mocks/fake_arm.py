"""A simulated Dynamixel AX bus (the CrustCrawler arm's servos) for PtyDevice.

Each servo keeps the real AX-12A/AX-18A control table in memory and answers protocol 1.0
instructions the way the e-Manual says a servo does: PING always; READ unless status return
level is 0; WRITE, REG_WRITE, ACTION and RESET only at level 2; nothing for a broadcast
(SYNC_WRITE, broadcast WRITE/ACTION). A corrupt instruction gets a status with the checksum
error bit. With torque on, a servo moves its present position toward the goal at its moving
speed (0 = the model's no-load speed) and reports moving, speed and load.

Not modelled: the return delay time (replies come at once), baud-rate mismatch unless
`AxBus.line_baud` is set, bus collisions, and real loads (a test can set `external_load`).
"""

from __future__ import annotations

import argparse
import random
from collections import deque
from dataclasses import dataclass, field

from m3lab.cli.argtypes import bounded
from m3lab.drivers.crustcrawler import control_table as ct
from m3lab.drivers.crustcrawler import protocol1 as p1
from m3lab.drivers.crustcrawler.protocol1 import ErrorFlag, Instruction
from m3lab.errors import ProtocolError
from m3lab.mocks.pty_device import Faults

_POSITION = ct.AX["present_position"]


@dataclass
class AxServo:
    """One servo: its control table bytes and the motion state behind them."""

    servo_id: int = 1
    model: int = 12
    position: float = float(ct.CENTRE_TICK)  # ticks, fractional while moving
    voltage_v: float = 12.0
    temperature_c: int = 32
    external_load: float = 0.0  # fraction of max torque, + is counter-clockwise
    obstacle: tuple[float, float] | None = None  # ticks the horn cannot enter (a tile between the fingers)
    speedup: float = 1.0  # the horn moves this many times faster than real time (a simulated lab's --speedup)
    memory: bytearray = field(default_factory=lambda: bytearray(ct.TABLE_SIZE))
    _registered: tuple[int, bytes] | None = None
    _last_time: float | None = None

    def __post_init__(self) -> None:
        self.factory_reset(keep_id=True)

    # --- register access -------------------------------------------------------------
    def get(self, name: str) -> int:
        reg = ct.AX[name]
        return reg.decode(self.memory[reg.address : reg.address + reg.size])

    def set(self, name: str, raw: int) -> None:
        reg = ct.AX[name]
        self.memory[reg.address : reg.address + reg.size] = reg.encode(raw)

    def factory_reset(self, keep_id: bool = False) -> None:
        servo_id = self.servo_id if keep_id else 1
        self.memory[:] = bytes(ct.TABLE_SIZE)
        for reg in ct.AX_REGISTERS:
            if reg.initial is not None:
                self.set(reg.name, reg.initial)
        self.set("model_number", self.model)
        self.set("firmware_version", 24)
        self.set("id", servo_id)
        self.servo_id = servo_id
        self.set("torque_limit", self.get("max_torque"))
        self.set("goal_position", round(self.position))
        self.set("moving_speed", 0)
        self._registered = None
        self._refresh(0.0)

    # --- instructions ----------------------------------------------------------------
    def execute(self, packet: p1.Packet, now: float) -> bytes:
        """Apply one instruction addressed to this servo (or broadcast) and return its status, if any."""
        self.advance(now)
        inst = packet.instruction
        level = self.get("status_return_level")
        error = ErrorFlag.NONE
        params = b""
        if inst == Instruction.PING:
            reply_level = 0
        elif inst == Instruction.READ:
            reply_level = 1
            if len(packet.params) != 2:
                error |= ErrorFlag.INSTRUCTION
            else:
                address, length = packet.params
                if address + length > ct.TABLE_SIZE or length == 0:
                    error |= ErrorFlag.RANGE
                else:
                    params = bytes(self.memory[address : address + length])
        elif inst in (Instruction.WRITE, Instruction.REG_WRITE):
            reply_level = 2
            if len(packet.params) < 2:
                error |= ErrorFlag.INSTRUCTION
            else:
                address, data = packet.params[0], bytes(packet.params[1:])
                if inst == Instruction.WRITE:
                    error |= self.write(address, data)
                elif ct.writable_span(address, len(data)):
                    self._registered = (address, data)
                    self.set("registered", 1)
                else:
                    error |= ErrorFlag.RANGE
        elif inst == Instruction.ACTION:
            reply_level = 2
            if self._registered is None:
                error |= ErrorFlag.INSTRUCTION
            else:
                error |= self.write(*self._registered)
                self._registered = None
                self.set("registered", 0)
        elif inst == Instruction.RESET:
            reply_level = 2
            reply_id = self.servo_id
            self.factory_reset()
            return b"" if packet.id == p1.BROADCAST_ID else p1.status(reply_id, self.alarm_flags(error))
        else:
            reply_level = 2
            error |= ErrorFlag.INSTRUCTION
        if packet.id == p1.BROADCAST_ID and inst != Instruction.PING:
            return b""
        if level < reply_level:
            return b""
        return p1.status(self.servo_id, self.alarm_flags(error), params)

    def write(self, address: int, data: bytes) -> ErrorFlag:
        """A WRITE as the servo applies it: read-only bytes or bad values refuse the whole write."""
        if address + len(data) > ct.TABLE_SIZE or not ct.writable_span(address, len(data)):
            return ErrorFlag.RANGE
        staged = bytearray(self.memory)
        staged[address : address + len(data)] = data
        for reg in ct.AX_REGISTERS:
            if reg.address < address + len(data) and address < reg.address + reg.size and reg.access is ct.Access.RW:
                raw = reg.decode(staged[reg.address : reg.address + reg.size])
                if not reg.minimum <= raw <= reg.maximum:
                    return ErrorFlag.RANGE
        goal = int.from_bytes(staged[30:32], "little")
        if self._touches(address, data, ct.AX["goal_position"]) and not (
            int.from_bytes(staged[6:8], "little") <= goal <= int.from_bytes(staged[8:10], "little")
        ):
            return ErrorFlag.ANGLE_LIMIT
        if self.get("lock") and address < 24:
            return ErrorFlag.RANGE
        self.memory[:] = staged
        self.servo_id = self.get("id")
        if self._touches(address, data, ct.AX["max_torque"]):
            self.set("torque_limit", self.get("max_torque"))
        return ErrorFlag.NONE

    @staticmethod
    def _touches(address: int, data: bytes, reg: ct.Register) -> bool:
        return reg.address < address + len(data) and address < reg.address + reg.size

    def alarm_flags(self, error: ErrorFlag) -> ErrorFlag:
        """`error` plus the alarms the servo's state raises (voltage, temperature, overload)."""
        if not self.get("min_voltage_limit") <= round(self.voltage_v * 10) <= self.get("max_voltage_limit"):
            error |= ErrorFlag.INPUT_VOLTAGE
        if self.temperature_c > self.get("temperature_limit"):
            error |= ErrorFlag.OVERHEATING
        if abs(self.external_load) * 1023 > self.get("torque_limit") and self.get("torque_enable"):
            error |= ErrorFlag.OVERLOAD
        return error

    # --- motion ----------------------------------------------------------------------
    def place(self, ticks: float) -> None:
        """Put the horn at `ticks` by hand (a limp servo pushed, or an arm posed for calibration)."""
        self.position = float(ticks)
        self._refresh(0.0)

    def advance(self, now: float) -> None:
        """Move toward the goal at the moving speed over the time since the last call."""
        dt = 0.0 if self._last_time is None else max(0.0, now - self._last_time) * self.speedup
        self._last_time = now
        speed = 0.0
        if self.get("torque_enable"):
            goal = self.get("goal_position")
            rpm = self.get("moving_speed") * ct.RPM_PER_SPEED_UNIT or ct.MAX_RPM.get(self.model, 59.0)
            rpm = min(rpm, ct.MAX_RPM.get(self.model, 59.0))
            ticks_per_s = rpm * 360.0 / 60.0 / 300.0 * ct.TICKS
            error = goal - self.position
            step = min(abs(error), ticks_per_s * dt)
            old = self.position
            self.position = self._blocked(old, old + (step if error > 0 else -step))
            if abs(goal - self.position) > 1e-9 and self.position != old:
                speed = (rpm if error > 0 else -rpm) / ct.RPM_PER_SPEED_UNIT
        self._refresh(speed)

    def _blocked(self, old: float, new: float) -> float:
        """Where the horn ends moving from `old` toward `new` with the obstacle in the way: at its
        edge, pushing (a stalled servo still reports moving, with a load, as a real AX does)."""
        if self.obstacle is None:
            return new
        lo, hi = self.obstacle
        if old >= hi and new < hi:
            self.external_load = 0.6
            return hi
        if old <= lo and new > lo:
            self.external_load = -0.6
            return lo
        if not (lo < new < hi):
            self.external_load = 0.0
        return new

    def _refresh(self, speed_units: float) -> None:
        self.set("present_position", min(1023, max(0, round(self.position))))
        self.set("present_speed", ct.PRESENT_SPEED.from_si(speed_units * ct.RAD_S_PER_SPEED_UNIT))
        load = self.external_load if self.get("torque_enable") else 0.0
        self.set("present_load", ct.LOAD.from_si(max(-1.0, min(1.0, load))))
        self.set("present_voltage", round(self.voltage_v * 10))
        self.set("present_temperature", self.temperature_c)
        margin = max(self.get("cw_compliance_margin"), self.get("ccw_compliance_margin"), 0)
        moving = self.get("torque_enable") and abs(self.get("goal_position") - self.position) > max(margin, 0.5)
        self.set("moving", int(bool(moving)))


class AxBus:
    """A DeviceModel for PtyDevice: several AX servos on one half-duplex bus."""

    def __init__(self, servos: list[AxServo], line_baud: int | None = None) -> None:
        self.servos = servos
        self.line_baud = line_baud
        self.parser = p1.PacketParser(status=False)
        self.instructions = 0
        self.bad_instructions = 0
        self.log: deque[p1.Packet] = deque(maxlen=1000)  # the last instructions received, for tests

    def servo(self, servo_id: int) -> AxServo:
        return next(s for s in self.servos if s.servo_id == servo_id)

    def feed(self, data: bytes, now: float) -> bytes:
        out = bytearray()
        for item in self.parser.feed(data):
            if isinstance(item, ProtocolError):
                self.bad_instructions += 1
                out += self._checksum_reply(item)
            else:
                self.instructions += 1
                self.log.append(item)
                out += self._dispatch(item, now)
        return bytes(out)

    def tick(self, now: float) -> bytes:
        for s in self.servos:
            s.advance(now)
        return b""

    def _listening(self) -> list[AxServo]:
        if self.line_baud is None:
            return self.servos
        return [s for s in self.servos
                if abs(ct.BAUD.to_si(s.get("baud_rate")) - self.line_baud) <= 0.03 * self.line_baud]

    def _dispatch(self, packet: p1.Packet, now: float) -> bytes:
        servos = self._listening()
        if packet.instruction == Instruction.SYNC_WRITE:
            try:
                address, per_id = p1.parse_sync_write(packet.params)
            except ProtocolError:
                return b""
            for s in servos:
                if s.servo_id in per_id:
                    s.advance(now)
                    s.write(address, per_id[s.servo_id])
            return b""
        if packet.id == p1.BROADCAST_ID:
            for s in servos:
                s.execute(packet, now)
            return b""
        out = b""
        for s in servos:
            if s.servo_id == packet.id:
                out += s.execute(packet, now)
        return out

    def _checksum_reply(self, exc: ProtocolError) -> bytes:
        packet_id = getattr(exc, "packet_id", None)
        for s in self._listening():
            if s.servo_id == packet_id:
                return p1.status(s.servo_id, s.alarm_flags(ErrorFlag.CHECKSUM))
        return b""


class PacketFaults(Faults):
    """Fault switch of the benchmarks: in `packet_rate` of the replies, exactly one byte is dropped or corrupted.

    PtyDevice hands `apply` one reply at a time (a status packet on this bus), so this damages
    whole packets at a known rate instead of bytes, which is what the "one bad byte in 1% of
    packets" figure needs. The byte-rate switches of Faults still apply on top.
    """

    def __init__(self, packet_rate: float, drop_share: float = 0.5, seed: int = 0, **kwargs: float) -> None:
        super().__init__(seed=seed, **kwargs)
        self.packet_rate = packet_rate
        self.drop_share = drop_share
        self._prng = random.Random(seed + 1)
        self.damaged = 0

    def apply(self, data: bytes) -> bytes:
        data = super().apply(data)
        if data and self._prng.random() < self.packet_rate:
            self.damaged += 1
            i = self._prng.randrange(len(data))
            if self._prng.random() < self.drop_share:
                return data[:i] + data[i + 1 :]
            flipped = data[i] ^ (1 << self._prng.randrange(8))
            return data[:i] + bytes([flipped]) + data[i + 1 :]
        return data


def parse_ids(text: str) -> list[int]:
    try:
        ids = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"servo ids must be comma-separated integers, got {text!r}") from None
    if not ids or any(not 0 <= i <= ct.AX["id"].maximum for i in ids) or len(set(ids)) != len(ids):
        raise argparse.ArgumentTypeError(f"servo ids must be distinct, in 0..253, got {text!r}")
    return ids


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ids", type=parse_ids, default=[1, 2, 3, 4, 5, 6],
                        help="comma-separated servo ids on the bus (default 1,2,3,4,5,6)")
    parser.add_argument("--model", type=int, choices=sorted(ct.MODEL_NAMES), default=12,
                        help="model number: 12 = AX-12A, 18 = AX-18A (default 12)")
    parser.add_argument("--voltage", type=bounded(float, lo=0.0, hi=25.5), default=12.0, help="supply voltage in volts (default 12.0)")


def build_model(args: argparse.Namespace) -> AxBus:
    return AxBus([AxServo(i, args.model, voltage_v=args.voltage) for i in args.ids])
