"""The live Kinect v1, through libfreenect's Python binding (`freenect`).

The binding's sync API prints libfreenect's complaints on the C-level stdout/stderr and then
returns None when no Kinect is attached; this class checks `num_devices` first, captures the
C output around device opening, and raises one DeviceError instead.

It uses the binding's asynchronous API (one context, one device) because only that exposes
the tilt motor and accelerometer next to the frames; `libfreenect_sync` would open the device
a second time.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from m3lab.drivers.kinect_freenect.calibration import HEIGHT, WIDTH
from m3lab.drivers.kinect_freenect.frame import KinectFrame, TiltState
from m3lab.errors import DeviceError
from m3lab.extras import require

freenect: Any = None  # libfreenect's binding (extra `kinect`), imported when a Kinect is opened


def _binding() -> Any:
    """The freenect module, or MissingExtra naming `m3lab[kinect]` (it also needs libfreenect)."""
    global freenect
    if freenect is None:
        freenect = require("freenect", "kinect")
    return freenect


TILT_LIMIT_DEG = 27.0  # the motor's range (Microsoft's SDK limit); libfreenect itself clamps at +-31 degrees


@contextlib.contextmanager
def captured_c_output() -> Iterator[list[str]]:
    """Redirect file descriptors 1 and 2 (where libfreenect's C code prints) into a buffer."""
    lines: list[str] = []
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield lines
        finally:
            libc.fflush(None)  # C stdio buffers what printf wrote; push it into the sink, not the terminal
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            lines.extend(line.strip() for line in sink.read().decode(errors="replace").splitlines() if line.strip())


def _depth_constant(depth_format: str) -> int:
    return {"11bit": freenect.DEPTH_11BIT, "mm": freenect.DEPTH_MM, "registered": freenect.DEPTH_REGISTERED}[depth_format]


class FreenectKinect:
    """One Kinect v1: depth (11-bit raw, mm, registered mm), RGB, tilt motor and accelerometer."""

    def __init__(self, index: int = 0, depth_format: str = "11bit", rgb: bool = True, timeout: float = 2.0) -> None:
        _binding()
        self.index = index
        self.depth_format = depth_format
        self.timeout = timeout
        self._want_rgb = rgb
        self._depth: tuple[np.ndarray, int] | None = None
        self._rgb: tuple[np.ndarray, int] | None = None
        with captured_c_output() as noise:
            self._ctx = freenect.init()
        if self._ctx is None:
            raise DeviceError(f"libfreenect cannot start a USB context: {'; '.join(noise) or 'no detail'}")
        count = freenect.num_devices(self._ctx)
        if count <= index:
            freenect.shutdown(self._ctx)
            raise DeviceError(f"no Kinect at index {index}: libfreenect sees {count} Kinect(s) on USB")
        with captured_c_output() as noise:
            self._dev = freenect.open_device(self._ctx, index)
        if self._dev is None:
            freenect.shutdown(self._ctx)
            raise DeviceError(f"cannot open Kinect {index}: {'; '.join(noise) or 'libfreenect gave no reason'}")
        self._start()

    def _start(self) -> None:
        freenect.set_depth_mode(self._dev, freenect.RESOLUTION_MEDIUM, _depth_constant(self.depth_format))
        freenect.set_depth_callback(self._dev, self._on_depth)
        freenect.start_depth(self._dev)
        if self._want_rgb:
            freenect.set_video_mode(self._dev, freenect.RESOLUTION_MEDIUM, freenect.VIDEO_RGB)
            freenect.set_video_callback(self._dev, self._on_rgb)
            freenect.start_video(self._dev)

    # The binding's arrays wrap libfreenect's buffers, which it reuses: copy them at once.
    def _on_depth(self, dev: Any, data: np.ndarray, timestamp: int) -> None:
        self._depth = (np.array(data, dtype=np.uint16, copy=True).reshape(HEIGHT, WIDTH), int(timestamp))

    def _on_rgb(self, dev: Any, data: np.ndarray, timestamp: int) -> None:
        self._rgb = (np.array(data, dtype=np.uint8, copy=True).reshape(HEIGHT, WIDTH, 3), int(timestamp))

    def tilt(self) -> TiltState:
        """The motor's tilt angle and the accelerometer, read now."""
        freenect.update_tilt_state(self._dev)
        state = freenect.get_tilt_state(self._dev)
        return TiltState(
            accel_raw=(int(state.accelerometer_x), int(state.accelerometer_y), int(state.accelerometer_z)),
            tilt_raw=int(state.tilt_angle),
            status=int(state.tilt_status),
        )

    def set_tilt(self, degrees: float) -> None:
        if abs(degrees) > TILT_LIMIT_DEG:
            raise DeviceError(f"tilt {degrees} deg is outside the Kinect's range of +-{TILT_LIMIT_DEG} deg")
        freenect.set_tilt_degs(self._dev, float(degrees))

    def grab(self) -> KinectFrame:
        """Wait for the next depth frame (and an RGB frame, if enabled) and return it."""
        self._depth = None
        self._rgb = None if self._want_rgb else self._rgb
        deadline = time.monotonic() + self.timeout
        while self._depth is None or (self._want_rgb and self._rgb is None):
            if freenect.process_events(self._ctx) < 0:
                raise DeviceError(f"Kinect {self.index}: libfreenect's USB event loop failed (unplugged?)")
            if time.monotonic() > deadline:
                raise DeviceError(f"Kinect {self.index}: no frame within {self.timeout} s")
        depth, stamp = self._depth
        return KinectFrame(
            depth=depth,
            depth_format=self.depth_format,
            rgb=self._rgb[0] if self._rgb else None,
            timestamp=stamp,
            time=time.time(),
            tilt=self.tilt(),
        )

    def close(self) -> None:
        if getattr(self, "_dev", None) is not None:
            freenect.stop_depth(self._dev)
            if self._want_rgb:
                freenect.stop_video(self._dev)
            freenect.close_device(self._dev)
            self._dev = None
        if getattr(self, "_ctx", None) is not None:
            freenect.shutdown(self._ctx)
            self._ctx = None

    def __enter__(self) -> FreenectKinect:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
