"""What a robot's sensors saw, told to the operator for the live view and the recording.

The behaviours are handed the devices through these taps, which pass everything through and, now
and then, say what went by as an Event record (m3lab.runtime.events: kinds the run log does not
keep, for views only):

- `ScanTap(urg, say)`: at most one laser scan every `period_s` of a stream the behaviours read,
  `{"kind": "laser_scan", "robot", "t", "angle_min_rad", "angle_step_rad", "ranges_m"}`, every
  `decimate`-th step, a reading the sensor did not give as 0.0 (Foxglove's "no return" below
  range_min);
- `FrameTap(kinect, say)`: each Kinect view the scanning robot takes, its depth shrunk
  `shrink` times each way, `{"kind": "kinect_view", "robot", "t", "width", "height",
  "depth_mm_b64"}` (little-endian uint16 millimetres, 0 where there is no reading).

A tap never changes what the behaviours get, and a record that cannot be sent is the sender's
business (`say` must not raise).
"""

from __future__ import annotations

import base64
import time
from collections.abc import Callable, Iterator

import numpy as np

Say = Callable[[dict], None]


class ScanTap:
    """The URG as the behaviours see it, with a scan said every `period_s` while it streams."""

    def __init__(self, urg, say: Say, period_s: float = 0.5, decimate: int = 2) -> None:  # type: ignore[no-untyped-def]
        self._urg, self._say, self.period_s, self.decimate = urg, say, period_s, decimate
        self._last = -float("inf")

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        return getattr(self._urg, name)

    def stream(self, *args, **kwargs) -> Iterator:  # type: ignore[no-untyped-def]
        for scan in self._urg.stream(*args, **kwargs):
            now = time.monotonic()
            if now - self._last >= self.period_s:
                self._last = now
                self._say(scan_record(scan, self.decimate))
            yield scan


def scan_record(scan, decimate: int = 2) -> dict:  # type: ignore[no-untyped-def]
    angles = np.asarray(scan.angles, dtype=float)[::decimate]
    ranges = np.nan_to_num(np.asarray(scan.ranges, dtype=float)[::decimate], nan=0.0, posinf=0.0, neginf=0.0)
    step = float(angles[1] - angles[0]) if angles.size > 1 else 0.0
    return {"kind": "laser_scan", "angle_min_rad": float(angles[0]) if angles.size else 0.0, "angle_step_rad": step,
            "ranges_m": [round(float(r), 3) for r in ranges]}


class FrameTap:
    """The Kinect as the scanning robot's patrol sees it, each view said shrunk."""

    def __init__(self, kinect, say: Say, shrink: int = 4) -> None:  # type: ignore[no-untyped-def]
        self._kinect, self._say, self.shrink = kinect, say, shrink

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        return getattr(self._kinect, name)

    def grab(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        frame = self._kinect.grab(*args, **kwargs)
        self._say(view_record(frame.depth_metres(), self.shrink))
        return frame


def view_record(depth_m: np.ndarray, shrink: int = 4) -> dict:
    small = np.nan_to_num(np.asarray(depth_m, dtype=float)[::shrink, ::shrink], nan=0.0, posinf=0.0, neginf=0.0)
    mm = np.clip(np.round(small * 1000.0), 0, 65535).astype("<u2")
    return {"kind": "kinect_view", "width": int(mm.shape[1]), "height": int(mm.shape[0]),
            "depth_mm_b64": base64.b64encode(mm.tobytes()).decode("ascii")}


def view_pixels(record: dict) -> np.ndarray:
    """A `kinect_view` record's depth image (HxW uint16 mm); ValueError when it does not fit."""
    return decoded_image(record, "depth_mm_b64", np.dtype("<u2")).astype(np.uint16)


def decoded_image(record: dict, field: str, dtype: np.dtype) -> np.ndarray:
    """The HxW image a record carries base64-encoded in `field` with its `width` and `height`;
    ValueError when its bytes are not width x height pixels of `dtype`."""
    width, height = int(record["width"]), int(record["height"])
    raw = base64.b64decode(record[field], validate=True)
    if width <= 0 or height <= 0 or len(raw) != dtype.itemsize * width * height:
        raise ValueError(f"a {width}x{height} image of {len(raw)} bytes")
    return np.frombuffer(raw, dtype=dtype).reshape(height, width)
