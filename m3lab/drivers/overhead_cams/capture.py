"""Frames from any number of cameras with `cv2.VideoCapture`, each stamped with its capture time.

A source is a V4L2 device index (`0`), a URL (`rtsp://…`, `http://…`), a video file or an image
sequence pattern (`frames/%04d.png`), or a frame server (`camera+tcp://HOST:PORT`, the simulated
lab's rendered cameras; `stream.StreamCapture`), so recorded and rendered frames go through the
same path as a live camera. On a device, autofocus and auto exposure are switched off and the configured
focus and exposure set, because a changing focus changes the intrinsics the calibration measured.

The cameras are grabbed first and decoded afterwards (`grab()` then `retrieve()`), which is how
OpenCV recommends taking near-simultaneous frames from several cameras; each frame's stamp is the
host clock (`time.time()`) right after its `grab()` returned.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from m3lab.drivers.overhead_cams.stream import StreamCapture, is_stream_url
from m3lab.errors import DeviceError

log = logging.getLogger(__name__)

#: V4L2's V4L2_EXPOSURE_MANUAL, which OpenCV's V4L2 backend passes straight through.
V4L2_EXPOSURE_MANUAL = 1


class EndOfStream(DeviceError):
    """A video file or image sequence has no more frames (a normal end, not a fault)."""


@dataclass(frozen=True)
class Frame:
    camera: str
    image: np.ndarray
    stamp: float  # host clock at capture (time.time(), seconds)


def parse_source(device: int | str) -> int | str:
    """A device index stays an int (also when written as "0"); anything else is a URL or a path."""
    if isinstance(device, str) and device.strip().isdigit():
        return int(device)
    return device


class Camera:
    """One `cv2.VideoCapture`, opened with a clear error instead of OpenCV's silent failure."""

    def __init__(
        self,
        name: str,
        device: int | str,
        image_size: tuple[int, int] | None = None,
        focus: float | None = None,
        exposure: float | None = None,
    ) -> None:
        self.name = name
        self.source = parse_source(device)
        if isinstance(self.source, int):
            self._cap = cv2.VideoCapture(self.source, cv2.CAP_V4L2)
        elif is_stream_url(self.source):
            self._cap = StreamCapture(self.source, image_size)
        else:
            self._cap = cv2.VideoCapture(self.source)
        if not self._cap.isOpened():
            raise DeviceError(f"camera {name!r}: cannot open {self.source!r} with cv2.VideoCapture")
        if isinstance(self.source, int):
            self._fix_settings(image_size, focus, exposure)

    def _fix_settings(self, image_size: tuple[int, int] | None, focus: float | None, exposure: float | None) -> None:
        wanted: list[tuple[str, int, float]] = []
        if image_size is not None:
            wanted += [("width", cv2.CAP_PROP_FRAME_WIDTH, image_size[0]), ("height", cv2.CAP_PROP_FRAME_HEIGHT, image_size[1])]
        if focus is not None:
            wanted += [("autofocus off", cv2.CAP_PROP_AUTOFOCUS, 0), ("focus", cv2.CAP_PROP_FOCUS, focus)]
        if exposure is not None:
            wanted += [
                ("auto exposure off", cv2.CAP_PROP_AUTO_EXPOSURE, V4L2_EXPOSURE_MANUAL),
                ("exposure", cv2.CAP_PROP_EXPOSURE, exposure),
            ]
        for label, prop, value in wanted:
            if not self._cap.set(prop, value):
                log.warning("camera %r: the device refused %s = %s", self.name, label, value)

    def grab(self) -> float:
        """Take a frame into the driver's buffer; returns its capture stamp."""
        if not self._cap.grab():
            if isinstance(self.source, str) and "://" not in self.source:
                raise EndOfStream(f"camera {self.name!r}: {self.source!r} has no more frames")
            raise DeviceError(f"camera {self.name!r}: no frame from {self.source!r} (unplugged or stalled)")
        return time.time()

    def retrieve(self, stamp: float) -> Frame:
        ok, image = self._cap.retrieve()
        if not ok or image is None:
            raise DeviceError(f"camera {self.name!r}: grabbed a frame from {self.source!r} but could not decode it")
        exposed = getattr(self._cap, "frame_time", None)  # a frame server says when it rendered the frame
        return Frame(self.name, image, stamp if exposed is None else exposed)

    def read(self) -> Frame:
        return self.retrieve(self.grab())

    def close(self) -> None:
        self._cap.release()

    def __enter__(self) -> Camera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def grab_all(cameras: Sequence[Camera]) -> list[Frame]:
    """One frame from each camera, grabbed back to back before any is decoded."""
    stamps = [camera.grab() for camera in cameras]
    return [camera.retrieve(stamp) for camera, stamp in zip(cameras, stamps)]
