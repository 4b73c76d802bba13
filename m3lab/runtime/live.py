"""What `m3lab run`'s live view and recording show of a lab beyond its run log.

The run log gives the tiles, the allocation, the messages and each robot's placing and idle
(m3lab.viz.from_runlog). `LiveFeed` adds, as m3lab.viz events on the run's clock:

- each robot's behaviour transitions and state, its laser scans and the scanning robot's Kinect
  views: the robots' Event records the log does not keep (`robot_event`; m3lab.runtime.taps);
- each robot's pose as the localizer estimates it: its sealed poses on `<prefix>/pose/<robot>`
  (m3lab.behaviours.where), judged as the robots judge them, at most `pose_hz` a second;
- the overhead cameras' pictures the localizer publishes now and then, sealed, on
  `<prefix>/camera/<name>/image` (`camera_signer`, `image_record`);
- on a simulated lab, the robots' true poses, from the truth file `m3lab fake lab --truth`
  writes as it goes (`truth_file`): a view of the simulator's truth, which nothing under test reads.

Every record from outside is checked (its seal, its shape) before it is shown; one that does not
fit is counted in `rejected` and dropped.
"""

from __future__ import annotations

import base64
import json
import logging
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

from m3lab.coordinator.auth import Rejected, Signer, Verifier

log = logging.getLogger(__name__)

CAMERA_KEY = "{prefix}/camera/{camera}/image"
CAMERA_CONTEXT = "camera"        # the envelope's run id of the localizer's pictures (not its poses')
MAX_IMAGE_BYTES = 512 * 1024


def camera_key(camera: str, prefix: str = "m3lab") -> str:
    return CAMERA_KEY.format(prefix=prefix, camera=camera)


def camera_signer(key: bytes) -> Signer:
    from m3lab.behaviours.where import LOCALIZER_SENDER

    return Signer(key, CAMERA_CONTEXT, LOCALIZER_SENDER)


def image_record(camera: str, stamp: float, grey: np.ndarray, shrink: int = 4) -> bytes:
    """A camera's picture, shrunk `shrink` times each way, as the JSON the localizer seals."""
    small = np.ascontiguousarray(grey[::shrink, ::shrink], dtype=np.uint8)
    return json.dumps({"camera": camera, "stamp": stamp, "width": int(small.shape[1]), "height": int(small.shape[0]),
                       "grey_b64": base64.b64encode(small.tobytes()).decode("ascii")}).encode()


def image_pixels(record: dict) -> np.ndarray:
    """An `image_record`'s picture (HxW uint8); ValueError when it does not fit."""
    from m3lab.runtime.taps import decoded_image

    return decoded_image(record, "grey_b64", np.dtype(np.uint8))


