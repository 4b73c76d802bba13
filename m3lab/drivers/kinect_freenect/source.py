"""Every Kinect backend has the same small interface, so the code above it cannot tell them apart.

Backends: `FreenectKinect` (the device), `ReplayKinect` (a fakenect recording),
`StreamKinect` (frames served on a socket by the simulated lab) and
`m3lab.perception.kinect_render.VirtualKinect` (the ray-cast scene). One contract test suite
runs against all of them.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

from m3lab.drivers.kinect_freenect.fakenect import FakenectReader
from m3lab.drivers.kinect_freenect.frame import KinectFrame, TiltState
from m3lab.errors import ConfigError, DeviceError


class KinectSource(Protocol):
    def grab(self) -> KinectFrame:
        """The next depth frame (with RGB if the backend has it) and its tilt state."""

    def tilt(self) -> TiltState | None:
        """The tilt motor and accelerometer now (None if unknown)."""

    def set_tilt(self, degrees: float) -> None:
        """Move the tilt motor (up is positive)."""

    def close(self) -> None: ...


class EndOfRecording(DeviceError):
    """A replayed recording has no more frames."""


class ReplayKinect:
    """A fakenect recording played back frame by frame, as a Kinect would deliver them."""

    def __init__(self, directory: str | Path, with_rgb: bool = True) -> None:
        self.reader = FakenectReader(directory)
        self._frames: Iterator[KinectFrame] = self.reader.frames(with_rgb=with_rgb)
        self._last: KinectFrame | None = None

    def grab(self) -> KinectFrame:
        try:
            self._last = next(self._frames)
        except StopIteration:
            raise EndOfRecording(f"{self.reader.directory}: no more frames after {len(self.reader)}") from None
        return self._last

    def tilt(self) -> TiltState | None:
        return self._last.tilt if self._last else None

    def set_tilt(self, degrees: float) -> None:
        raise DeviceError(f"{self.reader.directory} is a recording: its tilt motor cannot move")

    def close(self) -> None:
        self._frames = iter(())

    def __enter__(self) -> ReplayKinect:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_kinect(spec: str, depth_format: str = "11bit", rgb: bool = True) -> KinectSource:
    """`kinect://N` (or `freenect://N`) opens Kinect N on USB; `kinect+tcp://HOST:PORT` or
    `kinect+unix:///PATH` reads a served Kinect (the simulated lab's); a directory replays a recording."""
    from m3lab.drivers.kinect_freenect.stream import StreamKinect, is_stream_url

    if is_stream_url(spec):
        return StreamKinect(spec, depth_format, rgb)
    for scheme in ("kinect://", "freenect://"):
        if spec.startswith(scheme):
            index = spec[len(scheme) :] or "0"
            if not index.isdigit():
                raise ConfigError(f"{spec}: expected {scheme}<index>, e.g. {scheme}0")
            from m3lab.drivers.kinect_freenect.device import FreenectKinect

            return FreenectKinect(int(index), depth_format, rgb)
    if depth_format != "11bit":
        raise ConfigError(f"{spec}: recordings hold raw 11-bit depth only, not {depth_format}")
    return ReplayKinect(spec, with_rgb=rgb)
