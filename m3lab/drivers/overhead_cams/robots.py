"""From tag poses to robot base_link poses on the floor, and one localization step over all cameras."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration, project
from m3lab.drivers.overhead_cams.fusion import fuse
from m3lab.drivers.overhead_cams.pose import FloorPose, PoseError, apparent_scales, tag_floor_poses, wrap_angle
from m3lab.drivers.overhead_cams.tags import TagDetection, TagDetector


#: Two cameras placing one tag further apart than this point to a stale extrinsic calibration.
DISAGREEMENT_M = 0.01
#: Apparent scale error beyond which a tag's size or height is reported as wrong (10 corner sigmas).
SCALE_TOLERANCE = 0.02


@dataclass(frozen=True)
class TagSpec:
    """What is known of a tag before it is seen: its size and the height of its (horizontal) plane."""

    size: float
    height: float = 0.0


@dataclass(frozen=True)
class Observation:
    """One camera's view of one tag."""

    camera: int
    tag_id: int
    pose: FloorPose
    stamp: float
    scale: float = float("nan")  # apparent size over tag_size on the tag's plane (plane method)


@dataclass(frozen=True)
class TagEstimate:
    """A tag's fused floor pose, the cameras that saw it and their capture times."""

    tag_id: int
    pose: FloorPose
    cameras: list[int]
    stamps: list[float] = field(default_factory=list)

    @property
    def stamp(self) -> float:
        """The mean capture time of the frames it was seen in (host clock, seconds)."""
        return float(np.mean(self.stamps)) if self.stamps else float("nan")


def base_pose_from_tag(tag: FloorPose, T_base_tag: np.ndarray) -> FloorPose:
    """The base_link's floor pose from its tag's, through the tag's (horizontal) mount on the base.

    The base's position is tag position − R(yaw_base)·t_base_tag, so the tag's yaw error moves the
    base by the lever arm; the covariance carries that.
    """
    mount_yaw = float(np.arctan2(T_base_tag[1, 0], T_base_tag[0, 0]))
    yaw = float(wrap_angle(tag.yaw - mount_yaw))
    c, s = np.cos(yaw), np.sin(yaw)
    ox, oy = T_base_tag[0, 3], T_base_tag[1, 3]
    x = tag.x - (c * ox - s * oy)
    y = tag.y - (s * ox + c * oy)
    J = np.array([[1, 0, s * ox + c * oy], [0, 1, -(c * ox - s * oy)], [0, 0, 1.0]])
    return FloorPose(float(x), float(y), yaw, J @ tag.cov @ J.T)


def observe(
    frames: Sequence[np.ndarray],
    cameras: Sequence[CameraCalibration],
    tag_specs: dict[int, TagSpec] | TagSpec,
    detector: TagDetector,
    method: str = "plane",
    stamps: Sequence[float] | None = None,
    expected: dict[int, tuple[float, float]] | None = None,
) -> list[Observation]:
    """Detect the tags in each camera's frame and compute each known tag's floor pose.

    `tag_specs` is either one spec for every tag, or a mapping that also says which ids count.
    A tag whose pose cannot be computed in one camera (a ray missing its plane) is left out.
    `expected`: tag id -> its floor x, y (where it was last seen); a camera whose detector missed
    it looks again about that place (`TagDetector.detect`'s `near`).
    """
    found: list[Observation] = []
    for index, (frame, camera) in enumerate(zip(frames, cameras, strict=True)):
        stamp = stamps[index] if stamps is not None else float("nan")
        groups: dict[TagSpec, list[TagDetection]] = {}
        near = expected_pixels(camera, expected, tag_specs) if expected else None
        for detection in detector.detect(frame, camera, near=near):
            spec = _spec_of(tag_specs, detection.tag_id)
            if spec is not None:
                groups.setdefault(spec, []).append(detection)
        for spec, detections in groups.items():
            try:
                poses = tag_floor_poses(detections, camera, spec.size, spec.height, method)
                scales = apparent_scales(detections, camera, spec.size, spec.height)
            except PoseError:  # one ray misses the plane: retry tag by tag and leave that one out
                poses = [_pose_or_none(d, camera, spec, method) for d in detections]
                scales = np.full(len(detections), np.nan)
            found += [
                Observation(index, d.tag_id, p, stamp, float(k))
                for d, p, k in zip(detections, poses, scales)
                if p is not None
            ]
    return found


