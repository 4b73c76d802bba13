"""Run events as Foxglove's well-known messages: the live view and the MCAP recording.

Both are sinks of one foxglove-sdk `Context`: every event is encoded once, onto its channel,
and the SDK hands it to the WebSocket server (the live view, which the Foxglove app opens at
ws://HOST:PORT) and to the MCAP writer (the recording). The topics:

| topic | schema | from |
|---|---|---|
| `/robots/{id}/pose/true`, `/robots/{id}/pose/estimated` | foxglove.PoseInFrame | RobotPose |
| `/tf` | foxglove.FrameTransform (world -> `robot_{id}`, world -> `structure`) | RobotPose (true, else estimated) |
| `/tiles` | foxglove.SceneUpdate | TileChange |
| `/robots/{id}/scan` | foxglove.LaserScan, in frame `robot_{id}` | LaserScan |
| `/cameras/{camera}/image` | foxglove.RawImage | Image |
| `/robots/{id}/state` | JSON | RobotState |
| `/robots/{id}/behaviour` | JSON | BehaviourTransition |
| `/allocation` | JSON | Allocation |
| `/messages` | JSON (the run log's record) | RunMessage |

Log times are nanoseconds on the run's clock (`t` seconds -> `t * 1e9`).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError
from m3lab.structure.model import Structure
from m3lab.viz.events import (Allocation, BehaviourTransition, Event, Image, LaserScan, Pose2D, RobotPose, RobotState,
                              RunMessage, TileChange, check_time)
from m3lab.viz.scene import STRUCTURE_FRAME, WORLD_FRAME, TileScene, tile_shapes, yaw_quaternion

log = logging.getLogger(__name__)

#: up to this many tiles, every tile change sends the whole scene, so a viewer that joins late
#: sees every tile at once; above it, only the tile that changed (the scene grows by id)
FULL_SCENE_MAX = 64
#: the recording's chunks, and how often (s of wall time) the one being filled is finished and
#: flushed: a run killed mid-way loses at most that last second of its MCAP, which
#: m3lab.viz.recording reads up to the tear (the JSONL run log survives a kill line by line)
CHUNK_BYTES = 256 * 1024
FLUSH_S = 1.0
#: RawImage encodings of the pixel layouts an Image allows
_ENCODINGS = {(2, np.dtype(np.uint8)): "mono8", (3, np.dtype(np.uint8)): "rgb8",
              (2, np.dtype(np.uint16)): "16UC1", (2, np.dtype(np.float32)): "32FC1"}
_STATE_SCHEMA = {"type": "object", "properties": {"t": {"type": "number"}, "robot": {"type": "string"},
                                                  "behaviour": {"type": "string"},
                                                  "tile": {"type": ["integer", "null"]}}}


def _ns(t: float) -> int:
    return int(round(t * 1e9))


class FoxgloveSink:
    """Encodes events onto channels of `context`, made as topics first appear. `structure`
    gives the tiles' shapes for the scene; `structure_pose` places the structure in the world."""

    def __init__(self, context: Any, structure: Structure | None = None,
                 structure_pose: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> None:
        self.context = context
        self.shapes = tile_shapes(structure) if structure is not None else {}
        self.scene = TileScene(self.shapes)
        self.structure_pose = structure_pose
        self.tile_state: dict[int, tuple[str, Any]] = {}
        self.tile_time: dict[int, float] = {}
        self._channels: dict[str, Any] = {}
        self._structure_placed = False

    def _channel(self, topic: str, kind: str | None, schema: dict | None = None) -> Any:
        """The channel of `topic`: a well-known Foxglove schema by name (`kind`), else JSON."""
        ch = self._channels.get(topic)
        if ch is None:
            import foxglove
            import foxglove.channels as channels

            if kind is None:
                ch = foxglove.Channel(topic, schema=schema, context=self.context)
            else:
                ch = getattr(channels, f"{kind}Channel")(topic, context=self.context)
            self._channels[topic] = ch
        return ch

    def topics(self) -> list[str]:
        return sorted(self._channels)

    def emit(self, event: Event) -> None:
        check_time(event)
        handler = getattr(self, f"_on_{type(event).__name__}", None)
        if handler is None:
            raise ConfigError(f"{type(event).__name__}: not a run event (m3lab.viz.events)")
        handler(event)

    def close(self) -> None:
        pass

    def _transform(self, t: float, child: str, pose: Pose2D, z_m: float = 0.0) -> None:
        from foxglove.messages import FrameTransform, Quaternion, Timestamp, Vector3

        qx, qy, qz, qw = yaw_quaternion(pose.yaw_rad)
        self._channel("/tf", "FrameTransform").log(
            FrameTransform(timestamp=Timestamp.from_epoch_secs(t), parent_frame_id=WORLD_FRAME, child_frame_id=child,
                           translation=Vector3(x=pose.x_m, y=pose.y_m, z=z_m),
                           rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)), log_time=_ns(t))

    def _on_RobotPose(self, e: RobotPose) -> None:
        from foxglove.messages import Pose, PoseInFrame, Quaternion, Timestamp, Vector3

        qx, qy, qz, qw = yaw_quaternion(e.pose.yaw_rad)
        pose = Pose(position=Vector3(x=e.pose.x_m, y=e.pose.y_m, z=0.0), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))
        self._channel(f"/robots/{e.robot}/pose/{e.source}", "PoseInFrame").log(
            PoseInFrame(timestamp=Timestamp.from_epoch_secs(e.t), frame_id=WORLD_FRAME, pose=pose), log_time=_ns(e.t))
        if e.source == "true" or f"/robots/{e.robot}/pose/true" not in self._channels:
            self._transform(e.t, f"robot_{e.robot}", e.pose)

    def _on_TileChange(self, e: TileChange) -> None:
        from foxglove.messages import SceneUpdate

        if e.tile not in self.shapes:
            raise ConfigError(f"tile {e.tile}: not a tile of the structure the view was given")
        if not self._structure_placed:
            self._transform(e.t, STRUCTURE_FRAME, self.structure_pose)
            self._structure_placed = True
        if e.t < self.tile_time.get(e.tile, -1.0):
            return  # told late (a placement's start, logged at its end): the scene has moved on
        self.tile_time[e.tile] = e.t
        self.tile_state[e.tile] = (e.state, e.pose)
        tiles = self.tile_state if len(self.shapes) <= FULL_SCENE_MAX else {e.tile: self.tile_state[e.tile]}
        entities = [self.scene.entity(tid, state, pose, e.t) for tid, (state, pose) in sorted(tiles.items())]
        self._channel("/tiles", "SceneUpdate").log(SceneUpdate(entities=entities), log_time=_ns(e.t))

    def _on_LaserScan(self, e: LaserScan) -> None:
        from foxglove.messages import LaserScan as FoxScan, Pose, Quaternion, Timestamp, Vector3

        msg = FoxScan(timestamp=Timestamp.from_epoch_secs(e.t), frame_id=f"robot_{e.robot}",
                      pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
                      start_angle=float(e.angles_rad[0]), end_angle=float(e.angles_rad[-1]),
                      ranges=[float(r) for r in e.ranges_m])
        self._channel(f"/robots/{e.robot}/scan", "LaserScan").log(msg, log_time=_ns(e.t))

    def _on_Image(self, e: Image) -> None:
        from foxglove.messages import RawImage, Timestamp

        p = np.ascontiguousarray(e.pixels)
        encoding = _ENCODINGS[(p.ndim, p.dtype)]
        frame = f"robot_{e.robot}" if e.robot is not None else f"camera_{e.camera}"
        msg = RawImage(timestamp=Timestamp.from_epoch_secs(e.t), frame_id=frame, width=p.shape[1], height=p.shape[0],
                       encoding=encoding, step=p.strides[0], data=p.tobytes())
        self._channel(f"/cameras/{e.camera}/image", "RawImage").log(msg, log_time=_ns(e.t))

    def _on_RobotState(self, e: RobotState) -> None:
        self._channel(f"/robots/{e.robot}/state", None, _STATE_SCHEMA).log(
            {"t": e.t, "robot": e.robot, "behaviour": e.behaviour, "tile": e.tile}, log_time=_ns(e.t))

    def _on_BehaviourTransition(self, e: BehaviourTransition) -> None:
        self._channel(f"/robots/{e.robot}/behaviour", None).log(
            {"t": e.t, "robot": e.robot, "machine": e.machine, "event": e.event, "from": e.source, "to": e.target,
             "reason": e.reason}, log_time=_ns(e.t))

    def _on_Allocation(self, e: Allocation) -> None:
        self._channel("/allocation", None).log({"t": e.t, "robot": e.robot, "tiles": list(e.tiles)}, log_time=_ns(e.t))

    def _on_RunMessage(self, e: RunMessage) -> None:
        self._channel("/messages", None).log(json.dumps(e.record, allow_nan=False).encode(), log_time=_ns(e.t))


