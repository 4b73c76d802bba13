"""dynamixel-sdk driven against the simulated AX bus on a pty (never loop://, whose echo would "succeed")."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest
from dynamixel_sdk import COMM_SUCCESS

from m3lab.drivers.crustcrawler import control_table as ct
from m3lab.drivers.crustcrawler import protocol1 as p1
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.crustcrawler.config import default_config
from m3lab.drivers.crustcrawler.kinematics import UnreachableError
from m3lab.drivers.crustcrawler.protocol1 import ErrorFlag, Instruction
from m3lab.drivers.crustcrawler.sdk_port import UrlPortHandler
from m3lab.errors import DeviceError, ProtocolError
from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.pty_device import Faults, PtyDevice

TICK = ct.RAD_PER_TICK


def test_sdk_ping_sends_ping_then_reads_the_model(arm: Arm, bus: AxBus) -> None:
    assert arm.ping(3) == 12
    assert [(p.id, p.instruction, p.params) for p in list(bus.log)[-2:]] == [
        (3, Instruction.PING, b""), (3, Instruction.READ, bytes([0, 2]))
    ]


def test_scan_finds_each_servo_and_its_model() -> None:
    bus = AxBus([AxServo(1, 18), AxServo(4, 12)])
    with PtyDevice(bus) as dev, Arm(dev.path) as arm:
        assert arm.scan(range(0, 6)) == [(1, 18), (4, 12)]


def test_sync_write_moves_every_servo_and_gets_no_status_back(arm: Arm, bus: AxBus) -> None:
    arm.torque(True)
    arm.set_speed(2.0)
    q = [0.3, -0.2, 0.5, 0.1, -0.4]
    arm.set_joint_goals(q, gripper=0.2)
    time.sleep(0.05)
    assert arm.port.ser.in_waiting == 0  # a broadcast is never answered
    assert bus.log[-1].instruction == Instruction.SYNC_WRITE and bus.log[-1].id == p1.BROADCAST_ID
    arm.wait_until_stopped(timeout_s=5.0)
    assert arm.joint_positions() == pytest.approx(q, abs=TICK)
    assert arm.gripper_position() == pytest.approx(0.2, abs=TICK)


def test_servos_move_at_their_moving_speed(arm: Arm, bus: AxBus) -> None:
    arm.torque(True, [1])
    arm.set_speed(1.0, [1])
    start = time.monotonic()
    arm.write_raw(1, "goal_position", ct.AX["goal_position"].from_si(1.0))
    state = arm.servo_state(1)
    elapsed = time.monotonic() - start
    assert state.moving and state.speed_rad_s == pytest.approx(1.0, rel=0.02)
    time.sleep(0.3)
    elapsed_late = time.monotonic() - start
    position = arm.servo_position(1)
    speed_units = round(1.0 / ct.RAD_S_PER_SPEED_UNIT)
    v = speed_units * ct.RAD_S_PER_SPEED_UNIT
    assert min(v * elapsed, 1.0) - 2 * TICK <= position <= v * elapsed_late + 0.05 + 2 * TICK


def test_reg_write_waits_for_action(arm: Arm, bus: AxBus) -> None:
    arm.torque(True, [2])
    goal = ct.AX["goal_position"].from_si(0.4)
    result, error = arm.packets.regWriteTxRx(arm.port, 2, 30, 2, list(goal.to_bytes(2, "little")))
    assert (result, error) == (COMM_SUCCESS, 0)
    assert arm.read_raw(2, "registered") == 1
    time.sleep(0.05)
    assert arm.read_raw(2, "present_position") == 512  # nothing moves before ACTION
    assert arm.packets.action(arm.port, p1.BROADCAST_ID) == COMM_SUCCESS
    arm.wait_until_stopped(3.0)
    assert arm.read_raw(2, "present_position") == goal and arm.read_raw(2, "registered") == 0


def test_status_return_level(arm: Arm, bus: AxBus) -> None:
    arm.write_raw(2, "status_return_level", 1)
    assert arm.read_raw(2, "status_return_level") == 1  # READ still answered
    with pytest.raises(DeviceError, match="does not answer"):
        arm.write_raw(2, "led", 1)  # a WRITE is no longer answered
    assert bus.servo(2).get("led") == 1  # but it was applied
    arm.check_servos()  # learns the level: writes are then read back instead of waiting for a status
    arm.write_raw(2, "led", 0)
    arm.set_torque_limit(0.5, [2])
    assert bus.servo(2).get("led") == 0 and bus.servo(2).get("torque_limit") == 512
    bus.servo(2).set("status_return_level", 0)
    arm.port.writePort(p1.ping(2))  # PING is answered at every level ...
    arm.port.setPacketTimeout(6)
    packet, result = arm.packets.rxPacket(arm.port)
    assert result == COMM_SUCCESS and bytes(packet) == p1.status(2)
    with pytest.raises(DeviceError, match="does not answer"):  # ... READ no longer
        arm.read_raw(2, "model_number")


def test_corrupt_instruction_gets_the_checksum_error_bit(arm: Arm) -> None:
    bad = bytearray(p1.read(1, 43, 1))
    bad[-1] ^= 0x55
    arm.port.writePort(bytes(bad))
    arm.port.setPacketTimeout(6)
    packet, result = arm.packets.rxPacket(arm.port)
    assert result == COMM_SUCCESS and ErrorFlag(packet[4]) == ErrorFlag.CHECKSUM


def test_goal_outside_the_angle_limits_is_refused_by_the_servo(arm: Arm) -> None:
    arm.write_raw(1, "ccw_angle_limit", 600)
    with pytest.raises(DeviceError, match="angle limit"):
        arm.write_raw(1, "goal_position", 700)


def test_targets_outside_the_joint_limits_are_refused_before_any_byte(arm: Arm, bus: AxBus) -> None:
    before = bus.instructions
    with pytest.raises(UnreachableError, match="elbow_pitch"):
        arm.set_joint_goals([0, 0, math.radians(170), 0, 0])
    with pytest.raises(UnreachableError, match="gripper"):
        arm.set_joint_goals([0, 0, 0, 0, 0], gripper=2.0)
    assert bus.instructions == before


def test_readings_in_si_with_the_joint_sign(bus: AxBus, pty_bus: PtyDevice) -> None:
    cfg = default_config()
    joints = list(cfg.joints)
    joints[1] = replace(joints[1], sign=-1, offset_rad=0.1)
    cfg = replace(cfg, joints=tuple(joints))
    bus.servo(2).external_load = -0.25
    bus.servo(2).voltage_v = 11.1
    bus.servo(2).temperature_c = 41
    with Arm(pty_bus.path, cfg) as arm:
        arm.torque(True, [2])
        state = arm.joint_states()["shoulder_pitch"]
        assert state.load == pytest.approx(0.25, abs=1 / 1023)  # clockwise on the servo, + for the joint
        assert (state.voltage_v, state.temperature_c) == (11.1, 41.0)
        assert state.position_rad == pytest.approx(0.1, abs=TICK / 2)  # servo at centre, offset 0.1, sign -1
        arm.set_joint_goals([0, 0.2, 0, 0, 0])
        arm.wait_until_stopped(3.0)
        assert bus.servo(2).get("present_position") == 512 + round((-0.2 + 0.1) / TICK)


def test_alarms_are_recorded_without_losing_the_reading(arm: Arm, bus: AxBus) -> None:
    bus.servo(3).voltage_v = 5.5
    assert arm.servo_state(3).voltage_v == 5.5
    assert arm.stats.alarms[3] == ErrorFlag.INPUT_VOLTAGE


def test_silent_port_is_a_device_error_after_the_sdk_timeout(bus: AxBus) -> None:
    with PtyDevice(bus, Faults(no_reply=True)) as dev, Arm(dev.path) as arm:
        start = time.monotonic()
        with pytest.raises(DeviceError, match="servo 1 .* does not answer"):
            arm.ping(1)
        # LATENCY_TIMER of 16 ms: the SDK waits 2 * 16 + 2 ms per try, and the driver tries twice
        assert time.monotonic() - start >= 2 * 0.034
        assert arm.stats.timeouts == 2


def test_latency_timer_sets_the_packet_timeout(pty_bus: PtyDevice) -> None:
    port = UrlPortHandler(pty_bus.path, latency_timer_ms=1.0)
    assert port.openPort()
    port.setPacketTimeout(8)
    assert port.packet_timeout == pytest.approx(8 * 10_000 / 1_000_000 + 2 * 1.0 + 2.0)
    port.closePort()


def test_corrupt_replies_are_a_protocol_error_and_counted(bus: AxBus) -> None:
    with PtyDevice(bus, Faults(corrupt_byte_rate=1.0, seed=3)) as dev, Arm(dev.path, latency_timer_ms=2) as arm:
        with pytest.raises(ProtocolError, match="corrupt status packet from servo 1"):
            arm.read_raw(1, "present_position")
        assert arm.stats.corrupt + arm.stats.timeouts == 2 and arm.stats.retries == 1


def test_loop_url_echo_is_not_taken_for_a_servo() -> None:
    """The SDK reads the echoed instruction as a status packet (its instruction byte as the error byte);
    the driver's error and model checks refuse it instead of "succeeding"."""
    with Arm("loop://") as arm:
        with pytest.raises(DeviceError, match="servo 1 on loop://"):
            arm.check_servos()


