"""An overhead camera served on a socket (`camera+tcp://HOST:PORT`, `camera+unix:///PATH`): the simulated lab's.

`StreamCapture` has the part of `cv2.VideoCapture`'s interface that `capture.Camera` uses, so a
served camera goes through the same `Camera`, `grab_all` and localizer as a V4L2 or network
camera. `grab()` sends the request (every camera of `grab_all` is asked before any answers, so
their frames are rendered at about the same moment); `retrieve()` takes the reply and checks it:
an 8-bit grey (H, W) or BGR (H, W, 3) image of the calibrated size, and the time it was
rendered, between the request and the reply (`frame_time`: `Camera` stamps the frame with it, as
a camera's own exposure stamp). Anything else is a ProtocolError; a dead or silent server is a
DeviceError within `timeout_s`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from m3lab.drivers.framestream import FrameStreamClient, decode_arrays
from m3lab.errors import ProtocolError

SCHEME = "camera"
MAX_SIDE_PX = 4096
CLOCK_SLACK_S = 0.05  # the server's clock is this host's: its frame time lies between request and reply


def is_stream_url(source: object) -> bool:
    return isinstance(source, str) and source.startswith((f"{SCHEME}+tcp://", f"{SCHEME}+unix://"))


class StreamCapture:
    """A frame server read like a `cv2.VideoCapture` (isOpened, grab, retrieve, set, release)."""

    def __init__(self, url: str, image_size: tuple[int, int] | None = None, timeout_s: float = 5.0) -> None:
        self.url = url
        self.image_size = image_size
        w, h = image_size if image_size is not None else (MAX_SIDE_PX, MAX_SIDE_PX)
        self._client = FrameStreamClient(url, SCHEME, 4096 + w * h * 3, timeout_s)
        self._pending = False
        self._asked_at = 0.0
        self.frame_time: float | None = None  # the host clock when the server rendered the last frame

    def isOpened(self) -> bool:  # noqa: N802  (cv2.VideoCapture's name)
        return True

    def set(self, prop: int, value: float) -> bool:
        return False  # a rendered camera has no focus or exposure to set

    def grab(self) -> bool:
        if self._pending:  # a frame grabbed and never retrieved: take it off the socket first
            self._client.receive()
        # the time before the request goes: the server may render (and stamp) the frame before this
        # thread runs again, which on a loaded host was later than the 50 ms slack (the demo's
        # localizer ended on "frame time ... is not between the request and now")
        self._asked_at = time.time()
        self._client.send({"op": "grab"})
        self._pending = True
        return True

    def retrieve(self) -> tuple[bool, np.ndarray]:
        if not self._pending:
            self.grab()
        self._pending = False
        reply = self._client.receive()
        shapes = self._expected(reply.meta)
        try:
            image = decode_arrays(reply, {"image": ("|u1", shapes)}, self.url, required=("image",))["image"]
        except ProtocolError as exc:
            self._client.fail(str(exc))
        taken = reply.meta.get("time")
        if isinstance(taken, bool) or not isinstance(taken, (int, float)) or not math.isfinite(taken) \
                or not self._asked_at - CLOCK_SLACK_S <= taken <= time.time() + CLOCK_SLACK_S:
            self._client.fail(f"{self.url}: frame time {taken!r} is not between the request and now")
        self.frame_time = float(taken)
        return True, image

    def _expected(self, meta: dict) -> tuple[int, ...]:
        """The shape the image must have: the calibrated size, grey or BGR (as the reply says)."""
        spec = next((a for a in meta.get("arrays", []) if isinstance(a, dict) and a.get("name") == "image"), None)
        shape = spec.get("shape") if spec else None
        channels = len(shape) == 3 and shape[2] == 3 if isinstance(shape, list) else False
        if self.image_size is not None:
            w, h = self.image_size
        elif isinstance(shape, list) and len(shape) in (2, 3) and all(isinstance(v, int) and 0 < v <= MAX_SIDE_PX for v in shape[:2]):
            h, w = shape[:2]
        else:
            self._client.fail(f"{self.url}: an image of shape {shape!r}, expected (H, W) or (H, W, 3) up to {MAX_SIDE_PX} px")
        return (h, w, 3) if channels else (h, w)

    def release(self) -> None:
        self._client.close()
