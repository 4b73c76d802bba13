"""`m3lab arm ...` against the simulated bus: JSON shapes, exit code 2 with one line, config files kept."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from m3lab.cli.main import main
from m3lab.drivers.crustcrawler import control_table as ct
from m3lab.drivers.crustcrawler.config import load_config
from m3lab.drivers.crustcrawler.protocol1 import Instruction
from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.pty_device import Faults, PtyDevice


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["arm", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_ping_json_lists_the_servos_and_models(capsys: pytest.CaptureFixture[str]) -> None:
    bus = AxBus([AxServo(1, 18), AxServo(2, 12), AxServo(6, 18)])
    with PtyDevice(bus) as dev:
        code, out, _ = run(capsys, "ping", "--port", dev.path, "--json")
    assert code == 0
    assert json.loads(out) == {"servos": [{"id": 1, "model": 18}, {"id": 2, "model": 12}, {"id": 6, "model": 18}]}


@pytest.mark.parametrize(
    "faults, message",
    [(Faults(no_reply=True), "no Dynamixel servo answered"), (Faults(corrupt_byte_rate=0.5, seed=1), "corrupt status packet")],
)
def test_a_bad_port_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str], bus: AxBus, faults: Faults,
                                          message: str) -> None:
    with PtyDevice(bus, faults) as dev:
        code, out, err = run(capsys, "ping", "--port", dev.path, "--json")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


def test_a_missing_port_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(capsys, "ping", "--port", str(tmp_path / "ttyUSB9"))
    assert code == 2 and err.count("\n") == 1 and "cannot open port" in err


def test_move_reaches_the_goal_and_reports_it(capsys: pytest.CaptureFixture[str], pty_bus: PtyDevice,
                                              bus: AxBus) -> None:
    code, out, _ = run(capsys, "move", "--port", pty_bus.path, "--joints-deg", "10,20,-30,5,-15",
                       "--gripper-deg", "12", "--speed-deg-s", "300", "--json")
    assert code == 0
    result = json.loads(out)
    step = 300.0 / 1024
    assert result["joints_deg"] == pytest.approx([10, 20, -30, 5, -15], abs=step)
    assert result["gripper_deg"] == pytest.approx(12, abs=step)
    assert all(s.get("moving") == 0 and s.get("torque_enable") == 1 for s in bus.servos)


def test_move_outside_the_limits_sends_no_goal(capsys: pytest.CaptureFixture[str], pty_bus: PtyDevice,
                                               bus: AxBus) -> None:
    code, _, err = run(capsys, "move", "--port", pty_bus.path, "--joints-deg", "0,0,0,170,0")
    assert code == 2 and "wrist_pitch would be 170.0 deg" in err
    assert not any(p.instruction == Instruction.SYNC_WRITE and p.params[0] == 30 for p in bus.log)


def test_move_refuses_a_wrong_device(capsys: pytest.CaptureFixture[str]) -> None:
    bus = AxBus([AxServo(i, 12) for i in range(1, 6)] + [AxServo(6, 29)])
    with PtyDevice(bus) as dev:
        code, _, err = run(capsys, "move", "--port", dev.path, "--joints-deg", "0,0,0,0,0")
    assert code == 2 and "servo 6" in err and "not an AX servo" in err


def test_state_reports_device_units(capsys: pytest.CaptureFixture[str], pty_bus: PtyDevice, bus: AxBus) -> None:
    bus.servo(4).voltage_v = 11.7
    bus.servo(4).temperature_c = 44
    code, out, _ = run(capsys, "state", "--port", pty_bus.path, "--json")
    assert code == 0
    row = json.loads(out)["servos"][3]
    assert (row["joint"], row["id"], row["voltage_mv"], row["temperature_c"], row["position_ticks"]) == (
        "wrist_pitch", 4, 11700, 44, 512)


def test_calibrate_offsets_writes_the_config_with_overwrite_only(
    capsys: pytest.CaptureFixture[str], pty_bus: PtyDevice, bus: AxBus, tmp_path: Path
) -> None:
    cfg_path = tmp_path / "arm.yaml"
    assert main(["arm", "write-config", "--out", str(cfg_path)]) == 0
    original = cfg_path.read_text()
    for servo, ticks in zip(bus.servos, (520, 500, 530, 512, 490, 600)):
        servo.place(ticks)  # the arm held by hand in its zero pose, servos a little off centre
    code, _, err = run(capsys, "calibrate-offsets", "--port", pty_bus.path, "--config", str(cfg_path), "--yes")
    assert code == 2 and "use --overwrite" in err and cfg_path.read_text() == original
    code, out, _ = run(capsys, "calibrate-offsets", "--port", pty_bus.path, "--config", str(cfg_path), "--yes",
                       "--overwrite", "--json")
    assert code == 0
    result = json.loads(out)
    assert result["config"] == str(cfg_path)
    cfg = load_config(cfg_path)
    got = [j.offset_rad for j in (*cfg.joints, cfg.gripper)]
    assert got == pytest.approx([(t - 512) * ct.RAD_PER_TICK for t in (520, 500, 530, 512, 490, 600)], abs=1e-6)
    assert result["offsets_deg"]["base_yaw"] == pytest.approx(math.degrees(8 * ct.RAD_PER_TICK), abs=0.01)
    assert all(s.get("torque_enable") == 1 for s in bus.servos)  # held where it was put


def test_calibrate_offsets_refuses_an_offset_past_the_servo_range(
    capsys: pytest.CaptureFixture[str], pty_bus: PtyDevice, bus: AxBus, tmp_path: Path
) -> None:
    out_path = tmp_path / "arm.yaml"
    bus.servo(1).place(900)  # 114 deg off centre: the base's +-143 deg limits would not fit
    code, _, err = run(capsys, "calibrate-offsets", "--port", pty_bus.path, "--out", str(out_path), "--yes")
    assert code == 2 and "base_yaw" in err and "150 deg" in err
    assert not out_path.exists()


def test_set_id_and_set_baud(capsys: pytest.CaptureFixture[str], pty_bus: PtyDevice, bus: AxBus) -> None:
    code, out, _ = run(capsys, "set-id", "--port", pty_bus.path, "--id", "6", "--new-id", "7", "--json")
    assert code == 0 and json.loads(out) == {"old_id": 6, "id": 7, "model": 12}
    code, _, err = run(capsys, "set-id", "--port", pty_bus.path, "--id", "7", "--new-id", "1")
    assert code == 2 and "already taken" in err
    code, out, _ = run(capsys, "set-baud", "--port", pty_bus.path, "--id", "7", "--new-baud", "57600", "--json")
    assert code == 0 and json.loads(out)["verified"] is True
    assert bus.servo(7).get("baud_rate") == 34


def test_help_names_the_port_option(capsys: pytest.CaptureFixture[str]) -> None:
    for action in ("ping", "move", "state", "set-id", "set-baud", "calibrate-offsets", "torque"):
        assert main(["arm", action, "--help"]) == 0 and "--port" in capsys.readouterr().out


def test_ik_and_fk_agree_and_refuse_out_of_reach(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "ik", "--xyz-m", "0.2,0.05,0.03", "--pitch-deg", "90", "--json")
    assert code == 0
    joints = json.loads(out)["joints_deg"]
    code, out, _ = run(capsys, "fk", "--joints-deg", ",".join(str(a) for a in joints), "--json")
    pose = json.loads(out)
    assert pose["xyz_m"] == pytest.approx([0.2, 0.05, 0.03], abs=1e-4) and pose["pitch_deg"] == pytest.approx(90, abs=1e-2)
    code, _, err = run(capsys, "ik", "--xyz-m", "0.9,0,0")
    assert code == 2 and "reaches" in err and err.count("\n") == 1


def test_move_tool_reaches_the_grasp_point(arm) -> None:  # type: ignore[no-untyped-def]
    from m3lab.drivers.crustcrawler.kinematics import ToolPose, tool_pose

    target = ToolPose(0.18, -0.06, 0.05, math.pi / 2)
    arm.move_tool(target, speed_rad_s=6.0)
    reached = tool_pose(arm.config, arm.joint_positions())
    assert (reached.x, reached.y, reached.z) == pytest.approx((0.18, -0.06, 0.05), abs=0.005)  # within servo ticks


def test_torque_off_then_on_holds_where_it_stands(capsys: pytest.CaptureFixture[str], pty_bus: PtyDevice,
                                                 bus: AxBus) -> None:
    assert run(capsys, "torque", "--port", pty_bus.path, "off")[0] == 0
    assert all(s.get("torque_enable") == 0 for s in bus.servos)
    bus.servo(3).place(600)  # pushed by hand while limp
    code, out, _ = run(capsys, "torque", "--port", pty_bus.path, "on", "--json")
    assert code == 0 and json.loads(out) == {"torque": "on", "ids": [1, 2, 3, 4, 5, 6]}
    assert all(s.get("torque_enable") == 1 for s in bus.servos)
    assert bus.servo(3).get("goal_position") == 600  # no jump back to the old goal


# these tests move simulated devices: motion is allowed for them (and their subprocesses)
pytestmark = pytest.mark.usefixtures("allow_motion")
