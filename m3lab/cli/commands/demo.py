"""`m3lab demo`: the paper's physical experiment (section 6) on the simulated lab, end to end.

It starts the simulated lab (`m3lab fake lab` on examples/lab.yaml: the testbed, two assembly
robots, the scanning robot, two overhead cameras), the localizer on the rendered frames, one
`m3lab robot` process per robot and `m3lab run`, each its own process (m3lab.runtime.demo).
Tiles are taken away during the build (--take-away); the scanning robot finds them and they are
rebuilt. It ends with one JSON line (--json) or a short summary. With --lab LAB the same
experiment runs on a real lab: no simulated lab, the robot processes (here, or with
--robots-elsewhere on the robots' own machines) and the localizer on LAB, tiles taken away by
hand. The paper's Table 5 experiment, the demo before, is `m3lab experiments --table 5`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from m3lab.cli.argtypes import positive_float, positive_int, seed, tcp_port

#: the flags that set the simulated lab, refused with --lab (a real lab has its own devices)
SIMULATION_FLAGS = {"speedup": "--speedup", "wheel_speedup": "--wheel-speedup", "seed": "--seed",
                    "take_away": "--take-away"}


def register(sub: argparse._SubParsersAction) -> None:
    paragraph = " ".join(__doc__.strip().split("\n\n", 1)[1].split())
    p = sub.add_parser("demo", help="run section 6's experiment on the simulated lab: robot processes, localizer, run",
                       description=paragraph)
    p.add_argument("--out", metavar="DIR", default="demo-out",
                   help="where the run log, recording, report and the processes' logs go (default demo-out)")
    p.add_argument("--overwrite", action="store_true", help="reuse a --out directory that is not empty")
    p.add_argument("--lab", metavar="LAB", default=None,
                   help="run on this real lab's file instead of the simulated lab (its allow_motion, network and "
                        "cameras: docs/lab_file.md)")
    p.add_argument("--robots-elsewhere", action="store_true",
                   help="with --lab: start no robot process here (each runs `m3lab robot --lab LAB --robot ID` "
                        "on its own machine)")
    p.add_argument("--speedup", type=positive_float, default=None,
                   help="the simulated servos this many times faster than real time (default 8)")
    p.add_argument("--wheel-speedup", type=positive_float, default=None, metavar="W",
                   help="the simulated wheels, the Create's stream and the laser's scans this many times faster "
                        "than real time, the robots' own time dilated (default 4: docs/simulated_lab.md, "
                        "\"Dilated time\")")
    p.add_argument("--seed", type=seed, default=None, help="the simulated sensors' noise and the random take-aways "
                                                           "(default 0)")
    p.add_argument("--robots", type=positive_int, default=None, help="assembly robots (default: the lab file's two)")
    p.add_argument("--take-away", default=None, metavar="ID@T,...|random:N",
                   help="tiles the simulated lab takes away during the build, as `m3lab sim --take-away` "
                        "(default random:1)")
    p.add_argument("--live-view", type=tcp_port, default=None, metavar="PORT",
                   help="serve the run live to the Foxglove app at ws://127.0.0.1:PORT")
    p.add_argument("--no-localizer", action="store_true", help="robots go by their start poses and odometry alone")
    p.add_argument("--detector", choices=("opencv", "apriltag", "both"), default=None,
                   help="the localizer's tag detector (default: opencv on the simulated lab's clean rendered tags, "
                        "apriltag on a real lab: `m3lab localize --detector`)")
    p.add_argument("--timeout-s", type=positive_float, default=3600.0, metavar="S", help="give up after S (default 3600)")
    p.add_argument("--json", action="store_true", help="end with the one JSON line")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from m3lab.errors import ConfigError
    from m3lab.runtime.demo import EXAMPLE_LAB, DemoRequest, run_demo
    from m3lab.runtime.demo_sim import describe

    out = Path(args.out)
    if out.exists() and any(out.iterdir()) and not args.overwrite:
        raise ConfigError(f"--out {out}: not empty (give --overwrite to reuse it)")
    if args.lab is None:
        if args.robots_elsewhere:
            raise ConfigError("--robots-elsewhere: only with --lab (the simulated lab's robots run here)")
        if not EXAMPLE_LAB.is_file():
            raise ConfigError(f"{EXAMPLE_LAB}: the demo's lab file is not there (a source checkout ships examples/)")
    else:
        given = [flag for key, flag in SIMULATION_FLAGS.items() if getattr(args, key) is not None]
        if given:
            raise ConfigError(f"{', '.join(given)}: set the simulated lab, not a real one (--lab {args.lab}); "
                              "a real lab's tiles are taken away by hand")
        if not Path(args.lab).is_file():
            raise ConfigError(f"--lab {args.lab}: no such file")
        if args.robots_elsewhere and args.robots is not None:
            raise ConfigError(f"--robots {args.robots} with --robots-elsewhere: the robots' own machines run on "
                              f"{args.lab}, all its robots; give the lab file of the robots that run")
        from m3lab.labconfig import load_lab_config
        from m3lab.runtime.motion import require_motion
        from m3lab.runtime.network import lab_key

        # checked before any process starts, each a line naming what and where: the file, its key,
        # and (for the robots started here) the lab's permission to move
        lab = load_lab_config(args.lab)
        if not args.robots_elsewhere:
            require_motion("m3lab demo --lab", args.lab)
        lab_key(lab)

    def show(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    request = DemoRequest(out, args.speedup or 8.0, args.seed or 0, args.robots,
                          "random:1" if args.take_away is None else args.take_away, args.live_view,
                          args.timeout_s, not args.no_localizer)
    if args.wheel_speedup is not None:
        request.wheel_speedup = args.wheel_speedup
    if args.lab is not None:
        request.lab, request.real_lab, request.take_away = Path(args.lab), True, ""
        request.start_robots = not args.robots_elsewhere
    request.detector = args.detector or ("apriltag" if request.real_lab else "opencv")
    result = run_demo(request, show)
    if args.json:
        print(json.dumps(result))
    else:
        how = "standing by the truth" if result["placed_by"] == "truth" else "placed by the run log"
        print(f"m3lab demo: {result['placed']}/{result['structure_size']} tiles {how}, "
              f"{result['violations']} violations, {result['taken_away']} taken away, {result['missing_detected']} "
              f"found missing, {result['tiles_reawarded']} re-awarded, {result['wall_s']:.0f} s; "
              f"report {result['report']}, recording {result['recording']}")
        print(describe(result["simulator"]))
    return 0 if result["completed"] and result["placed"] == result["structure_size"] else 1
