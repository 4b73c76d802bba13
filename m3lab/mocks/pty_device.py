"""A simulated serial device on a pseudo-terminal.

The real driver opens the pty's path (or any pyserial URL) and cannot tell it from the device.
A device model implements `feed(data, now) -> bytes` (the device's reply to host bytes) and
`tick(now) -> bytes` (unsolicited output, such as a stream), and this class moves the bytes
and applies the fault switches.

Two faults are about the link rather than the bytes. A **stall** (`stall(seconds)`): the device
reads what it is sent and answers nothing, as a wedged device does. An **unplug** (`unplug()`,
`replug()`, or `unplug_for(seconds)`): the pty is closed, so the driver's reads and writes fail
as they do when a USB adapter is pulled out, and a new pty is made when it is plugged back. A
real device comes back under its udev name; a pty comes back under a new /dev/pts number, so
with `link` the device is reached through a symlink that the new pty takes over (and that is
gone while unplugged, as /dev/ttyUSB0 is). The model goes on ticking while unplugged (a Create
keeps driving); one with a `replugged(now)` method is told when power returns (a URG powered
by its USB cable boots again).
"""

from __future__ import annotations

import argparse
import os
import random
import select
import tempfile
import termios
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol


class DeviceModel(Protocol):
    def feed(self, data: bytes, now: float) -> bytes: ...
    def tick(self, now: float) -> bytes: ...


@dataclass
class Faults:
    """Fault switches, all off by default. Rates are probabilities per byte or per reply."""

    drop_byte_rate: float = 0.0
    corrupt_byte_rate: float = 0.0
    delay_s: float = 0.0
    no_reply: bool = False
    unplugged: bool = False
    seed: int = 0
    _rng: random.Random = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    def apply(self, data: bytes) -> bytes:
        """Return what actually reaches the wire after dropping and corrupting bytes."""
        if self.unplugged or self.no_reply:
            return b""
        if not (self.drop_byte_rate or self.corrupt_byte_rate):
            return data
        out = bytearray()
        for b in data:
            if self._rng.random() < self.drop_byte_rate:
                continue
            if self._rng.random() < self.corrupt_byte_rate:
                b ^= 1 << self._rng.randrange(8)
            out.append(b)
        return bytes(out)


@dataclass
class LinkFaults:
    """Unplugs and stalls on a schedule: every `unplug_every_s` the pty goes away for
    `replug_after_s`; every `stall_every_s` the device stalls for `stall_for_s` (0: never)."""

    unplug_every_s: float = 0.0
    replug_after_s: float = 1.0
    stall_every_s: float = 0.0
    stall_for_s: float = 1.0

    @property
    def active(self) -> bool:
        return bool(self.unplug_every_s or self.stall_every_s)


def _open_raw_pty() -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(slave)
    attrs = termios.tcgetattr(slave)
    attrs[3] &= ~termios.ECHO
    termios.tcsetattr(slave, termios.TCSANOW, attrs)
    return master, slave, os.ttyname(slave)


