"""`m3lab behave align|pickup|cycle|patrol|scan|build`: run a behaviour state machine on a robot's devices.

`align` squares the robot up to the flat face ahead (a parts cache, the structure's base) with
its laser and stops at `--target-m` from it. It drives the Create, so Ctrl-C or any error stops
the wheels before the process exits. Exit 0 when aligned, 1 when the behaviour failed (the
face was lost or the time ran out), 2 for bad input or a device that does not answer.
`--log FILE` writes every state transition of every machine, one JSON object a line.
`pickup` aligns to the cache at the arm's reach, then takes the tile on it and lifts it; it
also moves the arm, which is held (torque on where it is) on Ctrl-C or any error.
Every behaviour moves the robot, so each needs motion allowed (`allow_motion: true` in `--lab
FILE`, or M3LAB_ALLOW_MOTION=1) and is held to the lab's speed limits; on SIGINT, SIGTERM,
SIGHUP or an uncaught error the wheels stop, the Create goes passive and the arm holds before
the process exits (`m3lab.runtime.safety`).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import finite_float, nonnegative_float, positive_float, positive_int
from m3lab.cli.output import print_json, print_table
from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError
from m3lab.runtime.motion import require_motion
from m3lab.runtime.safety import Safeguard

if TYPE_CHECKING:
    from m3lab.behaviours.align import AlignSettings
    from m3lab.behaviours.cycle import Layout
    from m3lab.drivers.create_oi.device import Create


DESCRIPTION = (
    "Run one behaviour state machine on a robot's devices: align (square up to the face ahead with the laser), "
    "pickup (align to the parts cache and take its tile with the arm), cycle (fetch one tile and place it), "
    "patrol (viewpoints round the structure, a Kinect view at each), scan (the scanning robot's inspection of "
    "the tiles reported placed) and build (one robot builds a whole structure). Exit 0 when done, 1 when the "
    "behaviour failed, 2 for bad input or a device that does not answer; Ctrl-C or any error stops the wheels "
    "and holds the arm.")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("behave", help="run a behaviour on a robot's devices: align, pickup, cycle, patrol, scan, build",
                            description=DESCRIPTION)
    parser.defer(_add_behaviours)


def _add_behaviours(parser: argparse.ArgumentParser) -> None:
    from m3lab.behaviours.align import AlignSettings
    from m3lab.behaviours.pickup import PICKUP_DISTANCE_M

    cmds = parser.add_subparsers(dest="behaviour", metavar="BEHAVIOUR", required=True)
    text = "square up to the face ahead with the laser and stop at a set distance from it (drives the Create)"
    p = cmds.add_parser("align", help=text, description=text)
    _ports(p)
    p.add_argument("--target-m", type=positive_float, default=AlignSettings.target_m,
                   help=f"laser-to-face distance to stop at, m (default {AlignSettings.target_m})")
    p.add_argument("--timeout-s", type=positive_float, default=AlignSettings.timeout_s,
                   help=f"give up after this long, s (default {AlignSettings.timeout_s:g})")
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    _add_log(p)
    p.set_defaults(func=_logged(cmd_align))

    text = ("align to the parts cache ahead, then take the tile on it with the arm and lift it "
            "(drives the Create and moves the arm)")
    p = cmds.add_parser("pickup", help=text, description=text)
    _ports(p, arm=True)
    p.add_argument("--target-m", type=positive_float, default=PICKUP_DISTANCE_M,
                   help=f"laser-to-cache distance to align to, m (default {PICKUP_DISTANCE_M}, in the arm's reach)")
    p.add_argument("--timeout-s", type=positive_float, default=AlignSettings.timeout_s, help="alignment time limit, s")
    _add_arm_geometry(p)
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    _add_log(p)
    p.set_defaults(func=_logged(cmd_pickup))

    text = ("fetch one tile and place it: go to the parts cache, align, take the tile, go to the "
            "structure, align to its base, place the tile (drives the Create and moves the arm)")
    p = cmds.add_parser("cycle", help=text, description=text)
    _ports(p, arm=True)
    _add_start(p)
    _add_layout(p)
    _add_arm_geometry(p)
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    _add_log(p)
    p.set_defaults(func=_logged(cmd_cycle))
    _add_patrol(cmds)
    _add_scan(cmds)
    _add_build(cmds)


def _add_patrol(cmds: argparse._SubParsersAction) -> None:
    text = ("the scan patrol: visit viewpoints on a circle around the structure, facing it, and take a Kinect "
            "view at each (drives the Create)")
    p = cmds.add_parser("patrol", help=text, description=text)
    _ports(p, urg=False)
    _add_start(p)
    _add_patrol_plan(p)
    p.add_argument("--kinect", help="kinect://N, or a fakenect recording directory (default: the lab file's, else "
                                   "$M3LAB_PORT_KINECT); without one, no views are taken")
    p.add_argument("--out", help="directory for the views (depth_NN.npy and views.json); needed with --kinect")
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    _add_log(p)
    p.set_defaults(func=_logged(cmd_patrol))


def _add_patrol_plan(p: argparse.ArgumentParser, centre_required: bool = True) -> None:
    p.add_argument("--centre", required=centre_required, metavar="X,Y",
                   help="the structure's centre on the floor, world frame, m" + ("" if centre_required else
                                                                                 " (default: the middle of its tiles)"))
    p.add_argument("--radius-m", type=positive_float, default=1.0, help="viewpoints' distance from the centre (default 1.0)")
    p.add_argument("--views", type=positive_int, default=6, help="how many viewpoints (default 6)")
    p.add_argument("--keep-out-m", type=nonnegative_float, default=0.5,
                   help="refuse a plan whose legs pass closer than this to the centre (default 0.5)")


def _add_scan(cmds: argparse._SubParsersAction) -> None:
    text = ("the scanning robot's scan (section 3.4): patrol round the structure, take a Kinect view at each "
            "viewpoint, and say of each tile reported placed whether it is there (1), missing (-1) or not "
            "determined (0); drives the Create")
    p = cmds.add_parser("scan", help=text, description=text)
    _ports(p, urg=False)
    _add_start(p)
    p.add_argument("--structure", required=True, help="a structure file or built-in, in the world frame")
    p.add_argument("--tiles", required=True, metavar="IDS", help="the tiles reported placed, like 3-14 or 3,5,7")
    p.add_argument("--seen", default="", metavar="IDS", help="tiles already seen in place (believed built too)")
    _add_patrol_plan(p, centre_required=False)
    p.add_argument("--kinect", help="kinect://N, or a fakenect recording directory (default: the lab file's, else "
                                   "$M3LAB_PORT_KINECT)")
    p.add_argument("--kinect-mount", default=None, metavar="X,Y,Z,PITCH_DEG",
                   help="the Kinect's optical centre on base_link, m, and its pitch down, deg (default: the lab "
                        "file's mounts.kinect, else the simulated mount)")
    p.add_argument("--json", action="store_true", help="print q^s and the patrol as JSON on stdout")
    _add_log(p)
    p.set_defaults(func=_logged(cmd_scan))


def _add_build(cmds: argparse._SubParsersAction) -> None:
    text = ("build a structure with one robot: the coordinator's agent asks for each tile in its order, and "
            "the fetch-and-place behaviour builds it (drives the Create and moves the arm)")
    p = cmds.add_parser("build", help=text, description=text)
    _ports(p, arm=True)
    p.add_argument("--structure", required=True, help="a structure file or built-in; its frame's origin is the "
                                                      "middle of the base's face, x into the structure")
    _add_start(p)
    p.add_argument("--base-top-z-m", type=finite_float, default=0.05, help="height of the base's top in base_link (default 0.05)")
    _add_layout(p)
    _add_arm_geometry(p)
    p.add_argument("--timeout-s", type=positive_float, default=900.0, help="give up after this long (default 900)")
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    _add_log(p)
    p.set_defaults(func=_logged(cmd_build))


def _add_start(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--start", metavar="X,Y,YAW", help="the robot's world pose now, m and rad (from the operator)")
    where.add_argument("--start-from-localizer", action="store_true",
                       help="take the world pose of --robot from `m3lab localize --live --zenoh` (the overhead cameras): "
                            "three agreeing poses, each signed under the lab's key ($M3LAB_LAB_KEY_FILE or "
                            "$M3LAB_LAB_KEY) and checked")
    p.add_argument("--zenoh-config", metavar="FILE.json5", help="with --start-from-localizer: the zenoh session's config")


def _start_pose(args: argparse.Namespace) -> tuple[float, float, float]:
    from m3lab.config import parse_pose2d

    if args.start is not None:
        return parse_pose2d(args.start, "--start")
    from pathlib import Path

    from m3lab.behaviours.where import pose_from_localizer

    if not args.robot:
        raise ConfigError("--start-from-localizer needs --robot ID, the robot's id in the lab file")
    pose = pose_from_localizer(args.robot, Path(args.zenoh_config) if args.zenoh_config else None)
    print(f"start: robot {args.robot} at ({pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:+.3f}) "
          "from the overhead cameras", file=sys.stderr)
    return pose


def _add_log(p: argparse.ArgumentParser) -> None:
    p.add_argument("--log", metavar="FILE.jsonl",
                   help="write every state transition of every behaviour machine, one JSON object a line "
                        "(t, machine, event, from, to, reason)")
    p.add_argument("--overwrite", action="store_true", help="replace the --log file (and --out views) if they exist")


def _logged(command):  # type: ignore[no-untyped-def]
    """Run `command` with motion allowed (or refused before anything opens), the process's
    safeguard installed and the transition log of --log open."""
    def run(args: argparse.Namespace) -> int:
        from m3lab.behaviours.base import transition_log
        from m3lab.cli.lab_defaults import fill_from_lab

        fill_from_lab(args, _builtin_defaults())
        args.motion_limits = require_motion(f"m3lab behave {args.behaviour}", args.lab)
        if args.log:
            prepare_output(args.log, overwrite=args.overwrite, flag="--log").unlink(missing_ok=True)
        with Safeguard() as guard, transition_log(args.log):
            args.safeguard = guard
            return command(args)
    return run


def _create(args: argparse.Namespace) -> Create:
    """The Create, held to the lab's limits and made safe on every exit the process can catch."""
    from m3lab.runtime.devices import open_create

    return open_create(args.safeguard, args.create, args.model, args.motion_limits)


