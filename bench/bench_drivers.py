"""Combined driver load: the Create streaming at 67 Hz, the URG at 10 Hz and six servos polled at 50 Hz.

Run: .venv/bin/python bench/bench_drivers.py [--seconds S] [--repeats N] [--cpu N] [--json]

The three simulators run as separate processes (`m3lab fake create|urg|arm`, each printing its
pty), so only the driver process's own CPU time is measured: time.process_time() (user +
system time of every thread of this process) over a wall-clock window, as a share of one core.
Each driver is measured alone, then all three together; the figure of the issue is the last,
unpinned.

Beside each figure, the floor: the same load done with bare system calls against the same
simulators (os.write of the commands, select() and os.read() of the replies, in the same
threads and at the same rates), which is what waking up to read the ports costs at all.
`--cpu N` also runs everything again with the benchmark and the simulators pinned to core N
(sched_setaffinity), where a wake-up costs less because no other core has to be woken.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import select
import statistics
import subprocess
import sys
import threading
import time
import tty
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field

M3LAB = [sys.executable, "-m", "m3lab.cli.main"]
ARM_POLL_HZ = 50.0


@contextmanager
def simulator(device: str, *args: str, cpu: int | None = None) -> Iterator[str]:
    """Run `m3lab fake DEVICE` in its own process (pinned to `cpu` if given) and yield the pty path it prints."""
    # the simulators start before any benchmark thread, so preexec_fn is safe here
    pin = (lambda: os.sched_setaffinity(0, {cpu})) if cpu is not None else None
    proc = subprocess.Popen([*M3LAB, "fake", device, *args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, preexec_fn=pin)  # noqa: PLW1509
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        if not path.startswith("/dev/"):
            raise RuntimeError(f"m3lab fake {device} did not print a pty path (got {path!r})")
        yield path
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()


@dataclass
class Load:
    """One driver's work loop, run in a thread until `stop` is set; counts what it delivered."""

    name: str
    run: Callable[[Load], None]
    stop: threading.Event = field(default_factory=threading.Event)
    count: int = 0
    errors: list[str] = field(default_factory=list)
    thread: threading.Thread | None = None

    def start(self) -> None:
        def body() -> None:
            try:
                self.run(self)
            except Exception as exc:  # reported in the figures, not hidden
                self.errors.append(f"{type(exc).__name__}: {exc}")

        self.thread = threading.Thread(target=body, name=self.name, daemon=True)
        self.thread.start()

    def join(self) -> None:
        self.stop.set()
        if self.thread is not None:
            self.thread.join(10)


def create_load(path: str) -> Load:
    from m3lab.drivers.create_oi.device import Create

    def run(load: Load) -> None:
        with Create(path, "create1", watchdog_s=0.5) as create:
            create.stream()
            while not load.stop.is_set():
                create.next_reading(1.0)
                load.count += 1

    return Load("create 67 Hz stream", run)


def urg_load(path: str) -> Load:
    from m3lab.drivers.urg_lrf.device import Urg

    def run(load: Load) -> None:
        with Urg(path) as urg:
            for _scan in urg.stream():
                load.count += 1
                if load.stop.is_set():
                    break

    return Load("urg 10 Hz stream", run)


def arm_load(path: str) -> Load:
    from m3lab.drivers.crustcrawler.arm import Arm

    def run(load: Load) -> None:
        with Arm(path) as arm:
            period = 1.0 / ARM_POLL_HZ
            next_t = time.monotonic()
            while not load.stop.is_set():
                positions = arm.poll()
                assert len(positions) == 6
                load.count += 1
                next_t += period
                time.sleep(max(0.0, next_t - time.monotonic()))

    return Load("arm 6 servos polled at 50 Hz", run)


