"""`m3lab fake create|urg|arm|robot|lab`: run a simulated device on a pty and print the pty's path
(for `robot`, a JSON line with the paths of its Create, URG and arm bus; for `lab`, every robot's
devices of a lab file served from one simulated world, and a JSON line naming its lab file).

Each simulator module `m3lab.mocks.fake_<device>` provides `add_arguments(parser)` and
`build_model(args) -> DeviceModel`; the fault switches are common to all of them.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import json
import signal
import sys
import threading

from m3lab.cli.argtypes import nonnegative_float, positive_float, probability, seed


DEVICES = {"create": "iRobot Create", "urg": "Hokuyo URG (SCIP 2.0)", "arm": "Dynamixel AX bus of the CrustCrawler arm",
           "robot": "assembly robot: a Create with its URG mounted on it and the arm's bus, three ptys"}


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("fake", help="run a simulated serial device on a pseudo-terminal")
    devices = parser.add_subparsers(dest="device", metavar="DEVICE", required=True)
    for name, title in DEVICES.items():
        p = devices.add_parser(name, help=f"simulated {title}")
        p.defer(functools.partial(_add_device_arguments, module_name=f"m3lab.mocks.fake_{name}"))
    text = ("every robot of a lab file on simulated devices (each on its own pty) acting on one simulated world; "
            "writes the simulated lab's lab file and runs until SIGTERM or SIGINT")
    lab = devices.add_parser("lab", help=text, description=text)
    lab.add_argument("--lab", metavar="FILE", required=True, help="the lab file to simulate")
    lab.add_argument("--out", metavar="PATH", required=True,
                     help="the simulated lab's lab file (its device links go in PATH's stem + '-devices/')")
    lab.add_argument("--overwrite", action="store_true", help="replace an existing --out (and --log)")
    lab.add_argument("--speedup", type=positive_float, default=1.0,
                     help="run the servos (and the wheels, unless --wheel-speedup) this many times faster than real "
                          "time (default 1)")
    lab.add_argument("--wheel-speedup", type=positive_float,
                     help="run the wheels, and the Create's stream and the lasers' scans with them, this many times "
                          "faster than real time (default: --speedup; docs/simulated_lab.md, \"Dilated time\")")
    lab.add_argument("--seed", type=seed, default=0, help="seed of the sensors' noise")
    lab.add_argument("--log", metavar="FILE", help="the world's events as JSON lines: releases judged by the truth, "
                                                   "near misses, collisions, tiles taken away")
    lab.add_argument("--truth", metavar="FILE", help="each robot's true pose in every picture the overhead cameras "
                                                     "were given, as JSON lines with the host clock (the localization "
                                                     "error of m3lab demo)")
    lab.add_argument("--timeout-s", type=positive_float, help="stop after this many seconds (default: on a signal)")
    lab.add_argument("--tags", metavar="DIR", help="the official tag36h11 images (tag36_11_NNNNN.png) the overhead "
                                                   "cameras show on the robots (default: OpenCV's dictionary)")
    lab.add_argument("--take-away", default="", metavar="SPEC",
                     help="take tiles away during the run, as m3lab sim does: ID@T[,ID@T...] (T seconds after the "
                          "lab started) or random:N")
    lab.add_argument("--take-away-horizon-s", type=positive_float, default=300.0,
                     help="random:N draws its times within this many seconds (default 300)")
    lab.add_argument("--clear-floor-s", type=positive_float, metavar="S",
                     help="the operator picks up a tile that fell to the floor S seconds after it fell (default: "
                          "never; a fallen tile in front of the structure stops the robots' laser alignment there)")
    lab.add_argument("--no-sensors", action="store_true", help="serve the serial devices only: no Kinect, no cameras")
    lab.set_defaults(func=run_lab)


def _add_device_arguments(p: argparse.ArgumentParser, module_name: str) -> None:
    """The fault switches and the simulator's own options (its module is imported only now)."""
    from m3lab.mocks.pty_device import add_link_arguments

    module = importlib.import_module(module_name)
    p.add_argument("--drop-byte-rate", type=probability, default=0.0, help="probability of dropping each byte sent")
    p.add_argument("--corrupt-byte-rate", type=probability, default=0.0, help="probability of flipping a bit in each byte sent")
    p.add_argument("--delay", type=nonnegative_float, default=0.0, help="delay before each reply, in seconds")
    p.add_argument("--no-reply", action="store_true", help="read commands but never answer")
    p.add_argument("--unplugged", action="store_true", help="behave as an unplugged cable")
    p.add_argument("--seed", type=seed, default=0, help="seed of the fault generator")
    add_link_arguments(p, directory=module_name.endswith("fake_robot"))
    module.add_arguments(p)
    p.set_defaults(func=run, fake_module=module)


def run(args: argparse.Namespace) -> int:
    from m3lab.mocks.pty_device import Faults, PtyDevice, link_from_args

    faults = Faults(args.drop_byte_rate, args.corrupt_byte_rate, args.delay, args.no_reply, args.unplugged, args.seed)
    if hasattr(args.fake_module, "build_robot"):  # several ptys: their paths as one JSON line
        device = args.fake_module.build_robot(args, faults)
        print(json.dumps(device.paths), flush=True)
    else:
        link, link_faults = link_from_args(args, args.device)
        device = PtyDevice(args.fake_module.build_model(args), faults, link=link, link_faults=link_faults)
        print(device.path, flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    device.start()
    try:
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        device.stop()
    print("stopped", file=sys.stderr)
    return 0


def run_lab(args: argparse.Namespace) -> int:
    from pathlib import Path

    from m3lab.cli.paths import prepare_output
    from m3lab.errors import ConfigError
    from m3lab.labconfig import load_lab_config
    from m3lab.mocks.fake_lab import serve

    out = prepare_output(args.out, overwrite=args.overwrite)
    log = prepare_output(args.log, overwrite=args.overwrite, flag="--log") if args.log else None
    if log is not None:
        log.unlink(missing_ok=True)
    truth = prepare_output(args.truth, overwrite=args.overwrite, flag="--truth") if args.truth else None
    if truth is not None:
        truth.unlink(missing_ok=True)
    tags = Path(args.tags) if args.tags else None
    if tags is not None and not tags.is_dir():
        raise ConfigError(f"--tags {tags}: no such folder")
    return serve(load_lab_config(args.lab), out, args.speedup, args.seed, log, args.timeout_s, tags, not args.no_sensors,
                 args.wheel_speedup, args.take_away, args.take_away_horizon_s, truth, args.clear_floor_s)