def _arm(args: argparse.Namespace, config):  # type: ignore[no-untyped-def]
    from m3lab.runtime.devices import open_arm

    return open_arm(args.safeguard, args.arm, config, args.motion_limits)


def _add_layout(p: argparse.ArgumentParser) -> None:
    from m3lab.behaviours.cycle import Layout

    scene = Layout.default_scene()
    p.add_argument("--cache-approach", metavar="X,Y,YAW",
                   help="world pose in front of the parts cache (default: the approach of the lab file's first cache, "
                        f"else {_pose_text(scene.cache_approach)}, the simulated scene's)")
    p.add_argument("--structure-approach", default=_pose_text(scene.structure_approach), metavar="X,Y,YAW",
                   help="world pose in front of the structure's base (default %(default)s: the simulated scene's)")


def _layout(args: argparse.Namespace) -> Layout:
    from m3lab.behaviours.cycle import Layout
    from m3lab.config import parse_pose2d

    return Layout(parse_pose2d(args.cache_approach, "--cache-approach"),
                  parse_pose2d(args.structure_approach, "--structure-approach"))


def _add_arm_geometry(p: argparse.ArgumentParser) -> None:
    from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT

    p.add_argument("--arm-config", help="arm config YAML (default: the lab file's devices.arm.config, else the "
                                        "public Smart Arm geometry)")
    p.add_argument("--laser-mount", metavar="X,Y,YAW",
                   help="where the URG sits on base_link, m and rad (default: the lab file's mounts.laser, else "
                        f"{_pose_text(DEFAULT_LASER_MOUNT)}: measure it on the robot)")


