"""`m3lab arm ...`: diagnostics and set-up of the CrustCrawler arm's AX servos, in the servos' own units.

Every subcommand takes `--port URL` (default: $M3LAB_PORT_ARM). A port that does not answer,
a wrong device or a corrupt packet is one line on stderr and exit code 2. A motion that fails
or is interrupted holds the arm (torque on at its present position) before exiting, on SIGINT,
SIGTERM and SIGHUP too (`m3lab.runtime.safety`). `move`, `torque on` and `calibrate-offsets`
need motion allowed (`allow_motion: true` in `--lab FILE`, or M3LAB_ALLOW_MOTION=1) and hold the
servos to the lab's speed limit.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import finite_float, positive_float, positive_int, servo_id
from m3lab.cli.output import print_json, print_table
from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError, DeviceError, M3labError
from m3lab.runtime.motion import MotionLimits, require_motion
from m3lab.runtime.safety import Safeguard

if TYPE_CHECKING:
    from m3lab.drivers.crustcrawler.arm import Arm
    from m3lab.drivers.crustcrawler.config import ArmConfig


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("arm", help="CrustCrawler arm (Dynamixel AX servos): ping, move, set-up")
    parser.defer(_add_actions)


def _add_actions(parser: argparse.ArgumentParser) -> None:
    from m3lab.drivers.crustcrawler import control_table as ct

    cmds = parser.add_subparsers(dest="arm_command", metavar="ACTION", required=True)

    p = _add(cmds, "ping", "list the servos that answer, with their model numbers", cmd_ping)
    p.add_argument("--ids", type=_int_list, help="ids to ping (default: the config's servo ids)")
    p.add_argument("--scan", action="store_true", help="ping every id 0..253 (about 9 s at the SDK's timeout)")

    p = _add(cmds, "state", "one reading of every servo: position, speed, load, voltage, temperature", cmd_state)

    p = _add(cmds, "move", "set the goal positions and wait until the servos stop moving", cmd_move, motion=True)
    p.add_argument("--joints-deg", type=_float_list, required=True, metavar="J1,J2,J3,J4,J5",
                   help="joint angles in degrees: base yaw, shoulder, elbow, wrist pitch, wrist roll")
    p.add_argument("--gripper-deg", type=finite_float, help="gripper angle in degrees")
    p.add_argument("--speed-deg-s", type=positive_float, help="servo moving speed in deg/s (default: the config's)")
    p.add_argument("--timeout-s", type=positive_float, default=15.0, help="give up waiting after this long (default 15)")

    p = _add(cmds, "torque", "switch the torque of every servo on or off", cmd_torque, motion=True)
    p.add_argument("state", choices=["on", "off"], help="on: hold where each servo stands; off: limp")

    p = _add(cmds, "set-id", "give one servo a new id (only that servo need be on the bus)", cmd_set_id)
    p.add_argument("--id", dest="old_id", type=servo_id, required=True, help="the servo's present id")
    p.add_argument("--new-id", type=servo_id, required=True, help="the id to give it (0..253, must be free)")

    p = _add(cmds, "set-baud", "set one servo's baud rate (EEPROM)", cmd_set_baud)
    p.add_argument("--id", dest="servo_id", type=servo_id, required=True, help="the servo's id")
    p.add_argument("--new-baud", type=int, required=True, choices=sorted(ct.STANDARD_BAUDS),
                   help="the new rate in bit/s")

    p = _add(cmds, "calibrate-offsets", "record the joint offsets with the arm held in its zero pose",
             cmd_calibrate, motion=True)
    p.add_argument("--out", type=Path, help="config file to write (default: --config, which needs --overwrite)")
    p.add_argument("--overwrite", action="store_true", help="replace the config file if it exists")
    p.add_argument("--yes", action="store_true", help="do not wait for Enter: the arm is already in its zero pose")

    p = cmds.add_parser("ik", help="joint angles for a grasp point and tool pitch (no port needed)")
    p.add_argument("--xyz-m", type=_float_list, required=True, metavar="X,Y,Z", help="grasp point in the arm frame, metres")
    p.add_argument("--pitch-deg", type=finite_float, default=90.0, help="tool pitch below horizontal (90 = from above)")
    p.add_argument("--roll-deg", type=finite_float, default=0.0, help="tool roll about its axis")
    p.add_argument("--config", type=Path, help="arm config YAML (default: built-in)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.set_defaults(func=cmd_ik)

    p = cmds.add_parser("fk", help="grasp point and tool pitch for joint angles (no port needed)")
    p.add_argument("--joints-deg", type=_float_list, required=True, metavar="J1,J2,J3,J4,J5",
                   help="joint angles in degrees: base yaw, shoulder, elbow, wrist pitch, wrist roll")
    p.add_argument("--config", type=Path, help="arm config YAML (default: built-in)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.set_defaults(func=cmd_fk)

    p = cmds.add_parser("write-config", help="write the default arm config (to edit with the lab's measurements)")
    p.add_argument("--out", type=Path, required=True, help="file to write")
    p.add_argument("--overwrite", action="store_true", help="replace the file if it exists")
    p.set_defaults(func=cmd_write_config)


def _add(cmds: argparse._SubParsersAction, name: str, text: str, func, motion: bool = False) -> argparse.ArgumentParser:  # type: ignore[no-untyped-def]
    p = cmds.add_parser(name, help=text, description=text)
    p.add_argument("--port", default=os.environ.get("M3LAB_PORT_ARM"),
                   help="pyserial URL or device of the servo bus (default: $M3LAB_PORT_ARM)")
    p.add_argument("--config", type=Path, help="arm config YAML (default: built-in ids 1-6, sign +1, offset 0)")
    p.add_argument("--baud", type=positive_int, help="bus baud rate (default: the config's, 1000000)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    if motion:
        p.add_argument("--lab", metavar="FILE", help="the lab file: its allow_motion and motion_limits")
    p.set_defaults(func=func, moves=motion)
    return p


def _int_list(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _float_list(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if any(not math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"angles must be finite, got {text!r}")
    return values


def _config(args: argparse.Namespace) -> ArmConfig:
    from m3lab.drivers.crustcrawler.config import default_config, load_config

    return load_config(args.config) if args.config else default_config()


def _arm(args: argparse.Namespace, cfg: ArmConfig | None = None, limits: MotionLimits | None = None) -> Arm:
    from m3lab.drivers.crustcrawler.arm import Arm

    if not args.port:
        raise DeviceError("no port given: pass --port URL or set M3LAB_PORT_ARM")
    return Arm(args.port, cfg or _config(args), baudrate=args.baud, **(limits or MotionLimits()).arm_kwargs())


# --- commands -------------------------------------------------------------------------

def cmd_ping(args: argparse.Namespace) -> int:
    from m3lab.drivers.crustcrawler import control_table as ct

    with _arm(args) as arm:
        ids = range(0, 254) if args.scan else (args.ids or arm.config.servo_ids)
        found = arm.scan(ids)
    if not found:
        raise DeviceError(f"no Dynamixel servo answered on {args.port} at {arm.baudrate} baud (ids tried: {_span(ids)})")
    servos = [{"id": i, "model": m} for i, m in found]
    if args.json:
        print_json({"servos": servos})
    else:
        print_table(["id", "model", "name"], [[i, m, ct.MODEL_NAMES.get(m, "not an AX servo")] for i, m in found])
    return 0


def _span(ids) -> str:  # type: ignore[no-untyped-def]
    ids = list(ids)
    return f"{ids[0]}..{ids[-1]}" if len(ids) > 3 else ", ".join(map(str, ids))


def cmd_state(args: argparse.Namespace) -> int:
    from m3lab.drivers.crustcrawler import control_table as ct
    from m3lab.drivers.crustcrawler.protocol1 import ErrorFlag

    with _arm(args) as arm:
        arm.check_servos()
        rows = []
        for joint in (*arm.config.joints, arm.config.gripper):
            fields = arm.read_state_raw(joint.servo_id)
            rows.append({
                "joint": joint.name,
                "id": joint.servo_id,
                "position_ticks": fields["present_position"],
                "position_deg": round(math.degrees(ct.AX["present_position"].to_si(fields["present_position"])), 2),
                "joint_deg": round(math.degrees(joint.from_servo(ct.AX["present_position"].to_si(fields["present_position"]))), 2),
                "speed_rpm": round(ct.AX["present_speed"].to_si(fields["present_speed"]) * 60 / (2 * math.pi), 2),
                "load_pct": round(100 * ct.AX["present_load"].to_si(fields["present_load"]), 1),
                "voltage_mv": fields["present_voltage"] * 100,
                "temperature_c": fields["present_temperature"],
                "moving": bool(fields["moving"]),
                "alarms": arm.stats.alarms.get(joint.servo_id, ErrorFlag.NONE).describe(),
            })
    if args.json:
        print_json({"servos": rows})
    else:
        keys = list(rows[0])
        print_table(keys, [[r[k] for k in keys] for r in rows])
    return 0


def cmd_move(args: argparse.Namespace) -> int:
    cfg = _config(args)
    if len(args.joints_deg) != len(cfg.joints):
        raise ConfigError(f"--joints-deg needs {len(cfg.joints)} angles (J1..J5), got {len(args.joints_deg)}")
    q = [math.radians(a) for a in args.joints_deg]
    gripper = math.radians(args.gripper_deg) if args.gripper_deg is not None else None
    speed = math.radians(args.speed_deg_s) if args.speed_deg_s else None
    limits = require_motion("m3lab arm move", args.lab)
    with Safeguard() as guard, _arm(args, cfg, limits) as arm:
        guard.watch(arm)
        arm.check_servos()
        took = arm.move(q, gripper, speed, args.timeout_s)
        with arm.motion_guard():
            reached = [round(math.degrees(a), 2) for a in arm.joint_positions()]
            grip = round(math.degrees(arm.gripper_position()), 2)
    result = {"joints_deg": reached, "gripper_deg": grip, "time_s": round(took, 3)}
    if args.json:
        print_json(result)
    else:
        print(f"reached joints {reached} deg, gripper {grip} deg in {took:.2f} s")
    return 0


def cmd_torque(args: argparse.Namespace) -> int:
    if args.state == "on":
        require_motion("m3lab arm torque on", args.lab)
    with _arm(args) as arm:
        arm.check_servos()
        if args.state == "on":
            missing = arm.hold()  # torque on where it stands: never jump to a stale goal
            if missing:
                raise DeviceError(f"servos {missing} on {args.port} did not answer; the others hold")
        else:
            arm.torque(False)
    if args.json:
        print_json({"torque": args.state, "ids": arm.config.servo_ids})
    else:
        print(f"torque {args.state} for servos {arm.config.servo_ids}")
    return 0


def cmd_set_id(args: argparse.Namespace) -> int:
    from m3lab.drivers.crustcrawler import control_table as ct

    with _arm(args) as arm:
        model = arm.set_id(args.old_id, args.new_id)
    if args.json:
        print_json({"old_id": args.old_id, "id": args.new_id, "model": model})
    else:
        print(f"servo {args.old_id} is now id {args.new_id} (model {model}, {ct.MODEL_NAMES.get(model, '?')})")
    return 0


def cmd_set_baud(args: argparse.Namespace) -> int:
    from m3lab.drivers.crustcrawler.arm import Arm

    with _arm(args) as arm:
        arm.set_baud(args.servo_id, args.new_baud)
    with Arm(args.port, arm.config, baudrate=args.new_baud) as check:
        answered = bool(check.scan([args.servo_id]))
    if not answered:
        raise DeviceError(f"servo {args.servo_id} took baud {args.new_baud} but does not answer at it on {args.port}")
    if args.json:
        print_json({"id": args.servo_id, "baud": args.new_baud, "verified": answered})
    else:
        print(f"servo {args.servo_id} now talks at {args.new_baud} baud (checked with a ping at that rate)")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from m3lab.drivers.crustcrawler.config import config_to_dict, parse_config, save_config

    out = args.out or args.config
    if out is None:
        raise ConfigError("calibrate-offsets needs --out FILE or --config FILE to write the offsets to")
    prepare_output(out, overwrite=args.overwrite)  # before the torque goes off
    cfg = _config(args)
    limits = require_motion("m3lab arm calibrate-offsets (it holds the arm at the end)", args.lab)
    with _arm(args, cfg, limits) as arm:
        arm.check_servos()
        arm.torque(False)
        if not args.yes:
            print("torque is off: put the arm in its zero pose (upright, every joint straight, gripper at its zero) "
                  "and press Enter", file=sys.stderr)
            try:
                input()
            except EOFError:
                raise M3labError("no answer on stdin: calibration cancelled (use --yes if the arm is in place)") from None
        offsets = {j.name: arm.servo_position(j.servo_id) for j in (*cfg.joints, cfg.gripper)}
        arm.hold()
    # each joint reads 0 in the zero pose: offset = servo angle there (the sign does not enter at q = 0)
    new = parse_config(config_to_dict(cfg.with_offsets(offsets)), "calibrated config")
    save_config(new, out)
    result = {"config": str(out),
              "offsets_deg": {k: round(math.degrees(v), 2) for k, v in offsets.items()}}
    if args.json:
        print_json(result)
    else:
        print(f"wrote offsets to {out}")
        print_table(["joint", "offset_deg"], list(result["offsets_deg"].items()))
    return 0


def cmd_ik(args: argparse.Namespace) -> int:
    from m3lab.drivers.crustcrawler.kinematics import ToolPose, inverse

    if len(args.xyz_m) != 3:
        raise ConfigError(f"--xyz-m needs 3 numbers, got {len(args.xyz_m)}")
    target = ToolPose(*args.xyz_m, math.radians(args.pitch_deg), math.radians(args.roll_deg))
    q = inverse(_config(args), target)
    joints = [round(math.degrees(a), 3) for a in q]
    if args.json:
        print_json({"joints_deg": joints})
    else:
        print(",".join(f"{a:g}" for a in joints))
    return 0


def cmd_fk(args: argparse.Namespace) -> int:
    from m3lab.drivers.crustcrawler.kinematics import tool_pose

    cfg = _config(args)
    if len(args.joints_deg) != len(cfg.joints):
        raise ConfigError(f"--joints-deg needs {len(cfg.joints)} angles (J1..J5), got {len(args.joints_deg)}")
    pose = tool_pose(cfg, [math.radians(a) for a in args.joints_deg])
    result = {"xyz_m": [round(v, 5) for v in (pose.x, pose.y, pose.z)],
              "pitch_deg": round(math.degrees(pose.pitch), 3), "roll_deg": round(math.degrees(pose.roll), 3)}
    if args.json:
        print_json(result)
    else:
        print(f"grasp point {result['xyz_m']} m, pitch {result['pitch_deg']} deg, roll {result['roll_deg']} deg")
    return 0


def cmd_write_config(args: argparse.Namespace) -> int:
    from m3lab.drivers.crustcrawler.config import default_config, save_config

    save_config(default_config(), prepare_output(args.out, overwrite=args.overwrite))
    print(f"wrote the default arm config to {args.out}", file=sys.stderr)
    return 0
