"""The simulated lab's Kinect and cameras rendered in a child process, fed the World's snapshots.

Rendering a camera or Kinect frame holds the interpreter for tens of milliseconds; in the
process that serves the serial devices that starves them (an AX servo must answer within
34 ms: measured, 14 of 300 arm pings failed and one took 694 ms while a camera was read in a
loop). So the renderers (m3lab.mocks.lab_sensors, unchanged) run in a child process of the fake
lab. It never sees the World: the parent sends it an immutable `WorldSnapshot` whenever the
world has changed, at most `rate_hz` times a second, and the child renders the latest one.
"""

from __future__ import annotations

import logging
import multiprocessing
import signal
import threading
import time
from pathlib import Path

from m3lab.errors import DeviceError
from m3lab.mocks.localization_error import TruthHistory
from m3lab.world import World

log = logging.getLogger(__name__)

START_TIMEOUT_S = 60.0


class SensorProcess:
    def __init__(self, world: World, lab_file: Path, folder: Path, tag_dir: Path | None = None,
                 seed: int = 0, rate_hz: float = 30.0) -> None:
        """The sensors of the lab file `lab_file` (m3lab.mocks.lab_sensors.serve_for_lab; calibrations
        it makes go in `folder/cams/`), showing `world`."""
        self.world = world
        self.rate_hz = rate_hz
        self.urls: dict[str, str] = {}
        self.calibration_files: dict[str, Path] = {}
        self.truth = TruthHistory()  # every snapshot sent, by host clock: what the frames after it show
        self.listeners: list = []    # each (stamp, snapshot) sent, as it goes (`m3lab fake lab --truth`)
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_child, args=(child, str(Path(lab_file).resolve()), str(Path(folder).resolve()),
                                                         None if tag_dir is None else str(tag_dir), seed),
                                    name="m3lab lab sensors", daemon=True)
        self._stop = threading.Event()
        self._feeder = threading.Thread(target=self._feed, name="sensor snapshots", daemon=True)
        self._send_lock = threading.Lock()

    def start(self) -> SensorProcess:
        self._process.start()
        self._conn.send(self._shown(self.world.snapshot()))
        if not self._conn.poll(START_TIMEOUT_S):
            self.stop()
            raise DeviceError(f"the lab's sensors did not start within {START_TIMEOUT_S:.0f} s")
        reply = self._conn.recv()
        if isinstance(reply, str):
            self.stop()
            raise DeviceError(f"the lab's sensors did not start: {reply}")
        self.urls, self.calibration_files = reply
        self._feeder.start()
        return self

    def _feed(self) -> None:
        seen = self.world.version
        while not self._stop.wait(1.0 / self.rate_hz):
            if self.world.version != seen:
                seen = self.world.version
                try:
                    with self._send_lock:
                        self._conn.send(self._shown(self.world.snapshot()))
                except (BrokenPipeError, OSError):
                    log.warning("the lab's sensor process has gone")
                    return

    def _shown(self, snapshot):  # type: ignore[no-untyped-def]
        stamp = time.time()
        self.truth.record(snapshot, stamp)
        for listener in list(self.listeners):
            listener(stamp, snapshot)
        return snapshot

    def stop(self) -> None:
        self._stop.set()
        if self._feeder.is_alive():
            self._feeder.join(timeout=2.0)
        try:
            with self._send_lock:
                self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=2.0)


def _child(conn, lab_file: str, folder: str, tag_dir: str | None, seed: int) -> None:  # type: ignore[no-untyped-def]
    """The child: serve the sensors on the latest snapshot until told to stop (None) or orphaned."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent stops it
    from m3lab.labconfig import load_lab_config
    from m3lab.mocks.lab_sensors import load_tag_images, serve_for_lab

    latest = [conn.recv()]
    try:
        tags = load_tag_images(tag_dir) if tag_dir else None
        sensors = serve_for_lab(lambda: latest[0], load_lab_config(lab_file), folder, tags, seed=seed)
    except Exception as exc:  # noqa: BLE001 - told to the parent, which reports it in one line
        conn.send(f"{type(exc).__name__}: {exc}")
        return
    try:
        conn.send((sensors.urls(), dict(sensors.calibration_files)))
        while True:
            message = conn.recv()
            if message is None:
                break
            latest[0] = message
    except (EOFError, OSError):
        pass
    finally:
        sensors.stop()