def test_hold_on_interrupt_keeps_the_arm_where_it_is(arm: Arm, bus: AxBus) -> None:
    arm.torque(True)
    arm.set_speed(0.5)
    with pytest.raises(KeyboardInterrupt):
        with arm.motion_guard():
            arm.set_joint_goals([1.0, 0, 0, 0, 0])
            time.sleep(0.2)
            arm.port.is_using = True  # as if Ctrl-C came in the middle of a transaction
            raise KeyboardInterrupt
    servo = bus.servo(1)
    assert servo.get("torque_enable") == 1
    held = servo.get("goal_position")
    assert 512 < held < ct.AX["goal_position"].from_si(1.0)  # stopped part-way, not at the old goal
    time.sleep(0.1)
    assert abs(servo.get("present_position") - held) <= 1 and not arm.is_moving()


def test_set_id_refuses_a_taken_id_and_moves_a_free_one(arm: Arm, bus: AxBus) -> None:
    with pytest.raises(DeviceError, match="already taken"):
        arm.set_id(6, 5)
    assert arm.set_id(6, 9) == 12
    assert [s.servo_id for s in bus.servos] == [1, 2, 3, 4, 5, 9]


def test_set_baud_changes_the_rate_the_servo_answers_at(bus: AxBus, pty_bus: PtyDevice) -> None:
    bus.line_baud = 1_000_000
    with Arm(pty_bus.path) as arm:
        arm.set_baud(6, 57_600)
        bus.line_baud = 1_000_000
        assert arm.scan([6]) == []
    bus.line_baud = 57_600  # the simulated line follows the host's rate (a pty has none of its own)
    with Arm(pty_bus.path, baudrate=57_600) as arm:
        assert arm.scan([1, 6]) == [(6, 12)]
        assert arm.read_raw(6, "baud_rate") == 34