def expected_pixels(camera: CameraCalibration, expected: dict[int, tuple[float, float]],
                    tag_specs: dict[int, TagSpec] | TagSpec) -> dict[int, tuple[float, float]]:
    """Where each expected tag (floor x, y at its spec's height) is in this camera's image: only
    the tags in front of it and inside its frame."""
    if camera.T_world_camera is None:
        return {}
    known = [(tag_id, (x, y, spec.height)) for tag_id, (x, y) in expected.items()
             if (spec := _spec_of(tag_specs, tag_id)) is not None]
    if not known:
        return {}
    points = np.array([p for _, p in known])
    depth = (points - camera.T_world_camera[:3, 3]) @ camera.T_world_camera[:3, 2]   # along the optical axis
    w, h = camera.image_size
    return {tag_id: (float(u), float(v)) for (tag_id, _), (u, v), z in zip(known, project(camera, points), depth)
            if z > 0 and 0 <= u < w and 0 <= v < h}


def _spec_of(tag_specs: dict[int, TagSpec] | TagSpec, tag_id: int) -> TagSpec | None:
    """One spec for every tag, or the mapping's (None: not a tag that counts)."""
    return tag_specs if isinstance(tag_specs, TagSpec) else tag_specs.get(tag_id)


def _pose_or_none(detection: TagDetection, camera: CameraCalibration, spec: TagSpec, method: str) -> FloorPose | None:
    try:
        return tag_floor_poses([detection], camera, spec.size, spec.height, method)[0]
    except PoseError:
        return None


def scale_warnings(observations: Sequence[Observation], tolerance: float = SCALE_TOLERANCE) -> dict[tuple[int, int], str]:
    """A message, keyed by (tag id, camera), for each tag that looks larger or smaller than configured."""
    return {
        (obs.tag_id, obs.camera): f"tag {obs.tag_id} in camera {obs.camera} looks {obs.scale - 1:+.1%} in size on its "
        "plane: check its tag_size and tag_height (or it is not lying flat)"
        for obs in observations
        if np.isfinite(obs.scale) and abs(obs.scale - 1) > tolerance
    }


def disagreements(observations: Sequence[Observation], threshold: float = DISAGREEMENT_M) -> dict[tuple[int, int], str]:
    """A message, keyed by camera pair, for each pair that places a tag more than `threshold` apart.

    The fusion weights only pixel noise; cameras that disagree by centimetres have a calibration
    error the weights do not know of, which the user should fix (`m3lab calibrate extrinsics`).
    """
    messages: dict[tuple[int, int], str] = {}
    by_tag: dict[int, list[Observation]] = {}
    for obs in observations:
        by_tag.setdefault(obs.tag_id, []).append(obs)
    for tag_id, seen in sorted(by_tag.items()):
        for i, a in enumerate(seen):
            for b in seen[i + 1 :]:
                gap = float(np.hypot(a.pose.x - b.pose.x, a.pose.y - b.pose.y))
                pair = (min(a.camera, b.camera), max(a.camera, b.camera))
                if gap > threshold and pair not in messages:
                    messages[pair] = (
                        f"cameras {pair[0]} and {pair[1]} place tag {tag_id} {gap * 1000:.0f} mm apart: "
                        "check their extrinsic calibration (m3lab calibrate extrinsics)"
                    )
    return messages


def fuse_observations(observations: Sequence[Observation]) -> dict[int, TagEstimate]:
    """One fused estimate per tag id seen by at least one camera."""
    by_tag: dict[int, list[Observation]] = {}
    for obs in observations:
        by_tag.setdefault(obs.tag_id, []).append(obs)
    return {
        tag_id: TagEstimate(
            tag_id, fuse([o.pose for o in obs]), sorted({o.camera for o in obs}), [o.stamp for o in obs]
        )
        for tag_id, obs in sorted(by_tag.items())
    }