class FoxgloveOutputs:
    """The live view and the recording of one run, on one context: `emit` every event, then
    `close` (which finishes the MCAP file and stops the server)."""

    def __init__(self, structure: Structure | None = None, *, record: str | Path | None = None,
                 live_port: int | None = None, live_host: str = "127.0.0.1", overwrite: bool = False,
                 structure_pose: Pose2D = Pose2D(0.0, 0.0, 0.0), record_flag: str = "--record",
                 live_flag: str = "--live-view") -> None:
        from m3lab.extras import require

        foxglove = require("foxglove", "viz")
        from foxglove.mcap import MCAPWriteOptions

        self.path = None if record is None else prepare_output(record, overwrite=overwrite, flag=record_flag)
        self.context = foxglove.Context()
        self.sink = FoxgloveSink(self.context, structure, structure_pose)
        self.writer = None
        self.server = None
        self._flushed = time.monotonic()
        if self.path is not None:
            try:
                self.writer = foxglove.open_mcap(self.path, allow_overwrite=overwrite, context=self.context,
                                                 writer_options=MCAPWriteOptions(chunk_size=CHUNK_BYTES))
            except Exception as exc:  # the SDK raises its own error types for I/O
                raise ConfigError(f"{record_flag} {self.path}: cannot write it ({exc})") from None
        if live_port is not None:
            try:
                self.server = foxglove.start_server(name="m3lab", host=live_host, port=live_port, context=self.context)
            except Exception as exc:
                self.close()
                raise ConfigError(f"{live_flag} {live_port}: cannot listen on {live_host}:{live_port} ({exc})") from None
            log.info("live view on ws://%s:%d (open it in the Foxglove app)", live_host, self.server.port)

    @property
    def live_port(self) -> int | None:
        """The port the live view listens on (the one asked for, or the free one given for 0)."""
        return None if self.server is None else self.server.port

    def emit(self, event: Event) -> None:
        self.sink.emit(event)
        if self.writer is not None and time.monotonic() - self._flushed > FLUSH_S:
            self.writer.flush()
            self._flushed = time.monotonic()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    def __enter__(self) -> FoxgloveOutputs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
