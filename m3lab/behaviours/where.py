"""Where the robot is in the lab's world frame, from the overhead cameras.

`m3lab localize --live --lab LAB --zenoh` publishes each robot's base_link pose as a JSON line
on `<lab prefix>/pose/<robot id>`, sealed like every message between m3lab processes
(`m3lab.coordinator.auth`, under the lab's key). A pose is used only when its envelope
verifies and is new, its record names this robot, it is finite, newer than the last, on the
lab's floor, and no farther from the last good pose than the robot can drive in the time
between them (`PoseIntake`). A behaviour that starts from a world pose takes the first pose
with the robot's tag seen that `agree` poses in a row confirm. Odometry carries it on from there.
"""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path

from m3lab.coordinator.auth import Rejected, Signer, Verifier, load_lab_key
from m3lab.errors import ConfigError, DeviceError

POSE_KEY = "{prefix}/pose/{robot}"  # the key `m3lab localize --zenoh` publishes on
POSE_CONTEXT = "pose"  # the envelope's run id for poses: they outlive runs
LOCALIZER_SENDER = 0xFFFF  # the envelope's sender id of the localizer
POSE_KINDS = ("oversized", "truncated", "unsigned", "forged", "replayed", "garbage", "other_robot", "not_finite",
              "stale", "off_floor", "jump")


def pose_key(robot: str, prefix: str = "m3lab") -> str:
    return POSE_KEY.format(prefix=prefix, robot=robot)


def pose_signer(key: bytes) -> Signer:
    """The localizer's sealing of its pose records."""
    return Signer(key, POSE_CONTEXT, LOCALIZER_SENDER)


def require_lab_key(what: str) -> bytes:
    key = load_lab_key()
    if key is None:
        raise ConfigError(f"{what} needs the lab's key: set M3LAB_LAB_KEY_FILE (a file only you can read) "
                          "or M3LAB_LAB_KEY (hex, 32 bytes or more)")
    return key


@dataclass(frozen=True)
class PoseLimits:
    """What a believable pose is: on the floor, and reachable from the last one."""

    floor_m: tuple[float, float, float, float] = (-10.0, -10.0, 10.0, 10.0)  # x min, y min, x max, y max
    max_speed_mps: float = 0.5      # the Create's top speed
    max_turn_radps: float = 4.0     # the Create spinning at top speed: 2 x 0.5 m/s / 0.258 m
    noise_m: float = 0.05           # what the cameras' estimate may wander between frames
    noise_rad: float = 0.1


def camera_pose_limits(wheel_speed_mps: float, time_dilation: float = 1.0) -> PoseLimits:
    """What a robot's camera poses may do between two frames, in the host's time: its wheels' top
    speed and turn, `time_dilation` times more on a simulated lab whose robots' time runs faster."""
    return PoseLimits(max_speed_mps=wheel_speed_mps * time_dilation,
                      max_turn_radps=PoseLimits.max_turn_radps * time_dilation)


