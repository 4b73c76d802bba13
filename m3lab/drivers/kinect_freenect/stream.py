"""A Kinect served on a socket (`kinect+tcp://HOST:PORT`, `kinect+unix:///PATH`): the simulated lab's.

`m3lab fake lab` renders the scanning robot's Kinect from its world and serves the frames with
`m3lab.mocks.lab_sensors.KinectFrameServer`; this source reads them as `FreenectKinect` reads
USB: `grab()` returns a 640x480 frame (11-bit raw or mm depth, RGB if asked) with the tilt state.

Requests (meta): `{"op": "grab", "rgb": bool, "depth_format": "11bit"|"mm"}`, `{"op": "tilt"}`,
`{"op": "set_tilt", "tilt_deg": x}`. A reply carries `tilt_raw`, `accel_raw`, `status`, and for a
frame `timestamp`, `time`, `depth_format` and the arrays `depth` (<u2, 480x640) and, if asked,
`rgb` (|u1, 480x640x3). Every field is checked: a wrong size, shape, dtype or value is a
ProtocolError; a dead server a DeviceError at once, a silent one within `timeout_s` (5 s: a
rendered frame takes 0.2-1 s on a loaded 2-core machine).
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from m3lab.drivers.framestream import FrameStreamClient, Message, decode_arrays
from m3lab.drivers.kinect_freenect.calibration import HEIGHT, RAW_NO_DATA, WIDTH
from m3lab.drivers.kinect_freenect.frame import KinectFrame, TiltState
from m3lab.errors import ConfigError, DeviceError, ProtocolError

SCHEME = "kinect"
STREAM_DEPTH_FORMATS = ("11bit", "mm")
FRAME_ARRAYS = {"depth": ("<u2", (HEIGHT, WIDTH)), "rgb": ("|u1", (HEIGHT, WIDTH, 3))}
MAX_BODY = 4096 + HEIGHT * WIDTH * 5  # meta, depth and RGB
MAX_MM = 10_000  # freenect's DEPTH_MM reaches 10 m; 0 is no reading
TILT_RAW_LIMIT = 62  # half-degrees: libfreenect clamps the motor at +-31 degrees
TILT_STATUSES = (0, 1, 4)
_INT16 = (-(2**15), 2**15 - 1)


class _Tilt(msgspec.Struct, frozen=True):
    tilt_raw: int
    accel_raw: tuple[int, int, int]
    status: int


class _FrameMeta(msgspec.Struct, frozen=True):
    tilt_raw: int
    accel_raw: tuple[int, int, int]
    status: int
    timestamp: int
    time: float
    depth_format: str
    arrays: list = []


def is_stream_url(spec: str) -> bool:
    return spec.startswith((f"{SCHEME}+tcp://", f"{SCHEME}+unix://"))


class StreamKinect:
    """A KinectSource reading a frame server; the same interface as FreenectKinect."""

    def __init__(self, url: str, depth_format: str = "11bit", rgb: bool = True, timeout_s: float = 5.0) -> None:
        if depth_format not in STREAM_DEPTH_FORMATS:
            raise ConfigError(f"{url}: a served Kinect gives {' or '.join(STREAM_DEPTH_FORMATS)} depth, not {depth_format}")
        self.url = url
        self.depth_format = depth_format
        self.rgb = rgb
        self._client = FrameStreamClient(url, SCHEME, MAX_BODY, timeout_s)
        self._tilt: TiltState | None = None

    def grab(self) -> KinectFrame:
        reply = self._client.ask({"op": "grab", "rgb": self.rgb, "depth_format": self.depth_format})
        meta = self._convert(reply, _FrameMeta)
        if meta.depth_format != self.depth_format:
            self._client.fail(f"{self.url}: a {meta.depth_format!r} frame where {self.depth_format!r} was asked for")
        if not (0 <= meta.timestamp < 2**32 and math.isfinite(meta.time) and meta.time >= 0):
            self._client.fail(f"{self.url}: timestamp {meta.timestamp} / time {meta.time} out of range")
        self._tilt = self._tilt_state(meta)
        arrays = self._arrays(reply)
        depth = arrays["depth"]
        limit = RAW_NO_DATA if self.depth_format == "11bit" else MAX_MM
        if depth.size and int(depth.max()) > limit:
            self._client.fail(f"{self.url}: depth value {int(depth.max())} over the {self.depth_format} range (<= {limit})")
        if self.rgb and "rgb" not in arrays:
            self._client.fail(f"{self.url}: RGB was asked for but the frame has none")
        return KinectFrame(depth=depth, depth_format=self.depth_format, rgb=arrays.get("rgb"),
                           timestamp=meta.timestamp, time=meta.time, tilt=self._tilt)

    def tilt(self) -> TiltState:
        self._tilt = self._tilt_state(self._convert(self._client.ask({"op": "tilt"}), _Tilt))
        return self._tilt

    def set_tilt(self, degrees: float) -> None:
        if not math.isfinite(degrees):
            raise DeviceError(f"{self.url}: tilt {degrees} is not a number")
        self._tilt = self._tilt_state(self._convert(self._client.ask({"op": "set_tilt", "tilt_deg": float(degrees)}), _Tilt))

    def close(self) -> None:
        self._client.close()

    def __enter__(self) -> StreamKinect:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _convert(self, reply: Message, kind: type) -> object:
        try:
            return msgspec.convert(reply.meta, kind)
        except msgspec.ValidationError as exc:
            self._client.fail(f"{self.url}: bad reply ({exc})")
            raise AssertionError("unreachable") from None

    def _arrays(self, reply: Message) -> dict[str, np.ndarray]:
        try:
            return decode_arrays(reply, FRAME_ARRAYS, self.url, required=("depth",))
        except ProtocolError as exc:
            self._client.fail(str(exc))
            raise AssertionError("unreachable") from None

    def _tilt_state(self, meta: _Tilt | _FrameMeta) -> TiltState:
        if abs(meta.tilt_raw) > TILT_RAW_LIMIT or meta.status not in TILT_STATUSES or not all(
                _INT16[0] <= a <= _INT16[1] for a in meta.accel_raw):
            self._client.fail(f"{self.url}: tilt state out of range (tilt_raw {meta.tilt_raw}, status {meta.status}, "
                              f"accel {meta.accel_raw})")
        return TiltState(tuple(meta.accel_raw), meta.tilt_raw, meta.status)