def _arm_geometry(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """(arm config, laser mount) from --arm-config and --laser-mount, checked before anything moves."""
    from m3lab.config import parse_pose2d
    from m3lab.runtime.devices import arm_config

    mount = parse_pose2d(args.laser_mount, "--laser-mount")
    return arm_config(args.arm_config), mount


def _not_ok(command: str, message: str) -> int:
    """A behaviour that ended without doing its job: one line, exit 1 (bad input is exit 2)."""
    print(f"m3lab behave {command}: {message}", file=sys.stderr)
    return 1


def _pose_text(pose: tuple[float, float, float]) -> str:
    return ",".join(f"{v:g}" for v in pose)


def _ports(p: argparse.ArgumentParser, urg: bool = True, arm: bool = False) -> None:
    """The device flags; each one left out comes from --lab's --robot, then $M3LAB_PORT_<DEVICE> (m3lab.cli.lab_defaults)."""
    p.add_argument("--create", help="pyserial URL or device of the Create (default: the lab file's, else $M3LAB_PORT_CREATE)")
    if urg:
        p.add_argument("--urg", help="pyserial URL or device of the URG (default: the lab file's, else $M3LAB_PORT_URG)")
    if arm:
        p.add_argument("--arm", help="pyserial URL or device of the arm's Dynamixel bus (default: the lab file's, "
                                     "else $M3LAB_PORT_ARM)")
    p.add_argument("--model", choices=("create1", "create2"), help="which Create (default: the lab file's, else create1)")
    p.add_argument("--lab", metavar="FILE", help="the lab file: its allow_motion and motion_limits, and with --robot "
                                                  "the defaults of the device, mount and cache flags")
    p.add_argument("--robot", metavar="ID", help="this robot's id in the lab file (and the one --start-from-localizer "
                                                  "asks the cameras for)")


def _builtin_defaults() -> dict[str, str]:
    """What a flag is when neither the command line, the lab file nor the environment says."""
    from m3lab.behaviours.cycle import Layout
    from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT

    return {"model": "create1", "laser_mount": _pose_text(DEFAULT_LASER_MOUNT),
            "cache_approach": _pose_text(Layout.default_scene().cache_approach)}


def _require_ports(args: argparse.Namespace, names: tuple[str, ...]) -> None:
    for name in names:
        if not getattr(args, name):
            raise ConfigError(f"no {name} port: give --{name} URL, --lab LAB --robot ID, or set M3LAB_PORT_{name.upper()}")


def _align(args: argparse.Namespace, settings: AlignSettings):  # type: ignore[no-untyped-def]
    from m3lab.behaviours.runner import run_alignment
    from m3lab.runtime.devices import open_urg

    shown = [""]

    def progress(machine, face) -> None:  # type: ignore[no-untyped-def]
        if machine.state != shown[0]:
            shown[0] = machine.state
            seen = "no face" if face is None else f"face at {face.distance_m:.3f} m, {face.yaw_rad:+.3f} rad"
            print(f"align: {machine.state} ({seen})", file=sys.stderr)

    with _create(args) as create, open_urg(args.urg) as urg:
        create.safe()
        return run_alignment(create, urg, settings, on_scan=progress)


def cmd_align(args: argparse.Namespace) -> int:
    from m3lab.behaviours.align import AlignSettings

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
        return _not_ok("align", f"not aligned: {outcome.reason}")
    return 0


def cmd_pickup(args: argparse.Namespace) -> int:
    from m3lab.behaviours.align import AlignSettings
    from m3lab.behaviours.runner import run_pickup

    settings = AlignSettings(target_m=args.target_m, timeout_s=args.timeout_s)
    config, mount = _arm_geometry(args)
    _require_ports(args, ("create", "urg", "arm"))
    aligned = _align(args, settings)
    result: dict = {"align": aligned.to_json(), "pickup": None}
    if aligned.aligned:
        with _arm(args, config) as arm:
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
        return _not_ok("pickup", f"not aligned: {aligned.reason}")
    if not result["pickup"]["holding"]:
        return _not_ok("pickup", f"no tile: {result['pickup']['reason']}")
    return 0


def cmd_cycle(args: argparse.Namespace) -> int:
    from m3lab.behaviours.runner import run_fetch_and_place
    from m3lab.runtime.devices import open_urg

    layout = _layout(args)
    config, mount = _arm_geometry(args)
    start = _start_pose(args)
    _require_ports(args, ("create", "urg", "arm"))

    def progress(machine) -> None:  # type: ignore[no-untyped-def]
        step, seconds = machine.steps[-1]
        print(f"cycle: {step} done in {seconds:.1f} s, now {machine.state}", file=sys.stderr)

    with _create(args) as create, open_urg(args.urg) as urg, _arm(args, config) as arm:
        create.safe()
        outcome = run_fetch_and_place(create, urg, arm, layout, start, mount, on_step=progress)
    result = outcome.to_json()
    if args.json:
        print_json(result)
    else:
        print_table(["step", "seconds"], [(s["step"], s["elapsed_s"]) for s in result["steps"]])
    if not outcome.done:
        return _not_ok("cycle", f"not done: {outcome.reason}")
    return 0


def cmd_patrol(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from m3lab.behaviours.runner import run_patrol

    start = _start_pose(args)
    plan = _patrol_plan(args)
    _require_ports(args, ("create",))
    out = Path(args.out) if args.out else None
    if args.kinect and out is None:
        raise ConfigError(f"a Kinect ({args.kinect}) needs --out DIR for the views")
    if out is not None:
        prepare_output(out, overwrite=args.overwrite, directory=True)
        out.mkdir(parents=True, exist_ok=True)
    kinect = None
    if args.kinect:
        from m3lab.drivers.kinect_freenect.source import open_kinect

        kinect = open_kinect(args.kinect)
    saved: list[dict] = []

    def capture(index: int, pose: tuple[float, float, float]) -> None:
        entry = {"index": index, "believed_pose": list(pose)}
        if kinect is not None and out is not None:
            frame = kinect.grab()
            name = f"depth_{index:02d}.npy"
            np.save(out / name, frame.depth)
            entry.update(depth=name, depth_format=frame.depth_format, tilt_deg=frame.tilt_deg)
        saved.append(entry)
        print(f"patrol: view {index} at ({pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:+.3f})", file=sys.stderr)

    try:
        with _create(args) as create:
            create.safe()
            outcome = run_patrol(create, plan, start, capture)
    finally:
        if kinect is not None:
            kinect.close()
    result = outcome.to_json()
    result["captured"] = saved
    if out is not None:
        (out / "views.json").write_text(json.dumps(result, indent=2) + "\n")
    if args.json:
        print_json(result)
    else:
        print_table(["view", "planned x, y, yaw", "believed x, y, yaw"],
                    [(v["index"], ", ".join(f"{c:.3f}" for c in v["planned"]), ", ".join(f"{c:.3f}" for c in v["believed"]))
                     for v in result["views"]])
    if not outcome.done:
        return _not_ok("patrol", f"not done: {outcome.reason}")
    return 0


def _patrol_plan(args: argparse.Namespace, structure=None):  # type: ignore[no-untyped-def]
    from m3lab.behaviours.patrol import PatrolPlan

    if args.centre is None:
        centre = structure.centroid()
    else:
        try:
            centre = tuple(float(v) for v in args.centre.split(","))
        except ValueError:
            raise ConfigError(f"--centre {args.centre!r}: expected X,Y in metres") from None
        if len(centre) != 2:
            raise ConfigError(f"--centre {args.centre!r}: expected X,Y in metres")
    return PatrolPlan(centre, args.radius_m, args.views, keep_out_m=args.keep_out_m)


def cmd_scan(args: argparse.Namespace) -> int:
    from m3lab.behaviours.scanner import PatrolScanner, ScanFailed
    from m3lab.cli.ids import parse_id_ranges
    from m3lab.drivers.kinect_freenect.source import open_kinect
    from m3lab.perception.inspection.views import KinectMount
    from m3lab.structure.loader import load_structure

    if not args.kinect:
        raise ConfigError("no Kinect: give --kinect kinect://N or a recording, --lab LAB --robot ID, or set M3LAB_PORT_KINECT")
    structure = load_structure(args.structure)
    tiles = parse_id_ranges(args.tiles, "--tiles", "3-14")
    seen = parse_id_ranges(args.seen, "--seen", "3,4")
    unknown = sorted(t for t in {*tiles, *seen} if t not in structure.tiles)
    if unknown:
        raise ConfigError(f"--tiles/--seen {unknown}: not tiles of {structure.name!r}")
    if not tiles:
        raise ConfigError("--tiles: give at least one tile reported placed")
    mount = KinectMount() if args.kinect_mount is None else KinectMount.parse(args.kinect_mount)
    plan = _patrol_plan(args, structure)
    start = _start_pose(args)
    _require_ports(args, ("create",))
    kinect = open_kinect(args.kinect)
    try:
        with _create(args) as create:
            create.safe()
            scanner = PatrolScanner(create, kinect, structure, plan, start, mount=mount, seen_present=set(seen))
            try:
                q = scanner.scan(tiles)
            except ScanFailed as exc:
                return _not_ok("scan", str(exc))
            for reason in scanner.skipped:
                print(f"m3lab behave scan: {reason}", file=sys.stderr)
    finally:
        kinect.close()
    if args.json:
        print_json({"q": {str(t): v for t, v in q.items()}, "missing": [t for t, v in q.items() if v == -1],
                    "undetermined": [t for t, v in q.items() if v == 0], "views_left_out": scanner.skipped})
    else:
        name = {1: "present", -1: "MISSING", 0: "undetermined"}
        print_table(["tile", "q", "state"], [(t, v, name[v]) for t, v in q.items()])
    return 0


def cmd_build(args: argparse.Namespace) -> int:
    from m3lab.runtime.devices import open_urg
    from m3lab.runtime.solo import build_alone
    from m3lab.structure.loader import load_structure

    layout = _layout(args)
    config, mount = _arm_geometry(args)
    structure = load_structure(args.structure)
    start = _start_pose(args)
    _require_ports(args, ("create", "urg", "arm"))

    def order(tiles: list[int]) -> None:
        print(f"build: {len(tiles)} tiles in the order {tiles}", file=sys.stderr)

    def progress(tile: int, outcome) -> None:  # type: ignore[no-untyped-def]
        print(f"build: tile {tile} {'placed' if outcome.done else 'FAILED: ' + outcome.reason} "
              f"in {outcome.elapsed_s:.1f} s", file=sys.stderr)

    with _create(args) as create, open_urg(args.urg) as urg, _arm(args, config) as arm:
        create.safe()
        built = build_alone(create, urg, arm, structure, layout, start, mount, args.base_top_z_m, args.timeout_s,
                            on_cycle=progress, on_order=order)
    if built.failed:
        return _not_ok("build", built.failed)
    result = built.to_json()
    if args.json:
        print_json(result)
    else:
        print_table(["tile", "seconds"], [(p["tile"], p["elapsed_s"]) for p in result["placed"]])
    return 0