# --- the floor: the same loads with bare system calls ---------------------------------------------
def _raw_port(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    return fd


def create_floor(path: str) -> Load:
    """The Create's odometry stream read with select() + os.read(), every frame's bytes taken."""
    from m3lab.drivers.create_oi import codec
    from m3lab.drivers.create_oi.codec import FrameLayout
    from m3lab.drivers.create_oi.device import ODOMETRY_STREAM
    from m3lab.drivers.create_oi.models import model_spec

    def run(load: Load) -> None:
        spec = model_spec("create1")
        ids = list(ODOMETRY_STREAM["create1"])
        length = FrameLayout(spec, ids).length
        fd = _raw_port(path)
        try:
            os.write(fd, codec.start() + codec.stream(spec, ids))
            received = 0
            while not load.stop.is_set():
                if select.select([fd], [], [], 0.05)[0]:
                    received += len(os.read(fd, 4096))
                    load.count = received // length
        finally:
            os.write(fd, codec.pause_stream())
            os.close(fd)

    return Load("create 67 Hz stream", run)


def urg_floor(path: str) -> Load:
    """An MD stream of full scans read with select() + os.read(); a scan counted at each reply's empty line."""
    from m3lab.drivers.urg_lrf import scip

    def run(load: Load) -> None:
        fd = _raw_port(path)
        try:
            os.write(fd, scip.encode_command("SCIP2.0"))
            time.sleep(0.1)
            os.write(fd, scip.scan_command("MD", 44, 725, 1, 0, 0))
            last = b""
            while not load.stop.is_set():
                if select.select([fd], [], [], 0.05)[0]:
                    data = os.read(fd, 4096)
                    load.count += data.count(b"\n\n") + (last == b"\n" and data[:1] == b"\n")
                    last = data[-1:]
        finally:
            os.write(fd, scip.encode_command("QT"))
            os.close(fd)

    return Load("urg 10 Hz stream", run)


def arm_floor(path: str) -> Load:
    """Six READs of the present position at 50 Hz: os.write of the packet, select() + os.read() of the status."""
    def packet(servo_id: int) -> bytes:
        body = bytes([servo_id, 4, 2, 36, 2])  # id, length, READ, address 36, 2 bytes
        return b"\xff\xff" + body + bytes([~sum(body) & 0xFF])

    packets = [packet(i) for i in range(1, 7)]

    def run(load: Load) -> None:
        fd = _raw_port(path)
        try:
            period = 1.0 / ARM_POLL_HZ
            next_t = time.monotonic()
            while not load.stop.is_set():
                for p in packets:
                    os.write(fd, p)
                    got = 0
                    while got < 8 and select.select([fd], [], [], 0.05)[0]:
                        got += len(os.read(fd, 64))
                load.count += 1
                next_t += period
                time.sleep(max(0.0, next_t - time.monotonic()))
        finally:
            os.close(fd)

    return Load("arm 6 servos polled at 50 Hz", run)


def measure(loads: list[Load], seconds: float, warmup_s: float = 2.0) -> dict[str, object]:
    for load in loads:
        load.start()
    time.sleep(warmup_s)
    counts0 = [load.count for load in loads]
    wall0, cpu0 = time.monotonic(), time.process_time()
    usage0 = resource.getrusage(resource.RUSAGE_SELF)
    time.sleep(seconds)
    wall1, cpu1 = time.monotonic(), time.process_time()
    usage1 = resource.getrusage(resource.RUSAGE_SELF)
    counts1 = [load.count for load in loads]
    for load in loads:
        load.join()
    wall = wall1 - wall0
    return {
        "cpu_percent_of_one_core": 100.0 * (cpu1 - cpu0) / wall,
        "user_s": usage1.ru_utime - usage0.ru_utime,
        "system_s": usage1.ru_stime - usage0.ru_stime,
        "wall_s": wall,
        "rates_hz": {load.name: (c1 - c0) / wall for load, c0, c1 in zip(loads, counts0, counts1)},
        "errors": {load.name: load.errors for load in loads if load.errors},
    }


def run_suite(seconds: float, repeats: int, cpu: int | None) -> dict[str, object]:
    """Each load alone and all three together, through the drivers and as the bare-syscall floor."""
    figures: dict[str, object] = {"cpu": cpu, "load_average_at_start": os.getloadavg()}
    old_affinity = os.sched_getaffinity(0)
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    try:
        with ExitStack() as stack:
            create_pty = stack.enter_context(simulator("create", cpu=cpu))
            urg_pty = stack.enter_context(simulator("urg", cpu=cpu))
            arm_pty = stack.enter_context(simulator("arm", cpu=cpu))
            kinds = {
                "driver": {"create": lambda: create_load(create_pty), "urg": lambda: urg_load(urg_pty),
                           "arm": lambda: arm_load(arm_pty)},
                "floor": {"create": lambda: create_floor(create_pty), "urg": lambda: urg_floor(urg_pty),
                          "arm": lambda: arm_floor(arm_pty)},
            }
            for kind, makers in kinds.items():
                figures[f"{kind}_alone"] = {name: measure([make()], seconds / 2) for name, make in makers.items()}
            runs: dict[str, list[dict[str, object]]] = {kind: [] for kind in kinds}
            for _ in range(repeats):  # driver and floor runs interleaved, so that both see the same machine
                for kind, makers in kinds.items():
                    runs[kind].append(measure([make() for make in makers.values()], seconds))
            for kind in kinds:
                figures[f"{kind}_combined_runs"] = runs[kind]
                figures[f"{kind}_combined_median"] = statistics.median(
                    r["cpu_percent_of_one_core"] for r in runs[kind])
    finally:
        os.sched_setaffinity(0, old_affinity)
    figures["load_average_at_end"] = os.getloadavg()
    return figures


def print_suite(figures: dict[str, object]) -> None:
    where = "unpinned" if figures["cpu"] is None else f"pinned to core {figures['cpu']} (driver process and simulators)"
    print(f"== {where}; load average at start {figures['load_average_at_start']}, at end {figures['load_average_at_end']}")
    print(f"  {'load':<10} {'driver %':>9} {'floor %':>8}  rates through the driver")
    for name, r in figures["driver_alone"].items():
        f = figures["floor_alone"][name]
        rates = ", ".join(f"{v:.1f}/s" for v in r["rates_hz"].values())
        print(f"  {name + ' alone':<10} {r['cpu_percent_of_one_core']:9.2f} {f['cpu_percent_of_one_core']:8.2f}  "
              f"{rates} {r['errors'] or ''}{f['errors'] or ''}")
    for i, (r, f) in enumerate(zip(figures["driver_combined_runs"], figures["floor_combined_runs"])):
        rates = ", ".join(f"{v:.1f}/s" for v in r["rates_hz"].values())
        print(f"  {'combined ' + str(i + 1):<10} {r['cpu_percent_of_one_core']:9.2f} {f['cpu_percent_of_one_core']:8.2f}  "
              f"{rates} (user {r['user_s']:.2f} s, system {r['system_s']:.2f} s) {r['errors'] or ''}{f['errors'] or ''}")
    print(f"  combined, median of {len(figures['driver_combined_runs'])}: driver {figures['driver_combined_median']:.2f}%, "
          f"floor {figures['floor_combined_median']:.2f}% of one core")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each combined window (alone: half)")
    parser.add_argument("--repeats", type=int, default=3, help="windows of the combined load (median reported)")
    parser.add_argument("--cpu", type=int, default=None, metavar="N",
                        help="also run everything pinned to core N (the benchmark process and the simulators)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()

    suites = {"unpinned": run_suite(args.seconds, args.repeats, None)}
    if args.cpu is not None:
        suites[f"pinned_cpu{args.cpu}"] = run_suite(args.seconds, args.repeats, args.cpu)
    if args.json:
        print(json.dumps(suites, indent=2))
        return 0
    for figures in suites.values():
        print_suite(figures)
    unpinned = suites["unpinned"]
    print(f"combined driver CPU (the issue's figure: unpinned), median of {args.repeats}: "
          f"{unpinned['driver_combined_median']:.2f}% of one core (target: at most 2%; "
          f"bare-syscall floor {unpinned['floor_combined_median']:.2f}%)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
