"""Where the robot is in the lab's world frame, from the overhead cameras.

`m3lab localize --live --lab LAB --zenoh` publishes each robot's base_link pose as a JSON line
on `m3lab/pose/<robot id>`; a behaviour that starts from a world pose takes the first one in
which the robot's tag was seen. Odometry carries it on from there.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

from m3lab.errors import ConfigError, DeviceError

POSE_KEY = "m3lab/pose/{robot}"  # the key `m3lab localize --zenoh` publishes on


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


def pose_from_localizer(robot: str, config: Path | None = None, timeout_s: float = 5.0) -> tuple[float, float, float]:
    """The first pose of `robot` (x, y, yaw in the world, m and rad) the localizer publishes
    with its tag seen; DeviceError after `timeout_s` without one."""
    got: list[tuple[float, float, float]] = []
    bad: list[str] = []
    ready = threading.Event()

    def on_sample(sample) -> None:  # type: ignore[no-untyped-def]
        try:
            record = json.loads(bytes(sample.payload.to_bytes()))
            if record.get("seen"):
                got.append((float(record["x"]), float(record["y"]), float(record["yaw"])))
                ready.set()
        except (ValueError, KeyError, TypeError) as exc:
            bad.append(str(exc))

    session = zenoh_session(config)
    try:
        subscriber = session.declare_subscriber(POSE_KEY.format(robot=robot), on_sample)
        try:
            if not ready.wait(timeout_s):
                extra = f" ({len(bad)} unreadable poses, the last: {bad[-1]})" if bad else ""
                raise DeviceError(f"no pose of robot {robot!r} seen by the overhead cameras in {timeout_s:g} s on "
                                  f"{POSE_KEY.format(robot=robot)}{extra}: is `m3lab localize --live --zenoh` running?")
        finally:
            subscriber.undeclare()
    finally:
        session.close()
    return got[0]
