"""`m3lab behave align|pickup`: run a behaviour state machine on a robot's devices.

`align` squares the robot up to the flat face ahead (a parts cache, the structure's base) with
its laser and stops at `--target-m` from it. It drives the Create, so Ctrl-C or any error stops
the wheels before the process exits. Exit 0 when aligned, 1 when the behaviour failed (the
face was lost or the time ran out), 2 for bad input or a device that does not answer.
`pickup` aligns to the cache at the arm's reach, then takes the tile on it and lifts it; it
also moves the arm, which is held (torque on where it is) on Ctrl-C or any error.
"""

from __future__ import annotations

import argparse
import os
import sys

from m3lab.behaviours.align import AlignSettings, LrfAlign
from m3lab.behaviours.cycle import FetchAndPlace, Layout
from m3lab.behaviours.lrf_face import Face
from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT, PICKUP_DISTANCE_M
from m3lab.behaviours.runner import run_alignment
from m3lab.cli.output import print_json, print_table
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.config import parse_pose2d
from m3lab.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("behave", help="run a behaviour state machine (LRF alignment) on a robot's devices")
    cmds = parser.add_subparsers(dest="behaviour", metavar="BEHAVIOUR", required=True)
    text = "square up to the face ahead with the laser and stop at a set distance from it (drives the Create)"
    p = cmds.add_parser("align", help=text, description=text)
    _ports(p)
    p.add_argument("--target-m", type=float, default=AlignSettings.target_m,
                   help=f"laser-to-face distance to stop at, m (default {AlignSettings.target_m})")
    p.add_argument("--timeout-s", type=float, default=AlignSettings.timeout_s,
                   help=f"give up after this long, s (default {AlignSettings.timeout_s:g})")
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    p.set_defaults(func=cmd_align)

    text = ("align to the parts cache ahead, then take the tile on it with the arm and lift it "
            "(drives the Create and moves the arm)")
    p = cmds.add_parser("pickup", help=text, description=text)
    _ports(p, arm=True)
    p.add_argument("--target-m", type=float, default=PICKUP_DISTANCE_M,
                   help=f"laser-to-cache distance to align to, m (default {PICKUP_DISTANCE_M}, in the arm's reach)")
    p.add_argument("--timeout-s", type=float, default=AlignSettings.timeout_s, help="alignment time limit, s")
    p.add_argument("--arm-config", help="arm config YAML (default: the public Smart Arm geometry)")
    p.add_argument("--laser-mount", default=_pose_text(DEFAULT_LASER_MOUNT), metavar="X,Y,YAW",
                   help="where the URG sits on base_link, m and rad (default %(default)s: measure it on the robot)")
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    p.set_defaults(func=cmd_pickup)

    text = ("fetch one tile and place it: go to the parts cache, align, take the tile, go to the "
            "structure, align to its base, place the tile (drives the Create and moves the arm)")
    p = cmds.add_parser("cycle", help=text, description=text)
    _ports(p, arm=True)
    p.add_argument("--start", required=True, metavar="X,Y,YAW",
                   help="the robot's pose in the world now (from the overhead cameras or the operator), m and rad")
    scene = Layout.default_scene()
    p.add_argument("--cache-approach", default=_pose_text(scene.cache_approach), metavar="X,Y,YAW",
                   help="world pose in front of the parts cache (default %(default)s: the simulated scene's)")
    p.add_argument("--structure-approach", default=_pose_text(scene.structure_approach), metavar="X,Y,YAW",
                   help="world pose in front of the structure's base (default %(default)s: the simulated scene's)")
    p.add_argument("--arm-config", help="arm config YAML (default: the public Smart Arm geometry)")
    p.add_argument("--laser-mount", default=_pose_text(DEFAULT_LASER_MOUNT), metavar="X,Y,YAW",
                   help="where the URG sits on base_link, m and rad (default %(default)s: measure it on the robot)")
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    p.set_defaults(func=cmd_cycle)


def _pose_text(pose: tuple[float, float, float]) -> str:
    return ",".join(f"{v:g}" for v in pose)


def _ports(p: argparse.ArgumentParser, arm: bool = False) -> None:
    p.add_argument("--create", default=os.environ.get("M3LAB_PORT_CREATE"),
                   help="pyserial URL or device of the Create (default: $M3LAB_PORT_CREATE)")
    p.add_argument("--urg", default=os.environ.get("M3LAB_PORT_URG"),
                   help="pyserial URL or device of the URG (default: $M3LAB_PORT_URG)")
    if arm:
        p.add_argument("--arm", default=os.environ.get("M3LAB_PORT_ARM"),
                       help="pyserial URL or device of the arm's Dynamixel bus (default: $M3LAB_PORT_ARM)")
    p.add_argument("--model", choices=("create1", "create2"), default="create1", help="which Create")


