"""A whole simulated lab as separate OS processes: what `m3lab demo` and the end-to-end test run.

- a Zenoh router on loopback (the lab's zenohd stand-in, in this process);
- `m3lab fake lab` (its own process): every robot's devices from one World, the Kinect and the
  overhead cameras rendered; it writes the simulated lab's lab file;
- one `m3lab robot` process per robot of that file;
- with `localizer`, `m3lab localize --live --zenoh` on the rendered overhead frames (the robots'
  poses, signed, on the lab's prefix; without it the robots drive on odometry alone);
and then the operator's `m3lab run` (its own process, or the caller's). Every process this
module starts is ended by its own pid (SIGTERM, then SIGKILL after a grace), on every exit.
`LabProcesses` is the part a real lab runs too (`m3lab demo --lab LAB`): the robot processes and
the localizer on a lab file whose network, devices and cameras are the lab's own.
"""

from __future__ import annotations

import json
import logging
import secrets
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from m3lab.errors import M3labError

log = logging.getLogger(__name__)

CLI = [sys.executable, "-m", "m3lab.cli.main"]


class SimLabError(M3labError):
    """A process of the simulated lab ended or did not come up."""


def end_processes(procs: dict[str, subprocess.Popen], grace_s: float) -> None:
    """SIGTERM to each that runs, then SIGKILL to those still running after `grace_s` in all."""
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for name, proc in procs.items():
        try:
            proc.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            log.warning("%s did not end on SIGTERM within %.0f s: killed", name, grace_s)
            proc.kill()
            proc.wait(10)


@dataclass
class LabProcesses:
    """One `m3lab robot` process per robot of `robots` (None: every robot of the lab file) and,
    with `localizer`, the localizer (`m3lab localize --live --zenoh`), on the lab file `lab`;
    their output goes into `folder`."""

    lab: Path
    folder: Path
    robots: list[str] | None = None
    localizer: bool = False
    detector: str = "apriltag"          # the localizer's tag detector
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)
    localizer_proc: subprocess.Popen | None = None
    _previous_signals: dict = field(default_factory=dict, repr=False)

    def start_processes(self, lab_file: Path) -> None:
        from m3lab.labconfig import load_lab_config

        ids = [r.id for r in load_lab_config(lab_file).robots]
        for robot in ids if self.robots is None else self.robots:
            self.procs[robot] = subprocess.Popen([*CLI, "robot", "--lab", str(lab_file), "--robot", robot],
                                                 stdout=subprocess.DEVNULL,
                                                 stderr=open(self.folder / f"robot-{robot}.err", "w"))
        if self.localizer:
            self.localizer_proc = subprocess.Popen(
                [*CLI, "localize", "--live", "--lab", str(lab_file), "--zenoh", "--detector", self.detector],
                stdout=open(self.folder / "localizer.jsonl", "w"), stderr=open(self.folder / "localizer.err", "w"))

    def start(self) -> "LabProcesses":
        self.folder.mkdir(parents=True, exist_ok=True)
        self.start_processes(self.lab)
        return self

    @property
    def robot_processes(self) -> int:
        return len(self.procs)

    @property
    def run_lab(self) -> Path:
        """The lab file `m3lab run` is given: the lab's own."""
        return self.lab

    def _tail(self, name: str) -> str:
        try:
            return (self.folder / name).read_text()[-1500:]
        except OSError:
            return ""

    def check_alive(self) -> None:
        """SimLabError naming a process of the lab that ended, with the end of its stderr."""
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                raise SimLabError(f"{name} ended ({proc.returncode}): {self._tail(f'robot-{name}.err')}")
        if self.localizer_proc is not None and self.localizer_proc.poll() is not None:
            raise SimLabError(f"the localizer ended ({self.localizer_proc.returncode}): {self._tail('localizer.err')}")

    def stop(self, grace_s: float = 15.0) -> None:
        """Every process this lab started, by its pid (the robots make their devices safe)."""
        procs = dict(self.procs)
        if self.localizer_proc is not None:
            procs["localizer"] = self.localizer_proc
        end_processes(procs, grace_s)

    def __enter__(self) -> "LabProcesses":
        self._catch_signals()
        try:
            return self.start()
        except BaseException:
            self.__exit__()   # what did start (a robot before a localizer that did not) is ended too
            raise

    def __exit__(self, *exc: object) -> None:
        try:
            self.stop()
        finally:
            for sig, previous in self._previous_signals.items():
                signal.signal(sig, previous)
            self._previous_signals.clear()

    def _catch_signals(self) -> None:
        """SIGTERM and SIGHUP end the `with` block as SIGINT does, so the processes are ended: a
        `m3lab demo` killed with SIGTERM left its robots, fake lab and `m3lab run` running. A second
        signal while they end is ignored (the first one's stop is under way)."""
        if threading.current_thread() is not threading.main_thread():
            return

        def end(signum: int, frame: object) -> None:
            for sig in self._previous_signals:
                signal.signal(sig, signal.SIG_IGN)
            raise SystemExit(128 + signum)

        for sig in (signal.SIGTERM, signal.SIGHUP):
            self._previous_signals[sig] = signal.signal(sig, end)