class PtyDevice:
    """Runs a DeviceModel on the master side of a pty; `path` is what the driver opens (the
    symlink `link` when given, else the pty's slave)."""

    def __init__(self, model: DeviceModel, faults: Faults | None = None, tick_s: float = 0.001,
                 link: str | Path | None = None, link_faults: LinkFaults | None = None) -> None:
        self.model = model
        self.faults = faults or Faults()
        self.tick_s = tick_s
        self.link = Path(link) if link is not None else None
        self.link_faults = link_faults or LinkFaults()
        self._lock = threading.Lock()  # guards the descriptors while plugging
        self._master: int | None
        self._slave: int | None
        self._master, self._slave, self.pty_path = _open_raw_pty()
        self._link_to(self.pty_path)
        self.unplugs = 0
        self.unplugged_at: float | None = None  # time.monotonic() of the last unplug and replug
        self.replugged_at: float | None = None
        self._stall_until = 0.0
        self._replug_at: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def path(self) -> str:
        return str(self.link) if self.link is not None else self.pty_path

    @property
    def plugged(self) -> bool:
        return self._master is not None

    def start(self) -> "PtyDevice":
        self._thread = threading.Thread(target=self.serve_forever, name=f"pty:{self.path}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            self._close_pty()
        if self.link is not None:
            self.link.unlink(missing_ok=True)

    def __enter__(self) -> "PtyDevice":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- link faults ---------------------------------------------------------------------------
    def unplug(self) -> None:
        """Pull the cable: the pty closes (the driver's reads and writes fail), the link goes."""
        with self._lock:
            if self._master is None:
                return
            self._close_pty()
            if self.link is not None:
                self.link.unlink(missing_ok=True)
            self.unplugs += 1
            self.unplugged_at = time.monotonic()

    def replug(self) -> None:
        """Plug it back: a new pty, the link pointing at it, the model told that power returned."""
        with self._lock:
            self._replug_at = None
            if self._master is not None:
                return
            self._master, self._slave, self.pty_path = _open_raw_pty()
            self._link_to(self.pty_path)
            replugged = getattr(self.model, "replugged", None)
            if replugged is not None:
                replugged(time.monotonic())
            self.replugged_at = time.monotonic()

    def unplug_for(self, seconds: float) -> None:
        """Unplug now and plug back after `seconds` (done by the serving thread)."""
        self.unplug()
        self._replug_at = time.monotonic() + seconds

    def stall(self, seconds: float) -> None:
        """Answer nothing for `seconds` (commands are still read, and dropped)."""
        self._stall_until = time.monotonic() + seconds

    @property
    def stalled(self) -> bool:
        return time.monotonic() < self._stall_until

    def _link_to(self, target: str) -> None:
        if self.link is None:
            return
        tmp = self.link.with_name(f".{self.link.name}.{os.getpid()}.tmp")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(target)
        os.replace(tmp, self.link)  # atomic: the link is never half there

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    def _scheduled_faults(self, now: float) -> None:
        lf = self.link_faults
        if self._replug_at is not None and time.monotonic() >= self._replug_at:
            self.replug()
        if lf.unplug_every_s and self.plugged and now >= (self.unplugs + 1) * lf.unplug_every_s:
            self.unplug_for(lf.replug_after_s)
        if lf.stall_every_s and now >= self._next_stall:
            self._next_stall += lf.stall_every_s
            self.stall(lf.stall_for_s)

    # --- moving bytes --------------------------------------------------------------------------
    def serve_forever(self) -> None:
        t0 = time.monotonic()
        self._next_stall = self.link_faults.stall_every_s
        while not self._stop.is_set():
            now = time.monotonic() - t0
            self._scheduled_faults(now)
            master = self._master
            if master is None:  # unplugged: the device itself goes on (its output goes nowhere)
                self.model.tick(now)
                time.sleep(self.tick_s)
                continue
            try:
                ready, _, _ = select.select([master], [], [], self.tick_s)
            except (OSError, ValueError):
                continue  # unplugged meanwhile
            now = time.monotonic() - t0
            out = b""
            if ready:
                try:
                    data = os.read(master, 4096)
                except OSError:
                    time.sleep(self.tick_s)  # unplugged meanwhile: the loop sees it next time
                    continue
                if not self.faults.unplugged and not self.stalled:
                    out += self.model.feed(data, now)
            out += self.model.tick(now)
            if out and not self.stalled:
                self._write(master, self.faults.apply(out))

    def _write(self, master: int, data: bytes) -> None:
        if not data:
            return
        if self.faults.delay_s:
            time.sleep(self.faults.delay_s)
        try:
            os.write(master, data)
        except OSError:
            pass  # unplugged meanwhile, or nobody listening: the bytes are lost, as on a wire


# --- `m3lab fake` flags for the link faults ------------------------------------------------------
def add_link_arguments(parser: argparse.ArgumentParser, directory: bool = False) -> None:
    """--link and the unplug and stall schedules, for every simulator."""
    from m3lab.cli.argtypes import bounded

    seconds = bounded(float, lo=0.0)
    where = "a directory that gets the symlinks create, urg and arm" if directory else "this symlink"
    parser.add_argument("--link", metavar="PATH",
                        help=f"reach the device through {where}, which a replugged pty takes over (default: the pty "
                             "itself, or a temporary directory when unplugs are asked for)")
    parser.add_argument("--unplug-every", type=seconds, default=0.0, metavar="S",
                        help="pull the cable every S seconds (the pty closes; default 0: never)")
    parser.add_argument("--replug-after", type=seconds, default=1.0, metavar="S",
                        help="plug it back S seconds after each unplug (a new pty; default 1)")
    parser.add_argument("--stall-every", type=seconds, default=0.0, metavar="S",
                        help="stop answering every S seconds (default 0: never)")
    parser.add_argument("--stall-for", type=seconds, default=1.0, metavar="S", help="for S seconds each time (default 1)")


def link_from_args(args: argparse.Namespace, name: str) -> tuple[Path | None, LinkFaults]:
    """The link path (a temporary one when unplugs are asked for without --link) and the schedule."""
    faults = LinkFaults(args.unplug_every, args.replug_after, args.stall_every, args.stall_for)
    link = Path(args.link) if args.link else None
    if link is None and faults.unplug_every_s:
        link = Path(tempfile.mkdtemp(prefix="m3lab-fake-")) / name
    return link, faults
