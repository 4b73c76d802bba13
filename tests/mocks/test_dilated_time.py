"""The simulated lab's dilated time: wheels W times faster, and the sensors the behaviours close
their loops on (the Create's stream, the laser's scans) W times more often, so that between two
readings the robot moves as far as at 1x and the real drivers' odometry stays right."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from m3lab.drivers.create_oi import codec
from m3lab.drivers.create_oi.device import ODOMETRY_STREAM
from m3lab.drivers.create_oi.odometry import Create1Odometry
from m3lab.drivers.create_oi.codec import FrameLayout
from m3lab.drivers.create_oi.stream import StreamParser
from m3lab.drivers.urg_lrf import scip
from m3lab.labconfig import load_lab_config
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_lab import FakeLab
from m3lab.mocks.fake_urg import FakeUrg

LAB = Path(__file__).resolve().parents[2] / "examples" / "demo-lab.yaml"


def drive_and_read(speedup: float, seconds: float) -> tuple[list, FakeCreate]:
    """A Create told to drive an arc, its stream read for `seconds` of real time, 1 ms steps."""
    create = FakeCreate("create1", speedup=speedup)
    ids = list(ODOMETRY_STREAM["create1"])
    parser = StreamParser(FrameLayout(create.spec, ids))
    create.feed(codec.start() + codec.safe(), 0.0)
    create.feed(codec.drive_direct(220, 180) + codec.stream(create.spec, ids), 0.0)
    out = b"".join(create.tick(t) for t in np.arange(0.001, seconds, 0.001))
    return parser.feed(out), create


@pytest.mark.parametrize("speedup", [2.0, 4.0, 8.0])
def test_the_create_streams_w_times_as_often_and_each_frame_holds_the_motion_of_1x(speedup):
    slow, slow_create = drive_and_read(1.0, 1.2)
    fast, fast_create = drive_and_read(speedup, 1.2 / speedup)
    assert abs(len(fast) - len(slow)) <= 1                      # 80 frames in 1.2 s, or in 1.2/W s
    assert fast_create.pose == pytest.approx(slow_create.pose, abs=2e-3)
    n = min(len(fast), len(slow))
    assert [f["distance_mm"] for f in fast[:n]] == pytest.approx([f["distance_mm"] for f in slow[:n]], abs=1)


def odometry_of(frames: list, create: FakeCreate) -> tuple[float, float, float]:
    odometry = Create1Odometry(axle_m=create.spec.axle_m)
    for f in frames:   # the driver's rule: each frame is 15 ms of the commanded wheel speeds
        odometry.update(f["distance_mm"], f["angle_deg"], f["requested_right_velocity_mm_s"],
                        f["requested_left_velocity_mm_s"], 0.015)
    return odometry.pose.x, odometry.pose.y, odometry.pose.yaw


@pytest.mark.parametrize("speedup", [4.0, 8.0])
def test_the_drivers_odometry_of_a_dilated_stream_is_that_of_1x(speedup):
    at_1x = odometry_of(*drive_and_read(1.0, 2.0))
    dilated = odometry_of(*drive_and_read(speedup, 2.0 / speedup))
    assert dilated == pytest.approx(at_1x, abs=3e-3)


def test_the_laser_scans_w_times_as_often_with_its_clock_in_real_milliseconds():
    urg = FakeUrg(speedup=4.0)
    (ack,) = [scip.parse_reply(r) for r in scip.ReplyFramer().feed(urg.feed(b"MD0044072500000\n", 0.0))]
    assert ack.status == "00"
    out = b"".join(urg.tick(t) for t in np.arange(0.0, 1.0, 0.001))
    frames = [scip.parse_scan(scip.parse_reply(r)) for r in scip.ReplyFramer().feed(out)]
    assert 37 <= len(frames) <= 39                              # 40 scans a second (10 at 1x), from the 2nd period
    gaps = np.diff([f.timestamp_ms for f in frames])
    assert set(gaps.tolist()) <= {24, 25, 26}                   # 25 real ms apart


def test_the_simulated_labs_lab_file_ramps_commands_in_the_hosts_time(tmp_path):
    lab = load_lab_config(LAB)
    doc = FakeLab(lab, tmp_path, speedup=8.0, wheel_speedup=4.0, sensors=False).lab_file()
    source = yaml.safe_load(LAB.read_text())["motion_limits"]
    assert doc["motion_limits"]["wheel_accel_mps2"] == pytest.approx(4.0 * source["wheel_accel_mps2"])
    assert doc["motion_limits"]["wheel_speed_mps"] == source["wheel_speed_mps"]   # a command's speed is the lab's own
    assert doc["time_dilation"] == 4.0        # the robots' camera poses are judged at 4x their speed
    assert load_lab_config(FakeLab(lab, tmp_path, speedup=8.0, wheel_speedup=4.0, sensors=False)
                           .write(tmp_path / "sim.yaml")).time_dilation == 4.0