@dataclass
class SimulatedLab(LabProcesses):
    """`lab` is the lab file to simulate; everything written goes into `folder`."""

    speedup: float = 8.0
    wheel_speedup: float = 1.0
    seed: int = 0
    take_away: str = ""
    take_away_horizon_s: float = 300.0  # a random take-away's time is drawn from [0, this) of the World's clock
    clear_floor_s: float | None = 10.0  # the operator picks up fallen tiles (None: never)
    prefix: str = ""                    # the key prefix ("": a fresh one, so runs never mix)
    detector: str = "opencv"            # the rendered tags are clean: OpenCV's detector is enough
    endpoint: str = ""
    sim_lab: Path | None = None
    fake_lab: subprocess.Popen | None = None
    _router: object = None

    def start(self, timeout_s: float = 120.0) -> "SimulatedLab":
        from m3lab.coordinator.team import free_tcp_ports
        from m3lab.runtime.network import open_router

        self.folder.mkdir(parents=True, exist_ok=True)
        self.endpoint = f"tcp/127.0.0.1:{free_tcp_ports(1)[0]}"
        self._router = open_router([self.endpoint])
        source = self._lab_on_loopback()
        out = self.folder / "sim-lab.yaml"
        args = [*CLI, "fake", "lab", "--lab", str(source), "--out", str(out), "--overwrite", "--speedup",
                str(self.speedup), "--wheel-speedup", str(self.wheel_speedup), "--seed", str(self.seed),
                "--log", str(self.folder / "world.jsonl"), "--truth", str(self.folder / "truth.jsonl")]
        if self.take_away:
            args += ["--take-away", self.take_away, "--take-away-horizon-s", str(self.take_away_horizon_s)]
        if self.clear_floor_s is not None:
            args += ["--clear-floor-s", str(self.clear_floor_s)]
        self.fake_lab = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=open(self.folder / "fake-lab.err", "w"),
                                         text=True)
        line = self._first_line(self.fake_lab, timeout_s)
        self.sim_lab = Path(json.loads(line)["lab"])
        self.start_processes(self.sim_lab)
        return self

    def _lab_on_loopback(self) -> Path:
        """The lab file with its network on this router, a fresh prefix and a key of this run only."""
        from m3lab.labconfig import with_absolute_paths

        doc = with_absolute_paths(yaml.safe_load(self.lab.read_text()), self.lab.resolve().parent)
        key = self.folder / "lab.key"
        key.write_text(secrets.token_hex(32))
        key.chmod(0o600)
        doc["network"] = {"endpoints": [self.endpoint], "prefix": self.prefix or f"sim{secrets.token_hex(3)}", "key_file": str(key)}
        path = self.folder / "lab.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return path

    def _first_line(self, proc: subprocess.Popen, timeout_s: float) -> str:
        import selectors

        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)  # type: ignore[arg-type]
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise SimLabError(f"m3lab fake lab ended ({proc.returncode}): {self._tail('fake-lab.err')}")
            if sel.select(timeout=0.5):
                line = proc.stdout.readline()  # type: ignore[union-attr]
                if line.strip():
                    return line
        raise SimLabError(f"m3lab fake lab wrote no lab file within {timeout_s:g} s")

    @property
    def run_lab(self) -> Path:
        """The lab file `m3lab run` is given: the one the fake lab wrote."""
        assert self.sim_lab is not None, "the simulated lab is not started"
        return self.sim_lab

    def check_alive(self) -> None:
        if self.fake_lab is not None and self.fake_lab.poll() is not None:
            raise SimLabError(f"fake lab ended ({self.fake_lab.returncode}): {self._tail('fake-lab.err')}")
        super().check_alive()

    def stop(self, grace_s: float = 15.0) -> None:
        # the robots end before the fake lab: stopped together, each robot's last words to its
        # devices (stop the wheels, hold the arm) found their ptys gone and were logged as errors
        super().stop(grace_s)
        if self.fake_lab is not None:
            end_processes({"fake lab": self.fake_lab}, grace_s)
        if self._router is not None:
            self._router.close()  # type: ignore[attr-defined]
            self._router = None
