"""A run's events as the viz tests feed them: a simulated testbed run (Table 3's removals) and,
beside it, the poses, scans, frames and behaviour transitions that a lab run adds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from m3lab.ids import RobotIds
from m3lab.viz.events import (BehaviourTransition, EventLog, Image, LaserScan, Pose2D, RobotPose, RobotState,
                              TileChange)

#: the paper's Table 3 run: the testbed, two robots, no trading, these tiles' first placements leave nothing
SIM_ARGV = ["sim", "--structure", "testbed", "--robots", "2", "--no-trading", "--remove", "7,4,5,8,13"]


def lab_events(robots: tuple[str, ...] = ("1", "2"), cycles: int = 2) -> list:
    """What a lab run says besides its run log: each robot drives a circle (true pose, and an
    estimate a little off), scans, runs fetch-and-place cycles; two cameras send frames."""
    out: list = []
    yy, xx = np.mgrid[0:48, 0:64]
    for k, robot in enumerate(robots):
        for i in range(20):
            t = 0.5 * i
            a = 2 * math.pi * i / 20 + k
            true = Pose2D(0.5 * math.cos(a) + k, 0.5 * math.sin(a), a + math.pi / 2)
            out.append(RobotPose(t, robot, true, "true"))
            out.append(RobotPose(t, robot, Pose2D(true.x_m + 0.01, true.y_m - 0.01, true.yaw_rad), "estimated"))
            out.append(LaserScan(t, robot, tuple(np.linspace(-2.0, 2.0, 31)), tuple([1.0 + 0.01 * i] * 31)))
        t = 0.0
        for c in range(cycles):
            out.append(BehaviourTransition(t, robot, "FetchAndPlace", "start", "", "to_cache"))
            for step, (src, dst) in enumerate(zip(
                    ("to_cache", "aligning_to_cache", "picking", "backing_out", "to_structure",
                     "aligning_to_structure", "placing"),
                    ("aligning_to_cache", "picking", "backing_out", "to_structure", "aligning_to_structure",
                     "placing", "done"))):
                t += 1.0 + step + 0.1 * k
                out.append(BehaviourTransition(t, robot, "FetchAndPlace", "succeeded", src, dst))
                out.append(RobotState(t, robot, dst, 3 + c))
    out.append(Image(1.0, "overhead-1", (np.dstack([xx * 4, yy * 5, xx * 0 + 90]) % 256).astype(np.uint8)))
    out.append(Image(2.0, "kinect", (0.5 + xx / 64).astype(np.float32), robot="scanner"))
    out.append(Image(3.0, "overhead-2", (xx * 3 % 256).astype(np.uint8)))
    return out


@pytest.fixture(scope="session")
def sim_events():
    """The events of the Table 3 simulator run, as `m3lab sim --report` makes them."""
    from m3lab.cli.commands.sim import run_settings, simulate_from
    from m3lab.cli.main import build_parser
    from m3lab.sim.results import public_result
    from m3lab.sim.run import prepare
    from m3lab.structure.loader import load_structure
    from m3lab.viz.from_runlog import RunLogEvents, feed_sim_run

    args = build_parser().parse_args(SIM_ARGV)
    cfg, result, trace = simulate_from(args, record_log=True)
    structure = load_structure("testbed")
    events = EventLog()
    feed_sim_run(RunLogEvents(events, RobotIds.default(2), structure), run_settings(args), result, trace,
                 prepare(structure, cfg)[1], cfg.faults, cfg.seed)
    return structure, events, public_result(result)
