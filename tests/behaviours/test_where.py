"""The start pose from the overhead cameras: the first pose `m3lab localize --zenoh` publishes
for the robot with its tag seen, over a real Zenoh session on loopback."""

from __future__ import annotations

import json
import threading

import pytest

from m3lab.behaviours.where import PoseIntake, camera_pose_limits, pose_from_localizer, pose_key, pose_signer
from m3lab.coordinator.auth import Signer
from m3lab.coordinator.runtime import zenoh_config
from m3lab.coordinator.team import free_tcp_ports
from m3lab.errors import ConfigError, DeviceError

KEY = bytes(range(32))


@pytest.fixture
def localizer(tmp_path, monkeypatch):
    """A stand-in for `m3lab localize --live --zenoh`: publishes records, sealed under the lab's
    key, each round with a later stamp, until stopped; and a config file that connects to it.
    A record with `"forge": True` is signed under another key, one with `"raw": True` not at all."""
    import zenoh

    monkeypatch.setenv("M3LAB_LAB_KEY", KEY.hex())
    port = free_tcp_ports(1)[0]
    session = zenoh.open(zenoh_config([f"tcp/127.0.0.1:{port}"], []))
    stop = threading.Event()
    records: list[dict] = []
    signer, forger = pose_signer(KEY), pose_signer(bytes(32))

    def publish() -> None:
        pub = session.declare_publisher(pose_key("m3-1"))
        step = 0
        while not stop.wait(0.05):
            step += 1
            for record in list(records):
                record = {**record, "stamp": record["stamp"] + step * 0.05}
                body = json.dumps({k: v for k, v in record.items() if k not in ("forge", "raw")}).encode()
                pub.put(body if record.get("raw") else (forger if record.get("forge") else signer).seal(body))
        pub.undeclare()

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    config = tmp_path / "zenoh.json5"
    config.write_text(json.dumps({"mode": "peer", "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                                  "listen": {"endpoints": []}, "scouting": {"multicast": {"enabled": False}}}))
    yield records, config
    stop.set()
    thread.join(2)
    session.close()


def test_the_first_seen_pose_is_the_start(localizer):
    records, config = localizer
    records += [{"robot": "m3-1", "stamp": 1.0, "seen": False},
                {"robot": "m3-1", "stamp": 1.1, "seen": True, "x": 0.31, "y": 0.62, "yaw": 0.2}]
    assert pose_from_localizer("m3-1", config, timeout_s=5.0) == pytest.approx((0.31, 0.62, 0.2))


def test_a_robot_never_seen_is_a_clear_error(localizer):
    records, config = localizer
    records.append({"robot": "m3-1", "stamp": 1.0, "seen": False})
    with pytest.raises(DeviceError, match="no pose of robot 'm3-1' seen by the overhead cameras"):
        pose_from_localizer("m3-1", config, timeout_s=1.0)


def test_forged_unsigned_and_impossible_poses_are_never_a_start(localizer):
    """Issue 14: a pose with x = NaN or 1e9 was taken as a start pose."""
    records, config = localizer
    records += [{"robot": "m3-1", "stamp": 1.0, "seen": True, "x": 0.5, "y": 0.5, "yaw": 0.0, "forge": True},
                {"robot": "m3-1", "stamp": 1.0, "seen": True, "x": 0.5, "y": 0.5, "yaw": 0.0, "raw": True}]
    with pytest.raises(DeviceError, match="poses rejected"):
        pose_from_localizer("m3-1", config, timeout_s=1.0)


def _sealed(signer: Signer, **record) -> bytes:  # type: ignore[no-untyped-def]
    return signer.seal(json.dumps({"robot": "m3-1", "seen": True, **record}).encode())


@pytest.mark.parametrize("record, kind", [
    ({"stamp": 2.0, "x": float("nan"), "y": 0.0, "yaw": 0.0}, "not_finite"),
    ({"stamp": 2.0, "x": 1e9, "y": 0.0, "yaw": 0.0}, "off_floor"),
    ({"stamp": 2.0, "x": 0.0, "y": 0.0, "yaw": float("inf")}, "not_finite"),
    ({"stamp": 2.0, "x": "0.3", "y": 0.0, "yaw": 0.0}, "not_finite"),
    ({"stamp": 1.1, "x": 1.5, "y": 0.5, "yaw": 0.0}, "jump"),       # 1 m in 0.1 s
    ({"stamp": 1.1, "x": 0.5, "y": 0.5, "yaw": 3.0}, "jump"),       # half a turn in 0.1 s
    ({"stamp": 0.5, "x": 0.5, "y": 0.5, "yaw": 0.0}, "stale"),
    ({"robot": "m3-2", "stamp": 2.0, "x": 0.5, "y": 0.5, "yaw": 0.0}, "other_robot"),
])
def test_the_pose_intake_checks_every_pose(record, kind):
    signer = pose_signer(KEY)
    intake = PoseIntake(KEY, "m3-1")
    assert intake.offer(_sealed(signer, stamp=1.0, x=0.5, y=0.5, yaw=0.0)) == (0.5, 0.5, 0.0)
    payload = signer.seal(json.dumps({"robot": "m3-1", "seen": True, **record}).encode())
    assert intake.offer(payload) is None and intake.rejected[kind] == 1, intake.rejected
    assert intake.offer(_sealed(signer, stamp=3.0, x=0.6, y=0.5, yaw=0.1)) == (0.6, 0.5, 0.1)  # the run goes on


def test_a_robot_in_dilated_time_is_believed_at_its_host_time_speed():
    """A simulated lab at W = 4: a robot at 0.25 m/s of its own time covers 1 m a host second.
    Judged at the lab's speed, every pose of the drive is a jump, and each one judged against the
    last believed pose stays a jump long after the robot stopped (10 s without a pose: the deadman)."""
    signer = pose_signer(KEY)
    drive = [_sealed(signer, stamp=1.0 + 0.1 * k, x=0.1 * k, y=0.0, yaw=0.0) for k in range(30)]  # 1 m/s of host time
    real = PoseIntake(KEY, "m3-1", camera_pose_limits(0.3))
    dilated = PoseIntake(KEY, "m3-1", camera_pose_limits(0.3, time_dilation=4.0))
    assert sum(real.offer(p) is not None for p in drive) == 1 and real.rejected["jump"] == 29
    assert all(dilated.offer(p) is not None for p in drive)


def test_a_replayed_pose_is_rejected():
    signer = pose_signer(KEY)
    intake = PoseIntake(KEY, "m3-1")
    payload = _sealed(signer, stamp=1.0, x=0.5, y=0.5, yaw=0.0)
    assert intake.offer(payload) is not None
    assert intake.offer(payload) is None and intake.rejected["replayed"] == 1


def test_a_pose_needs_the_lab_key(monkeypatch, tmp_path):
    monkeypatch.delenv("M3LAB_LAB_KEY", raising=False)
    monkeypatch.delenv("M3LAB_LAB_KEY_FILE", raising=False)
    with pytest.raises(ConfigError, match="needs the lab's key"):
        pose_from_localizer("m3-1", tmp_path / "none.json5", timeout_s=0.1)
