"""The CrustCrawler arm on its AX bus, through dynamixel-sdk, in SI units.

`Arm(url, config)` opens the bus with the SDK's protocol 1.0 PacketHandler on a
`UrlPortHandler`, so a USB2AX/U2D2 tty, a simulator's pty and the record/replay URLs all work.
Goals go out in one SYNC_WRITE (no status comes back); readings are READs, one servo at a time,
since protocol 1.0 on AX servos has no sync read.

Every failure is an M3labError: a servo that does not answer is a DeviceError, a corrupt
status packet a ProtocolError (after `retries` more tries, each counted in `stats`). Anything
that moves the arm runs under `motion_guard()`: on an error or Ctrl-C the arm is held, torque
on at its present position, before the exception goes on.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from dynamixel_sdk import COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncWrite, PacketHandler

from m3lab.drivers.crustcrawler import control_table as ct
from m3lab.drivers.crustcrawler.config import ArmConfig, ServoJoint, default_config
from m3lab.drivers.crustcrawler.kinematics import ToolPose, UnreachableError, check_joint_limits, inverse
from m3lab.drivers.crustcrawler.protocol1 import ErrorFlag
from m3lab.drivers.crustcrawler.sdk_port import SDK_LATENCY_TIMER_MS, UrlPortHandler
from m3lab.errors import DeviceError, M3labError, ProtocolError

#: Error bits that mean the servo refused the instruction (the rest are alarms about its state).
REFUSALS = ErrorFlag.INSTRUCTION | ErrorFlag.RANGE | ErrorFlag.ANGLE_LIMIT | ErrorFlag.CHECKSUM
_STATE_START = ct.AX["present_position"].address  # 36 .. 46: position, speed, load, voltage, temperature, moving
_STATE_LENGTH = ct.AX["moving"].address + 1 - _STATE_START
_POSITION = ct.AX["present_position"]
STATE_REGISTERS = ("present_position", "present_speed", "present_load", "present_voltage", "present_temperature", "moving")


class NoReply(DeviceError):
    """No status packet came back from the servo within the SDK's packet timeout."""


@dataclass
class CommStats:
    """What happened on the bus: every bad status packet is counted here."""

    transactions: int = 0
    timeouts: int = 0
    corrupt: int = 0
    retries: int = 0
    alarms: dict[int, ErrorFlag] = field(default_factory=dict)


@dataclass(frozen=True)
class ServoState:
    """One servo's readings in SI: radians from centre, rad/s, signed fraction of max torque, volts, degC."""

    servo_id: int
    position_rad: float
    speed_rad_s: float
    load: float
    voltage_v: float
    temperature_c: float
    moving: bool