def _require_ports(args: argparse.Namespace, names: tuple[str, ...]) -> None:
    for name in names:
        if not getattr(args, name):
            raise ConfigError(f"no {name} port: give --{name} URL or set M3LAB_PORT_{name.upper()}")


def _align(args: argparse.Namespace, settings: AlignSettings):  # type: ignore[no-untyped-def]
    shown = [""]

    def progress(machine: LrfAlign, face: Face | None) -> None:
        if machine.state != shown[0]:
            shown[0] = machine.state
            seen = "no face" if face is None else f"face at {face.distance_m:.3f} m, {face.yaw_rad:+.3f} rad"
            print(f"align: {machine.state} ({seen})", file=sys.stderr)

    with Create(args.create, args.model) as create, Urg(args.urg, sync_clock=False) as urg:
        create.safe()
        return run_alignment(create, urg, settings, on_scan=progress)


def cmd_align(args: argparse.Namespace) -> int:
    settings = AlignSettings(target_m=args.target_m, timeout_s=args.timeout_s)  # checked before anything moves
    _require_ports(args, ("create", "urg"))
    outcome = _align(args, settings)
    result = outcome.to_json()
    if args.json:
        print_json(result)
    else:
        face = result.pop("face") or {}
        print_table(["quantity", "value"], [*result.items(), *((f"face {k}", v) for k, v in face.items())])
    if not outcome.aligned:
        print(f"m3lab behave align: not aligned: {outcome.reason}", file=sys.stderr)
        return 1
    return 0


def cmd_pickup(args: argparse.Namespace) -> int:
    from m3lab.behaviours.runner import run_pickup
    from m3lab.drivers.crustcrawler.arm import Arm
    from m3lab.drivers.crustcrawler.config import default_config, load_config

    settings = AlignSettings(target_m=args.target_m, timeout_s=args.timeout_s)
    mount = parse_pose2d(args.laser_mount, "--laser-mount")
    config = load_config(args.arm_config) if args.arm_config else default_config()
    _require_ports(args, ("create", "urg", "arm"))
    aligned = _align(args, settings)
    result: dict = {"align": aligned.to_json(), "pickup": None}
    if aligned.aligned:
        with Arm(args.arm, config) as arm:
            picked = run_pickup(arm, aligned.face, mount,
                                on_step=lambda m: print(f"pickup: {m.state}", file=sys.stderr))
        result["pickup"] = picked.to_json()
    if args.json:
        print_json(result)
    else:
        rows = [(f"align {k}", v) for k, v in result["align"].items() if k != "face"]
        rows += [(f"pickup {k}", v) for k, v in (result["pickup"] or {}).items()]
        print_table(["quantity", "value"], rows)
    if not aligned.aligned:
        print(f"m3lab behave pickup: not aligned: {aligned.reason}", file=sys.stderr)
        return 1
    if not result["pickup"]["holding"]:
        print(f"m3lab behave pickup: no tile: {result['pickup']['reason']}", file=sys.stderr)
        return 1
    return 0


def cmd_cycle(args: argparse.Namespace) -> int:
    from m3lab.behaviours.runner import run_fetch_and_place
    from m3lab.drivers.crustcrawler.arm import Arm
    from m3lab.drivers.crustcrawler.config import default_config, load_config

    start = parse_pose2d(args.start, "--start")
    layout = Layout(parse_pose2d(args.cache_approach, "--cache-approach"),
                    parse_pose2d(args.structure_approach, "--structure-approach"))
    mount = parse_pose2d(args.laser_mount, "--laser-mount")
    config = load_config(args.arm_config) if args.arm_config else default_config()
    _require_ports(args, ("create", "urg", "arm"))

    def progress(machine: FetchAndPlace) -> None:
        step, seconds = machine.steps[-1]
        print(f"cycle: {step} done in {seconds:.1f} s, now {machine.state}", file=sys.stderr)

    with Create(args.create, args.model) as create, Urg(args.urg, sync_clock=False) as urg, \
            Arm(args.arm, config) as arm:
        create.safe()
        outcome = run_fetch_and_place(create, urg, arm, layout, start, mount, on_step=progress)
    result = outcome.to_json()
    if args.json:
        print_json(result)
    else:
        print_table(["step", "seconds"], [(s["step"], s["elapsed_s"]) for s in result["steps"]])
    if not outcome.done:
        print(f"m3lab behave cycle: not done: {outcome.reason}", file=sys.stderr)
        return 1
    return 0
