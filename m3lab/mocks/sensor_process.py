"""The lab's sensor servers in a child process, fed the world's snapshots over a pipe.

The Kinect's ray casting holds Python's global lock for up to half a second a frame (measured:
a 5 ms ticker thread missed its turn for 0.55 s during a render at load 13). In `m3lab fake
lab`'s process that starved the pty simulators: the scanning robot's Create sent no stream frame
for a second, and `m3lab behave scan` stopped with "no stream frame in 1.0 s". So the servers run
in a process of their own (spawned, not forked: the parent has threads), and ask the parent for
a snapshot whenever they render; the parent's feed thread answers from `snapshot()` and records
what each camera frame showed in the `TruthHistory`. The child never reads the world itself.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import threading
import time
from collections.abc import Callable, Mapping

import numpy as np

from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration
from m3lab.errors import DeviceError
from m3lab.mocks.localization_error import TruthHistory
from m3lab.perception.inspection.views import KinectMount
from m3lab.world.snapshot import WorldSnapshot

log = logging.getLogger(__name__)

START_TIMEOUT_S = 120.0  # the child imports numpy, OpenCV and open3d: seconds on a loaded machine


def pack(snapshot: WorldSnapshot) -> tuple:
    """A snapshot as plain picklable values (its robots are a read-only mapping, which pickle refuses)."""
    return (snapshot.time_s, dict(snapshot.robots), snapshot.tiles, snapshot.caches, snapshot.structure_pose,
            snapshot.structure_name)


def unpack(data: tuple) -> WorldSnapshot:
    time_s, robots, tiles, caches, structure_pose, structure_name = data
    return WorldSnapshot(time_s, robots, tiles, caches, structure_pose, structure_name)


class RemoteServer:
    """What the parent holds of one server in the child: its URL, and a stop that stops them all."""

    def __init__(self, url: str, stop: Callable[[], None]) -> None:
        self.url = url
        self.stop = stop


class SensorProcess:
    """Starts the servers in a child; `urls` names them (`<robot>.kinect`, `camera.<name>`)."""

    def __init__(self, snapshot: Callable[[], WorldSnapshot], kinects: Mapping[str, KinectMount],
                 cameras: Mapping[str, CameraCalibration], tag_images: Mapping[int, np.ndarray] | None,
                 seed: int, history: TruthHistory) -> None:
        self.snapshot = snapshot
        self.history = history
        ctx = multiprocessing.get_context("spawn")
        self._control, child_control = ctx.Pipe()
        self._feed, child_feed = ctx.Pipe()
        self._process = ctx.Process(target=_child_main, name="m3lab lab sensors", daemon=True,
                                    args=(child_control, child_feed, dict(kinects), dict(cameras), dict(tag_images or {}), seed))
        self._process.start()
        child_control.close()
        child_feed.close()
        self._feeder = threading.Thread(target=self._feed_loop, name="lab sensors feed", daemon=True)
        self._feeder.start()
        self._stopped = False
        if not self._control.poll(START_TIMEOUT_S):
            self.stop()
            raise DeviceError(f"the lab's sensor process did not start within {START_TIMEOUT_S:g} s")
        try:
            kind, payload = self._control.recv()
        except (EOFError, OSError):
            self.stop()
            raise DeviceError("the lab's sensor process died while starting") from None
        if kind != "ready":
            self.stop()
            raise DeviceError(f"the lab's sensor process could not start: {payload}")
        self.urls: dict[str, str] = payload

    def _feed_loop(self) -> None:
        while True:
            try:
                kind, stamp = self._feed.recv()
            except (EOFError, OSError):
                return  # the child is gone
            try:
                snap = self.snapshot()
                if kind == "camera":
                    self.history.record(snap, stamp)
                reply: tuple = ("snapshot", pack(snap))
            except Exception as exc:  # noqa: BLE001 - the child reports it to its client as one line
                reply = ("error", f"{type(exc).__name__}: {exc}")
            try:
                self._feed.send(reply)
            except (EOFError, OSError):
                return

    def servers(self) -> dict[str, RemoteServer]:
        return {name: RemoteServer(url, self.stop) for name, url in self.urls.items()}

    def stop(self) -> None:
        """Stop the servers and the child (idempotent); a client waiting on a frame sees the connection close."""
        if getattr(self, "_stopped", False):
            return
        self._stopped = True
        with contextlib.suppress(OSError, EOFError, BrokenPipeError):
            self._control.send(("stop", None))
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(2.0)
        for conn in (self._control, self._feed):
            conn.close()


def _child_main(control, feed, kinects: dict, cameras: dict, tag_images: dict, seed: int) -> None:  # type: ignore[no-untyped-def]
    """The child: start the servers, say their URLs, serve until told to stop (or the parent goes)."""
    from m3lab.mocks.lab_sensors import KinectFrameServer, OverheadCameraServer

    lock = threading.Lock()

    def remote(kind: str) -> Callable[[], WorldSnapshot]:
        def snapshot() -> WorldSnapshot:
            with lock:
                try:
                    feed.send((kind, time.time()))
                    answer, payload = feed.recv()
                except (EOFError, OSError):
                    raise DeviceError("the simulated lab's world is gone (its process stopped)") from None
            if answer != "snapshot":
                raise DeviceError(f"the simulated lab's world: {payload}")
            return unpack(payload)
        return snapshot

    servers: dict = {}
    try:
        for k, (robot, mount) in enumerate(kinects.items()):
            servers[f"{robot}.kinect"] = KinectFrameServer(remote("kinect"), robot, mount, seed=seed + k).start()
        for k, (name, calibration) in enumerate(cameras.items()):
            servers[f"camera.{name}"] = OverheadCameraServer(remote("camera"), calibration, tag_images, name,
                                                             seed=seed + 100 + k).start()
    except Exception as exc:  # noqa: BLE001 - said to the parent in one line
        for server in servers.values():
            server.stop()
        control.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    control.send(("ready", {name: server.url for name, server in servers.items()}))
    with contextlib.suppress(EOFError, OSError):
        control.recv()  # "stop", or EOF when the parent is gone
    for server in servers.values():
        server.stop()