class Arm:
    """The arm's servos on one bus. Use as a context manager, or call open() and close()."""

    def __init__(
        self,
        url: str,
        config: ArmConfig | None = None,
        baudrate: int | None = None,
        latency_timer_ms: float = SDK_LATENCY_TIMER_MS,
        retries: int = 1,
        max_speed_rad_s: float | None = None,
        reconnect_s: float = 10.0,
    ) -> None:
        """`max_speed_rad_s` caps every servo's moving speed (default: the AX servo's top speed)."""
        self.url = url
        self.config = config or default_config()
        self.baudrate = baudrate or self.config.baudrate
        self.retries = retries
        self.stats = CommStats()
        self.port = UrlPortHandler(url, latency_timer_ms, reconnect_s)
        self.link = self.port.link  # the bus port's outages: reopened within reconnect_s (see sdk_port)
        self.packets = PacketHandler(1.0)
        #: status return level by servo id, learnt by check_servos (2, the factory default, until then)
        self.return_levels: dict[int, int] = {}
        self.max_speed_rad_s = ct.AX["moving_speed"].to_si(1023) if max_speed_rad_s is None else max_speed_rad_s
        if not (math.isfinite(self.max_speed_rad_s) and self.max_speed_rad_s > 0):
            raise DeviceError(f"the arm's speed limit must be a positive number of rad/s, got {self.max_speed_rad_s}")
        self._speed_set = False  # the servos' moving speed is unknown (0, no limit, after power-up) until set
        self.motion_refused: str | None = None  # set by make_safe(): why motion is refused

    # --- lifetime --------------------------------------------------------------------
    def open(self) -> "Arm":
        if not self.port.setBaudRate(self.baudrate):
            raise DeviceError(f"baud {self.baudrate} is not one dynamixel-sdk can set on {self.url}")
        return self

    def close(self) -> None:
        if self.port.is_open:
            self.port.closePort()

    def __enter__(self) -> "Arm":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- one transaction through the SDK --------------------------------------------
    def _transact(self, what: str, servo_id: int, call, valid=None, first=None):  # type: ignore[no-untyped-def]
        """Run an SDK call returning (..., result, error) and map failures to errors.

        A timeout (tried again one status window later), a corrupt status packet, a status whose
        checksum bit says the servo got our instruction damaged, a reply that `valid` rejects
        (e.g. the wrong length), or one too short for the SDK (an earlier try's late status
        packet) is counted and tried again, up to `retries` more times. `first` is the outcome
        of a first call already made (read_bytes' fast path), taken as the first attempt.
        """
        result = COMM_SUCCESS
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
                if result == COMM_RX_TIMEOUT:
                    # the servo may answer late (a loaded host, a simulated bus): give that status
                    # packet one more window to arrive, so that the flush before the next
                    # instruction drops it rather than the next try taking it for its own reply
                    time.sleep(self._timeout_ms() / 1000.0)
            self.stats.transactions += 1
            try:
                *value, result, error = first if attempt == 0 and first is not None else call()
            except IndexError:
                # dynamixel-sdk indexes a reply shorter than it asked for: the status packet of an
                # earlier try, late past its window and past the flush before this instruction
                # (a ping's, taken as the reply to ping's read of the model number). Corrupt: again.
                self.stats.corrupt += 1
                result = COMM_RX_CORRUPT
                continue
            if result == COMM_SUCCESS and not error:  # the common case, without building ErrorFlag values
                value = value[0] if value else None
                if valid is None or valid(value):
                    if self.stats.alarms:
                        self.stats.alarms.pop(servo_id, None)
                    return value
                self.stats.corrupt += 1
                result = COMM_RX_CORRUPT
                continue
            if result == COMM_SUCCESS:
                flags = ErrorFlag(error & 0x7F)
                if flags & ErrorFlag.CHECKSUM or (valid is not None and not valid(value[0] if value else None)):
                    self.stats.corrupt += 1
                    result = COMM_RX_CORRUPT
                    continue
                return self._checked(what, servo_id, flags, value)
            if result == COMM_RX_TIMEOUT:
                self.stats.timeouts += 1
            elif result == COMM_RX_CORRUPT:
                self.stats.corrupt += 1
            else:
                raise DeviceError(f"{what} servo {servo_id} on {self.url}: {self.packets.getTxRxResult(result)}")
        if result == COMM_RX_TIMEOUT:
            raise NoReply(
                f"servo {servo_id} on {self.url} does not answer ({what}; no status packet within "
                f"{self.port.packet_timeout or self._timeout_ms():.0f} ms at {self.baudrate} baud)"
            )
        raise ProtocolError(
            f"corrupt status packet from servo {servo_id} on {self.url} ({what}): bad checksum, framing or length"
        )

    def _timeout_ms(self) -> float:
        return self.port.latency_timer_ms * 2.0 + 2.0

    def _checked(self, what: str, servo_id: int, error: ErrorFlag, value: list):  # type: ignore[no-untyped-def]
        if error & REFUSALS:
            raise DeviceError(f"servo {servo_id} on {self.url} refused {what}: {ErrorFlag(error & REFUSALS).describe()}")
        alarms = error & ~REFUSALS
        if alarms:
            self.stats.alarms[servo_id] = ErrorFlag(alarms)
        else:
            self.stats.alarms.pop(servo_id, None)
        return value[0] if value else None

    def read_bytes(self, servo_id: int, address: int, length: int) -> bytes:
        # The common case, a clean status of the right length, is taken straight from the SDK's
        # readTxRx; any other outcome is that first attempt of _transact (counted, retried, mapped).
        outcome = self.packets.readTxRx(self.port, servo_id, address, length)
        data, result, error = outcome
        if result == COMM_SUCCESS and not error and len(data) == length:
            stats = self.stats
            stats.transactions += 1
            if stats.alarms:
                stats.alarms.pop(servo_id, None)
            return bytes(data)
        return self._read_bytes_after(servo_id, address, length, outcome)

    def _read_bytes_after(self, servo_id: int, address: int, length: int, outcome: tuple) -> bytes:  # type: ignore[type-arg]
        """A READ whose first attempt (`outcome`) was not a clean status: through _transact."""
        data = self._transact(
            f"read of {length} bytes at {address}", servo_id,
            lambda: self.packets.readTxRx(self.port, servo_id, address, length),
            valid=lambda d: d is not None and len(d) == length,  # an 8-bit sum cannot catch a damaged length byte
            first=outcome,
        )
        return bytes(data)

    def read_raw(self, servo_id: int, name: str) -> int:
        reg = ct.register(name)
        return reg.decode(self.read_bytes(servo_id, reg.address, reg.size))

    def write_raw(self, servo_id: int, name: str, raw: int) -> None:
        """WRITE one register; at status return level 1 (no status for writes) it is read back instead."""
        reg = ct.register(name)
        if reg.access is not ct.Access.RW:
            raise ProtocolError(f"{name} is read-only")
        data = list(reg.encode(raw))
        if self.return_levels.get(servo_id, 2) < 2:
            self.stats.transactions += 1
            result = self.packets.writeTxOnly(self.port, servo_id, reg.address, reg.size, data)
            if result != COMM_SUCCESS:
                raise DeviceError(f"write of {name} to servo {servo_id} on {self.url}: {self.packets.getTxRxResult(result)}")
            if name not in ("id", "baud_rate") and self.read_raw(servo_id, name) != raw:
                raise DeviceError(f"servo {servo_id} on {self.url} did not take the write of {name}={raw}")
            return
        self._transact(
            f"write of {name}={raw}", servo_id,
            lambda: (*self.packets.writeTxRx(self.port, servo_id, reg.address, reg.size, data),),
        )

    def sync_write_raw(self, name: str, values: dict[int, int]) -> None:
        """One SYNC_WRITE of a register to several servos (broadcast: no status packet comes back)."""
        reg = ct.register(name)
        group = GroupSyncWrite(self.port, self.packets, reg.address, reg.size)
        for servo_id, raw in values.items():
            group.addParam(servo_id, list(reg.encode(raw)))
        self.stats.transactions += 1
        result = group.txPacket()
        if result != COMM_SUCCESS:
            raise DeviceError(f"sync write of {name} on {self.url}: {self.packets.getTxRxResult(result)}")

    # --- finding servos --------------------------------------------------------------
    def ping(self, servo_id: int) -> int:
        """The servo's model number (the SDK's ping sends PING, then READs address 0)."""
        return self._transact("ping", servo_id, lambda: self.packets.ping(self.port, servo_id))

    def scan(self, ids: Iterable[int] = range(0, 254)) -> list[tuple[int, int]]:
        """(id, model) of every servo that answers; silent ids are skipped, corrupt answers raise."""
        found = []
        retries, self.retries = self.retries, 0
        try:
            for servo_id in ids:
                try:
                    found.append((servo_id, self.ping(servo_id)))
                except NoReply:
                    pass
        finally:
            self.retries = retries
        return found

    def check_servos(self) -> dict[int, int]:
        """Ping every configured servo, check it is an AX servo and learn its status return level.

        At level 0 a servo answers nothing but PING, so the model read of the ping already fails.
        """
        models = {}
        for servo_id in self.config.servo_ids:
            model = self.ping(servo_id)
            if model not in ct.MODEL_NAMES:
                raise DeviceError(
                    f"servo {servo_id} on {self.url} is model {model}, not an AX servo "
                    f"({', '.join(f'{n} = {m}' for m, n in ct.MODEL_NAMES.items())})"
                )
            models[servo_id] = model
            self.return_levels[servo_id] = self.read_raw(servo_id, "status_return_level")
        return models

    # --- settings --------------------------------------------------------------------
    def _ids(self, ids: Iterable[int] | None) -> list[int]:
        return list(self.config.servo_ids if ids is None else ids)

    def torque(self, on: bool, ids: Iterable[int] | None = None) -> None:
        for servo_id in self._ids(ids):
            self.write_raw(servo_id, "torque_enable", int(on))

    def set_compliance(self, margin_rad: float, slope: int, ids: Iterable[int] | None = None) -> None:
        """Compliance margin (dead band, rad) and slope (steps; higher is softer) on both sides."""
        margin = ct.AX["cw_compliance_margin"].from_si(margin_rad)
        for servo_id in self._ids(ids):
            for name, raw in (("cw_compliance_margin", margin), ("ccw_compliance_margin", margin),
                              ("cw_compliance_slope", slope), ("ccw_compliance_slope", slope)):
                self.write_raw(servo_id, name, raw)

    def set_torque_limit(self, fraction: float, ids: Iterable[int] | None = None) -> None:
        """Torque limit as a fraction (0..1) of the servo's maximum torque."""
        raw = ct.AX["torque_limit"].from_si(fraction)
        for servo_id in self._ids(ids):
            self.write_raw(servo_id, "torque_limit", raw)

    def set_speed(self, rad_s: float, ids: Iterable[int] | None = None) -> None:
        """Moving speed of the servos' own profile (rad/s of the servo shaft), held to the speed
        limit; never 0, which means no limit."""
        rad_s = min(rad_s, self.max_speed_rad_s)
        raw = max(1, ct.AX["moving_speed"].from_si(min(rad_s, ct.AX["moving_speed"].to_si(1023))))
        self.sync_write_raw("moving_speed", {i: raw for i in self._ids(ids)})
        if ids is None:
            self._speed_set = True

    def _before_motion(self, sets_speed: bool = False) -> None:
        """Refuse motion after make_safe(); a motion that does not set the speed itself sets the
        limit on every servo first, once."""
        if self.motion_refused:
            raise DeviceError(f"motion refused on {self.url}: {self.motion_refused}")
        if not (sets_speed or self._speed_set):
            self.set_speed(self.max_speed_rad_s)

    # --- joint space -----------------------------------------------------------------
    def _servo_goal(self, joint: ServoJoint, q: float) -> int:
        return ct.AX["goal_position"].from_si(joint.to_servo(q))

    def set_joint_goals(self, q: Sequence[float], gripper: float | None = None) -> None:
        """Goal angles (rad) of the five joints, and the gripper's if given, in one SYNC_WRITE."""
        self.sync_write_raw("goal_position", self.goal_ticks(q, gripper))

    def goal_ticks(self, q: Sequence[float], gripper: float | None = None) -> dict[int, int]:
        """Servo goal ticks by id for joint angles q (rad); targets outside the limits raise UnreachableError."""
        q = [float(a) for a in q]
        if len(q) != len(self.config.joints) or not all(math.isfinite(a) for a in q):
            raise UnreachableError(f"expected {len(self.config.joints)} finite joint angles, got {q}")
        check_joint_limits(self.config, q)
        goals = {j.servo_id: self._servo_goal(j, a) for j, a in zip(self.config.joints, q)}
        if gripper is not None:
            g = self.config.gripper
            if not (math.isfinite(gripper) and g.within_limits(gripper)):
                lo, hi = g.limits_rad
                raise UnreachableError(
                    f"gripper would be {math.degrees(gripper):.1f} deg, outside its limits "
                    f"{math.degrees(lo):.1f}..{math.degrees(hi):.1f} deg"
                )
            goals[g.servo_id] = self._servo_goal(g, gripper)
        return goals

    def read_state_raw(self, servo_id: int) -> dict[str, int]:
        """Raw present position, speed, load, voltage, temperature and moving flag, in one READ."""
        data = self.read_bytes(servo_id, _STATE_START, _STATE_LENGTH)
        out = {}
        for name in STATE_REGISTERS:
            reg = ct.AX[name]
            offset = reg.address - _STATE_START
            out[name] = reg.decode(data[offset : offset + reg.size])
        return out

    def servo_state(self, servo_id: int) -> ServoState:
        """The servo's readings in SI (see read_state_raw)."""
        raw = self.read_state_raw(servo_id)
        return ServoState(
            servo_id, *(ct.AX[name].to_si(raw[name]) for name in STATE_REGISTERS[:-1]), bool(raw["moving"])
        )

    def servo_position(self, servo_id: int) -> float:
        raw = int.from_bytes(self.read_bytes(servo_id, _POSITION.address, _POSITION.size), "little")
        return _POSITION.to_si(raw)

    def joint_positions(self) -> np.ndarray:
        """Present joint angles (rad) of the five joints."""
        return np.array([j.from_servo(self.servo_position(j.servo_id)) for j in self.config.joints])

    def gripper_position(self) -> float:
        g = self.config.gripper
        return g.from_servo(self.servo_position(g.servo_id))

    def joint_states(self) -> dict[str, ServoState]:
        """Every joint's and the gripper's state, in joint terms (sign applied to position, speed and load)."""
        out = {}
        for j in (*self.config.joints, self.config.gripper):
            s = self.servo_state(j.servo_id)
            out[j.name] = ServoState(s.servo_id, j.from_servo(s.position_rad), j.sign * s.speed_rad_s,
                                     j.sign * s.load, s.voltage_v, s.temperature_c, s.moving)
        return out

    def is_moving(self) -> bool:
        return any(self.read_raw(i, "moving") for i in self.config.servo_ids)

    def wait_until_stopped(self, timeout_s: float = 10.0, poll_s: float = 0.02) -> float:
        """Block until no servo reports moving; returns the time it took, raises DeviceError after timeout_s."""
        start = time.monotonic()
        while self.is_moving():
            if time.monotonic() - start > timeout_s:
                raise DeviceError(f"the arm on {self.url} is still moving after {timeout_s:.1f} s")
            time.sleep(poll_s)
        return time.monotonic() - start

    def move(self, q: Sequence[float], gripper: float | None = None, speed_rad_s: float | None = None,
             timeout_s: float = 10.0) -> float:
        """Set speed and goals, torque on, wait until the servos stop; holds the arm on any error or Ctrl-C."""
        goals = self.goal_ticks(q, gripper)  # refuse a bad target before anything moves
        with self.motion_guard():
            self._before_motion(sets_speed=True)
            self.set_speed(speed_rad_s or self.config.moving_speed_rad_s)
            if gripper is None:  # keep the gripper where it is
                g = self.config.gripper.servo_id
                goals[g] = self.read_raw(g, "present_position")
            self.sync_write_raw("goal_position", goals)  # goals before torque: never a jump to a stale goal
            self.torque(True)
            return self.wait_until_stopped(timeout_s)

    def move_tool(self, target: ToolPose, gripper: float | None = None, speed_rad_s: float | None = None,
                  timeout_s: float = 10.0) -> np.ndarray:
        """Move the grasp point to `target` (arm frame, with its pitch and roll); returns the joint angles used."""
        q = inverse(self.config, target)
        self.move(q, gripper, speed_rad_s, timeout_s)
        return q

    def grip(self, angle_rad: float, timeout_s: float = 3.0, poll_s: float = 0.02, still_polls: int = 3) -> float:
        """Drive the gripper toward `angle_rad` and return where it stopped (rad).

        A gripper closing on a tile stalls short of its goal, and an AX servo then still reports
        that it is moving, so `move` would wait for ever: this waits until the goal is reached or
        the position has not changed for `still_polls` polls. Holds the arm on any error.
        """
        g = self.config.gripper
        if not (math.isfinite(angle_rad) and g.within_limits(angle_rad)):
            lo, hi = g.limits_rad
            raise UnreachableError(f"gripper would be {math.degrees(angle_rad):.1f} deg, outside its limits "
                                   f"{math.degrees(lo):.1f}..{math.degrees(hi):.1f} deg")
        goal = self._servo_goal(g, angle_rad)
        with self.motion_guard():
            self._before_motion()
            self.write_raw(g.servo_id, "goal_position", goal)
            self.torque(True, [g.servo_id])
            start = time.monotonic()
            last, still = None, 0
            while True:
                tick = self.read_raw(g.servo_id, "present_position")
                if abs(tick - goal) <= 1:
                    break
                still = still + 1 if last is not None and abs(tick - last) <= 1 else 0
                if still >= still_polls:
                    break
                if time.monotonic() - start > timeout_s:
                    raise DeviceError(f"the gripper on {self.url} neither reached its goal nor stopped in {timeout_s:.1f} s")
                last = tick
                time.sleep(poll_s)
        return self.gripper_position()

    def poll(self, q: Sequence[float] | None = None) -> np.ndarray:
        """One control cycle: sync-write the goals (if given), then read every servo's present position (rad)."""
        if q is not None:
            self._before_motion()
            goals = {j.servo_id: self._servo_goal(j, a) for j, a in zip(self.config.joints, q)}
            self.sync_write_raw("goal_position", goals)
        # servo_position for each servo, with read_bytes' clean case written out in the loop
        read, port, stats = self.packets.readTxRx, self.port, self.stats
        address, size = _POSITION.address, _POSITION.size
        out = []
        for servo_id in self.config.servo_ids:
            data, result, error = read(port, servo_id, address, size)
            if result == COMM_SUCCESS and not error and len(data) == size:
                stats.transactions += 1
                if stats.alarms:
                    stats.alarms.pop(servo_id, None)
                out.append((data[0] | data[1] << 8) - ct.CENTRE_TICK)
            else:  # counted, retried and mapped to an error as in read_bytes
                out.append(int.from_bytes(self._read_bytes_after(servo_id, address, size, (data, result, error)),
                                          "little") - ct.CENTRE_TICK)
        return np.array(out) * ct.RAD_PER_TICK

    # --- safety ----------------------------------------------------------------------
    def hold(self, tries: int = 3) -> list[int]:
        """Torque on at the present position of every servo that answers; returns the ids that did not."""
        self.port.is_using = False  # a transaction cut short by Ctrl-C leaves the SDK's busy flag set
        time.sleep(0.005)  # the reply to that transaction may still be on its way: let it come, then drop it
        self.port.clearPort()
        present: dict[int, int] = {}
        for _ in range(tries):
            for servo_id in self.config.servo_ids:
                if servo_id not in present:
                    with contextlib.suppress(M3labError):
                        present[servo_id] = self.read_raw(servo_id, "present_position")
        missing = [i for i in self.config.servo_ids if i not in present]
        if present:
            self.sync_write_raw("goal_position", present)
            self.sync_write_raw("torque_enable", {i: 1 for i in present})
            for servo_id in present:  # a broadcast has no answer: read back that each servo holds
                try:
                    if self.read_raw(servo_id, "torque_enable") != 1:
                        missing.append(servo_id)
                except M3labError:
                    missing.append(servo_id)
        return sorted(missing)

    def make_safe(self) -> None:
        """Hold where it stands and refuse motion from then on: what a signal or a lost peer leaves.

        A no-op once the port is closed (the servos keep their torque and goals)."""
        if not self.port.is_open:
            return
        self.motion_refused = "the arm was made safe (holding)"
        missing = self.hold()
        if missing:
            raise DeviceError(f"servos {missing} on {self.url} did not answer; the others hold")

    @contextlib.contextmanager
    def motion_guard(self) -> Iterator[None]:
        """Run a motion; on any exception (Ctrl-C included) hold the arm, then let the exception go on."""
        try:
            yield
        except BaseException:
            with contextlib.suppress(Exception):
                self.hold()
            raise

    # --- set-up (EEPROM) -------------------------------------------------------------
    def set_id(self, old_id: int, new_id: int) -> int:
        """Give the servo at old_id the id new_id, refusing if new_id is taken; returns its model."""
        ct.AX["id"].check(new_id)
        if old_id == new_id:
            return self.ping(old_id)
        self.ping(old_id)
        if self.scan([new_id]):
            raise DeviceError(f"id {new_id} is already taken on {self.url}: give that servo another id first")
        self.write_no_status(old_id, "id", new_id)  # which id the status would come from is not specified
        try:
            return self.ping(new_id)
        except NoReply:
            raise DeviceError(f"servo {old_id} on {self.url} took the write of id {new_id} but does not answer as it") from None

    def set_baud(self, servo_id: int, bps: int) -> None:
        """Write the servo's baud register; from then on it talks at the new rate (check by reopening)."""
        self.ping(servo_id)
        self.write_no_status(servo_id, "baud_rate", ct.baud_register_value(bps))

    def write_no_status(self, servo_id: int, name: str, raw: int) -> None:
        """A WRITE whose status packet is not waited for (it may come from a new id or at a new baud)."""
        reg = ct.register(name)
        self.stats.transactions += 1
        result = self.packets.writeTxOnly(self.port, servo_id, reg.address, reg.size, list(reg.encode(raw)))
        if result != COMM_SUCCESS:
            raise DeviceError(f"write of {name} to servo {servo_id} on {self.url}: {self.packets.getTxRxResult(result)}")
        time.sleep(0.01)  # let the status go by before the next instruction clears the input
        self.port.clearPort()