@dataclass
class PoseIntake:
    """One robot's poses from the localizer, checked (sans I/O): `offer(payload)` -> pose or None."""

    key: bytes
    robot: str
    limits: PoseLimits = field(default_factory=PoseLimits)
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(POSE_KINDS, 0))
    unseen: int = 0   # good records in which the robot's tag was not seen
    last_reason: str = ""

    def __post_init__(self) -> None:
        self._verifier = Verifier(self.key, POSE_CONTEXT)
        self._last: tuple[float, float, float, float] | None = None  # stamp, x, y, yaw

    def offer(self, payload: bytes) -> tuple[float, float, float] | None:
        """The pose (x, y, yaw) in `payload` if it is good and the tag was seen; else None, counted."""
        try:
            opened = self._verifier.open(payload, sender=LOCALIZER_SENDER)
        except Rejected as exc:
            return self._reject(exc.kind, exc.detail)
        try:
            record = json.loads(opened.body)
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:
            return self._reject("garbage", f"not JSON: {exc}")
        if not isinstance(record, dict):
            return self._reject("garbage", "not a record")
        if record.get("robot") != self.robot:
            return self._reject("other_robot", f"a pose of robot {record.get('robot')!r}")
        stamp = record.get("stamp")
        if not _finite(stamp):
            return self._reject("not_finite", f"stamp {stamp!r}")
        if not record.get("seen"):
            self.unseen += 1
            return None
        values = [record.get(k) for k in ("x", "y", "yaw")]
        if not all(_finite(v) for v in values):
            return self._reject("not_finite", f"x, y, yaw = {values}")
        x, y, yaw = (float(v) for v in values)  # type: ignore[arg-type]
        x0, y0, x1, y1 = self.limits.floor_m
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            return self._reject("off_floor", f"({x:.3f}, {y:.3f}) is outside the floor {self.limits.floor_m}")
        if self._last is not None:
            t_last, xl, yl, yawl = self._last
            dt = float(stamp) - t_last
            if dt <= 0:
                return self._reject("stale", f"stamp {stamp} is not after the last pose's {t_last}")
            lim = self.limits
            moved = math.hypot(x - xl, y - yl)
            turned = abs(math.remainder(yaw - yawl, math.tau))
            if moved > lim.max_speed_mps * dt + lim.noise_m or turned > lim.max_turn_radps * dt + lim.noise_rad:
                return self._reject("jump", f"{moved:.3f} m and {turned:.2f} rad in {dt:.3f} s: more than the "
                                            "robot can drive")
        self._last = (float(stamp), x, y, yaw)
        return x, y, yaw

    @property
    def last_stamp(self) -> float | None:
        """The picture time (the localizer's clock, seconds since the epoch) of the last good pose."""
        return None if self._last is None else self._last[0]

    def _reject(self, kind: str, detail: str) -> None:
        self.rejected[kind] += 1
        self.last_reason = f"{kind}: {detail}"
        return None


def _finite(v: object) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def zenoh_session(config: Path | None = None):  # type: ignore[no-untyped-def]
    """A Zenoh session with the config file's settings, or Zenoh's defaults (peer, scouting)."""
    import zenoh

    if config is None:
        return zenoh.open(zenoh.Config())
    try:
        settings = zenoh.Config.from_file(str(config))
    except Exception as exc:  # zenoh raises its own ZError for a missing or malformed file
        raise ConfigError(f"--zenoh-config {config}: {exc}") from None
    return zenoh.open(settings)


def pose_from_localizer(robot: str, config: Path | None = None, timeout_s: float = 5.0, agree: int = 3,
                        limits: PoseLimits | None = None, prefix: str = "m3lab") -> tuple[float, float, float]:
    """The pose of `robot` (x, y, yaw in the world, m and rad) once `agree` good poses in a row
    with its tag seen have come from the localizer; DeviceError after `timeout_s` without."""
    intake = PoseIntake(require_lab_key("a pose from the overhead cameras"), robot, limits or PoseLimits())
    run: list[tuple[float, float, float]] = []
    ready = threading.Event()
    lock = threading.Lock()

    def on_sample(sample) -> None:  # type: ignore[no-untyped-def]  # Zenoh's thread: never raises
        with lock:
            if ready.is_set():
                return
            before = sum(intake.rejected.values())
            pose = intake.offer(bytes(sample.payload.to_bytes()))
            if pose is None:
                if sum(intake.rejected.values()) > before:
                    run.clear()  # a bad pose breaks the run of agreeing ones
                return
            run.append(pose)
            if len(run) >= agree:
                ready.set()

    key = pose_key(robot, prefix)
    session = zenoh_session(config)
    try:
        subscriber = session.declare_subscriber(key, on_sample)
        try:
            if not ready.wait(timeout_s):
                bad = sum(intake.rejected.values())
                extra = f" ({bad} poses rejected, the last: {intake.last_reason})" if bad else ""
                raise DeviceError(f"no pose of robot {robot!r} seen by the overhead cameras in {timeout_s:g} s on "
                                  f"{key}{extra}: is `m3lab localize --live --zenoh` running?")
        finally:
            subscriber.undeclare()
    finally:
        session.close()
    with lock:
        return run[-1]