def test_compliance_and_torque_limit_reach_every_servo(arm: Arm, bus: AxBus) -> None:
    arm.set_compliance(math.radians(2.0), 64)
    arm.set_torque_limit(0.25)
    margin = round(math.radians(2.0) / TICK)
    for s in bus.servos:
        assert (s.get("cw_compliance_margin"), s.get("ccw_compliance_margin")) == (margin, margin)
        assert (s.get("cw_compliance_slope"), s.get("ccw_compliance_slope")) == (64, 64)
        assert s.get("torque_limit") == round(0.25 * 1023)
    with pytest.raises(ProtocolError, match="torque_limit"):
        arm.set_torque_limit(1.5)


def test_overload_alarm_past_the_torque_limit(arm: Arm, bus: AxBus) -> None:
    arm.torque(True, [5])
    arm.set_torque_limit(0.2, [5])
    bus.servo(5).external_load = 0.4
    assert arm.servo_state(5).load == pytest.approx(0.4, abs=1 / 1023)
    assert arm.stats.alarms[5] == ErrorFlag.OVERLOAD


def test_move_sets_goals_before_torque_and_keeps_the_gripper(arm: Arm, bus: AxBus) -> None:
    gripper = bus.servo(6)
    gripper.place(600)  # opened by hand while limp; its goal register still says 512
    start = len(bus.log)
    arm.move([0.1, 0, 0, 0, 0], speed_rad_s=5.0)
    sent = list(bus.log)[start:]
    goal_at = next(i for i, p in enumerate(sent) if p.instruction == Instruction.SYNC_WRITE and p.params[0] == 30)
    torque_at = next(i for i, p in enumerate(sent) if p.instruction == Instruction.WRITE and p.params[0] == 24)
    assert goal_at < torque_at
    assert gripper.get("goal_position") == 600 and gripper.get("present_position") == 600



def test_a_reply_too_short_for_the_sdk_is_corrupt_and_tried_again(arm: Arm) -> None:
    """dynamixel-sdk indexes a reply shorter than it asked for (IndexError): on a loaded host an
    earlier try's late status packet (a ping's, no parameters) arrives after the flush before ping's
    read of the model number and is taken for its reply (seen in `m3lab check`). The driver counts
    it corrupt and tries again: an answer, or its own ProtocolError, never an IndexError."""
    from dynamixel_sdk import COMM_SUCCESS as OK

    replies = iter([IndexError("list index out of range"), (12, OK, 0)])

    def call():  # type: ignore[no-untyped-def]
        reply = next(replies)
        if isinstance(reply, Exception):
            raise reply
        return reply

    assert arm._transact("ping", 1, call) == 12 and arm.stats.corrupt == 1 and arm.stats.retries == 1

    def always_short():  # type: ignore[no-untyped-def]
        raise IndexError("list index out of range")

    with pytest.raises(ProtocolError, match="corrupt status packet from servo 1"):
        arm._transact("ping", 1, always_short)
