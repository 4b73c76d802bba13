"""The start pose from the overhead cameras: the first pose `m3lab localize --zenoh` publishes
for the robot with its tag seen, over a real Zenoh session on loopback."""

from __future__ import annotations

import json
import threading

import pytest

from m3lab.behaviours.where import POSE_KEY, pose_from_localizer
from m3lab.coordinator.runtime import zenoh_config
from m3lab.coordinator.team import free_tcp_ports
from m3lab.errors import DeviceError


@pytest.fixture
def localizer(tmp_path):
    """A stand-in for `m3lab localize --live --zenoh`: publishes records until stopped, and a
    config file that connects to it."""
    import zenoh

    port = free_tcp_ports(1)[0]
    session = zenoh.open(zenoh_config([f"tcp/127.0.0.1:{port}"], []))
    stop = threading.Event()
    records: list[dict] = []

    def publish() -> None:
        pub = session.declare_publisher(POSE_KEY.format(robot="m3-1"))
        while not stop.wait(0.05):
            for record in list(records):
                pub.put(json.dumps(record))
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
