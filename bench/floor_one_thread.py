"""Would one I/O thread serving all three ports be cheaper? The bench's floor both ways.

Run: .venv/bin/python bench/floor_one_thread.py [--seconds S] [--repeats N]

The floor of `bench_drivers.py` (the combined load done with bare system calls) runs its three
loads in three threads. Here the same load is also done by one thread with one select() over
the three ports: the Create's and the URG's streams read as they come, the arm's six READs
sent one after another (each only when the previous status is in) at every 20 ms tick, the
select() timing out at the tick. Both are measured alternately, as a share of one core of the
process's CPU time. If one thread did not cost less here, before any driver code, a driver
design around one selector could not gain from it on this machine either.
"""

from __future__ import annotations

import argparse
import os
import select
import statistics
import sys
import threading
import time
from contextlib import ExitStack
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_drivers as bench

from m3lab.drivers.create_oi import codec
from m3lab.drivers.create_oi.codec import FrameLayout
from m3lab.drivers.create_oi.device import ODOMETRY_STREAM
from m3lab.drivers.create_oi.models import model_spec
from m3lab.drivers.urg_lrf import scip


def one_thread(create_pty: str, urg_pty: str, arm_pty: str, stop: threading.Event, counts: dict[str, int]) -> None:
    spec = model_spec("create1")
    ids = list(ODOMETRY_STREAM["create1"])
    cfd, ufd, afd = (bench._raw_port(p) for p in (create_pty, urg_pty, arm_pty))
    os.write(cfd, codec.start() + codec.stream(spec, ids))
    os.write(ufd, scip.encode_command("SCIP2.0"))
    time.sleep(0.1)
    os.write(ufd, scip.scan_command("MD", 44, 725, 1, 0, 0))
    packets = [b"\xff\xff" + bytes([i, 4, 2, 36, 2, ~(i + 4 + 2 + 36 + 2) & 0xFF]) for i in range(1, 7)]
    period = 1.0 / bench.ARM_POLL_HZ
    next_t = time.monotonic()
    servo: int | None = None  # the servo whose status is awaited, None between polls
    got = 0
    try:
        while not stop.is_set():
            fds = [cfd, ufd] if servo is None else [cfd, ufd, afd]
            timeout = max(0.0, next_t - time.monotonic()) if servo is None else 0.05
            for fd in select.select(fds, [], [], timeout)[0]:
                data = os.read(fd, 4096)
                if fd == cfd:
                    counts["create_bytes"] += len(data)
                elif fd == ufd:
                    counts["urg_scans"] += data.count(b"\n\n")
                elif servo is not None:
                    got += len(data)
                    if got >= 8:  # this servo's status is in: the next READ, or the poll is done
                        servo, got = servo + 1, 0
                        if servo == len(packets):
                            servo = None
                            counts["arm_polls"] += 1
                            next_t += period
                        else:
                            os.write(afd, packets[servo])
            if servo is None and time.monotonic() >= next_t:
                servo, got = 0, 0
                os.write(afd, packets[0])
    finally:
        os.write(cfd, codec.pause_stream())
        os.write(ufd, scip.encode_command("QT"))
        for fd in (cfd, ufd, afd):
            os.close(fd)


def measure_one_thread(paths: tuple[str, str, str], seconds: float, warmup_s: float = 2.0) -> dict[str, object]:
    stop = threading.Event()
    counts = {"create_bytes": 0, "urg_scans": 0, "arm_polls": 0}
    thread = threading.Thread(target=one_thread, args=(*paths, stop, counts), daemon=True)
    thread.start()
    time.sleep(warmup_s)
    c0, wall0, cpu0 = dict(counts), time.monotonic(), time.process_time()
    time.sleep(seconds)
    c1, wall1, cpu1 = dict(counts), time.monotonic(), time.process_time()
    stop.set()
    thread.join(10)
    wall = wall1 - wall0
    frame = FrameLayout(model_spec("create1"), list(ODOMETRY_STREAM["create1"])).length
    return {
        "cpu_percent_of_one_core": 100.0 * (cpu1 - cpu0) / wall,
        "rates_hz": {"create": (c1["create_bytes"] - c0["create_bytes"]) / frame / wall,
                     "urg": (c1["urg_scans"] - c0["urg_scans"]) / wall,
                     "arm": (c1["arm_polls"] - c0["arm_polls"]) / wall},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    three, one = [], []
    with ExitStack() as stack:
        paths = tuple(stack.enter_context(bench.simulator(d)) for d in ("create", "urg", "arm"))
        for _ in range(args.repeats):
            r = bench.measure([bench.create_floor(paths[0]), bench.urg_floor(paths[1]), bench.arm_floor(paths[2])],
                              args.seconds)
            three.append(r["cpu_percent_of_one_core"])
            rates = ", ".join(f"{v:.1f}/s" for v in r["rates_hz"].values())
            print(f"load {os.getloadavg()[0]:.2f}  three threads {three[-1]:5.2f}%  ({rates})")
            r = measure_one_thread(paths, args.seconds)
            one.append(r["cpu_percent_of_one_core"])
            rates = ", ".join(f"{v:.1f}/s" for v in r["rates_hz"].values())
            print(f"load {os.getloadavg()[0]:.2f}  one thread    {one[-1]:5.2f}%  ({rates})")
    print(f"floor, median of {args.repeats}: three threads {statistics.median(three):.2f}%, "
          f"one thread {statistics.median(one):.2f}% of one core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