class LiveFeed:
    """`views` (m3lab.viz.views.RunViews) fed from the lab. `clock()` is the run's clock, None
    until the run starts (nothing is shown before)."""

    def __init__(self, views, lab, key: bytes, session=None, truth_file: Path | None = None,  # type: ignore[no-untyped-def]
                 pose_hz: float = 5.0) -> None:
        self.views, self.lab, self.key = views, lab, key
        self.pose_period_s = 1.0 / pose_hz
        self.rejected: Counter[str] = Counter()
        self.clock: Callable[[], float] | None = None
        self._epoch_at_zero: float | None = None  # time.time() when the run's clock read 0
        self._last_shown: dict[tuple[str, str], float] = {}
        self._lock = threading.Lock()
        self._closers: list[Callable[[], None]] = []
        self._stop = threading.Event()
        if session is not None:
            self._subscribe(session)
        if truth_file is not None:
            thread = threading.Thread(target=self._follow_truth, args=(Path(truth_file),), name="truth", daemon=True)
            thread.start()

    def start(self, clock: Callable[[], float]) -> None:
        """The run's clock has started: from now on what arrives is shown."""
        self.clock = clock
        self._epoch_at_zero = time.time() - clock()

    def close(self) -> None:
        self._stop.set()
        for close in self._closers:
            try:
                close()
            except Exception:  # noqa: BLE001 (a session already closed)
                pass

    # -- the robots' records ------------------------------------------------------------------
    def robot_event(self, robot: str, record: dict, run_t: float) -> None:
        """A robot's Event record of a kind the run log does not keep, at `run_t` on the run's clock."""
        from m3lab.runtime.taps import view_pixels
        from m3lab.viz.events import BehaviourTransition, Image, LaserScan, RobotState

        kind = record.get("kind")
        try:
            if kind == "transition":
                event = BehaviourTransition(run_t, robot, str(record["machine"]), str(record["event"]),
                                            str(record["from"]), str(record["to"]), str(record.get("reason", "")))
                self.views.emit(event)
                self.views.emit(RobotState(run_t, robot, event.target))
            elif kind == "laser_scan":
                ranges = tuple(float(r) for r in record["ranges_m"])
                a0, da = float(record["angle_min_rad"]), float(record["angle_step_rad"])
                self.views.emit(LaserScan(run_t, robot, tuple(a0 + i * da for i in range(len(ranges))), ranges))
            elif kind == "kinect_view":
                self.views.emit(Image(run_t, "kinect", view_pixels(record), robot))
        except (KeyError, TypeError, ValueError) as exc:
            self.rejected[f"robot_{kind}"] += 1
            log.debug("robot %s: a %s record that does not fit: %s", robot, kind, exc)

    # -- the localizer's poses and pictures ---------------------------------------------------
    def _subscribe(self, session) -> None:  # type: ignore[no-untyped-def]
        from m3lab.behaviours.where import LOCALIZER_SENDER, PoseIntake, camera_pose_limits, pose_key

        prefix = self.lab.network.prefix
        for robot in self.lab.robots:
            intake = PoseIntake(self.key, robot.id, camera_pose_limits(0.5, self.lab.time_dilation))
            sub = session.declare_subscriber(pose_key(robot.id, prefix),
                                             lambda sample, r=robot.id, i=intake: self._on_pose(r, i, sample))
            self._closers.append(sub.undeclare)
        verifier = Verifier(self.key, CAMERA_CONTEXT, max_bytes=MAX_IMAGE_BYTES)
        for camera in self.lab.cameras:
            sub = session.declare_subscriber(camera_key(camera.name, prefix),
                                             lambda sample, v=verifier: self._on_picture(v, sample, LOCALIZER_SENDER))
            self._closers.append(sub.undeclare)

    def _due(self, what: tuple[str, str], period_s: float, now: float | None = None) -> float | None:
        """`now` (default: the run's time now) if `what` was last shown `period_s` before it or
        more, else None; None before the run starts."""
        if self.clock is None:
            return None
        now = self.clock() if now is None else now
        with self._lock:
            if now - self._last_shown.get(what, -float("inf")) < period_s:
                return None
            self._last_shown[what] = now
        return now

    def _on_pose(self, robot: str, intake, sample) -> None:  # type: ignore[no-untyped-def]
        from m3lab.viz.events import Pose2D, RobotPose

        try:
            pose = intake.offer(bytes(sample.payload.to_bytes()))  # checked every time: its last pose moves on
            if pose is None:
                return
            t = self._due((robot, "estimated"), self.pose_period_s)
            if t is not None:
                self.views.emit(RobotPose(t, robot, Pose2D(*pose), "estimated"))
        except Exception:  # noqa: BLE001 (Zenoh's thread: never raise)
            log.exception("a pose for the live view could not be shown")

    def _on_picture(self, verifier: Verifier, sample, sender: int) -> None:  # type: ignore[no-untyped-def]
        from m3lab.viz.events import Image

        try:
            try:
                opened = verifier.open(bytes(sample.payload.to_bytes()), sender=sender)
                record = json.loads(opened.body)
                pixels = image_pixels(record)
                camera = str(record["camera"])
            except Rejected as exc:
                self.rejected[f"camera_{exc.kind}"] += 1
                return
            except (KeyError, TypeError, ValueError) as exc:
                self.rejected["camera_garbage"] += 1
                log.debug("a camera picture that does not fit: %s", exc)
                return
            t = self.clock() if self.clock is not None else None
            if t is not None:
                self.views.emit(Image(t, camera, pixels))
        except Exception:  # noqa: BLE001 (Zenoh's thread: never raise)
            log.exception("a camera picture for the live view could not be shown")

    # -- a simulated lab's truth --------------------------------------------------------------
    def _follow_truth(self, path: Path) -> None:
        """Tail the truth file: each robot's true pose, at most `pose_hz` a second each."""
        from m3lab.viz.events import Pose2D, RobotPose

        # from the run's start only: a line read before it was dropped (a loaded test lost its one line)
        while not self._stop.is_set() and (self._epoch_at_zero is None or not path.exists()):
            time.sleep(0.05)
        if self._stop.is_set():
            return
        with path.open(encoding="utf-8", errors="replace") as lines:   # a bad byte: a line that does not fit
            pending = ""
            while not self._stop.is_set():
                chunk = lines.readline()
                if not chunk:
                    time.sleep(0.1)
                    continue
                pending += chunk
                if not pending.endswith("\n"):
                    continue  # a line still being written
                line, pending = pending, ""
                try:
                    record = json.loads(line)
                    t = float(record["stamp"]) - self._epoch_at_zero  # type: ignore[operator]
                    robots = {str(r): tuple(float(v) for v in pose) for r, pose in record["robots"].items()}
                except (KeyError, TypeError, ValueError) as exc:
                    self.rejected["truth_garbage"] += 1
                    log.debug("a truth line that does not fit: %s", exc)
                    continue
                if t < 0:
                    continue
                for robot, (x, y, yaw) in robots.items():
                    if self._due((robot, "true"), self.pose_period_s, t) is not None:
                        self.views.emit(RobotPose(t, robot, Pose2D(x, y, yaw), "true"))
