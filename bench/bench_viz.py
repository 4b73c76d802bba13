"""What the views cost a run: events per second into the live view and the recording, and the
time to write the report, on the paper's Table 3 run (testbed, two robots, five tiles removed)
and on a lab-like stream (poses, scans and frames at the rates a lab gives them).

    PYTHONPATH=. python bench/bench_viz.py

Timings are medians of 5 repetitions; the load (`uptime`) is printed with them.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from m3lab.cli.commands.sim import run_settings, simulate_from  # noqa: E402
from m3lab.cli.main import build_parser  # noqa: E402
from m3lab.ids import RobotIds  # noqa: E402
from m3lab.sim.results import public_result  # noqa: E402
from m3lab.sim.run import prepare  # noqa: E402
from m3lab.structure.loader import load_structure  # noqa: E402
from m3lab.viz.events import EventLog, Image, LaserScan, Pose2D, RobotPose  # noqa: E402
from m3lab.viz.foxglove_sink import FoxgloveOutputs  # noqa: E402
from m3lab.viz.from_runlog import RunLogEvents, feed_sim_run  # noqa: E402
from m3lab.viz.report import write_report  # noqa: E402

REPEAT = 5
ARGV = ["sim", "--structure", "testbed", "--robots", "2", "--no-trading", "--remove", "7,4,5,8,13"]


def table3_events() -> tuple[object, EventLog, dict]:
    args = build_parser().parse_args(ARGV)
    cfg, result, trace = simulate_from(args, record_log=True)
    structure = load_structure("testbed")
    events = EventLog()
    feed_sim_run(RunLogEvents(events, RobotIds.default(2), structure), run_settings(args), result, trace,
                 prepare(structure, cfg)[1], cfg.faults, cfg.seed)
    return structure, events, public_result(result)


def lab_stream(seconds: float = 60.0) -> list:
    """Three robots for `seconds`: true and estimated poses at 10 Hz, a 682-beam URG scan at
    10 Hz each, two overhead frames at 1 Hz (1280x720 grey, rendered by
    m3lab.perception.render_overhead with its sensor noise) and a 640x480 Kinect depth frame
    at 1 Hz (a floor 1.2 m off, in mm, with 2 mm noise)."""
    from m3lab.perception.render_overhead import overhead_camera, render

    rng = np.random.default_rng(0)
    K = np.array([[1000.0, 0, 640], [0, 1000, 360], [0, 0, 1]])
    frame = render(overhead_camera(K, np.zeros(5), (1280, 720), (0.0, 0.0, 2.5)), [], rng=rng)
    yy = np.mgrid[0:480, 0:640][0]
    depth = (1200 + yy + rng.normal(0, 2, (480, 640))).astype(np.uint16)
    angles = tuple(np.linspace(-2.09, 2.09, 682))
    out: list = []
    for i in range(int(seconds * 10)):
        t = i / 10
        for r in ("1", "2", "scanner"):
            out += [RobotPose(t, r, Pose2D(t * 0.01, 0.0, 0.0), "true"),
                    RobotPose(t, r, Pose2D(t * 0.01, 0.01, 0.0), "estimated"),
                    LaserScan(t, r, angles, tuple(rng.random(682) * 4))]
        if i % 10 == 0:
            out += [Image(t, "overhead-1", frame), Image(t, "overhead-2", frame), Image(t, "kinect", depth, "scanner")]
    return out


def timed(fn) -> float:  # type: ignore[no-untyped-def]
    runs = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs)


def main() -> int:
    print(f"load: {os.getloadavg()[0]:.1f} {os.getloadavg()[1]:.1f} {os.getloadavg()[2]:.1f} on {os.cpu_count()} cores")
    structure, events, summary = table3_events()
    lab = lab_stream()
    with tempfile.TemporaryDirectory() as tmp:
        def record(stream: list, name: str) -> None:
            with FoxgloveOutputs(structure, record=Path(tmp) / name, overwrite=True) as out:
                for e in stream:
                    out.emit(e)

        for label, stream, name in (("Table 3 run", list(events), "t3.mcap"), ("lab stream, 60 s", lab, "lab.mcap")):
            s = timed(lambda: record(stream, name))
            size = (Path(tmp) / name).stat().st_size
            print(f"record {label}: {len(stream)} events in {s:.3f} s = {len(stream) / s:,.0f} events/s, "
                  f"MCAP {size / 1e6:.2f} MB")
        s = timed(lambda: write_report(Path(tmp) / "r.html", events, overwrite=True, title="Table 3 run",
                                       structure=structure, summary=summary))
        print(f"report of the Table 3 run: {s:.3f} s, {(Path(tmp) / 'r.html').stat().st_size / 1e3:.0f} kB")
        both = EventLog([*events, *lab])
        s = timed(lambda: write_report(Path(tmp) / "r2.html", both, overwrite=True, title="with the lab stream",
                                       structure=structure, summary=summary))
        print(f"report with the lab stream ({len(both)} events, 12 of 180 frames shown): {s:.3f} s, "
              f"{(Path(tmp) / 'r2.html').stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
