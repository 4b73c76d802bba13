"""The lab file (`--lab FILE`): what the testbed has and where it is.

Sections are fields of `LabFile`; a part of the project that needs its own section adds a field
here, so the lab file stays one declaration and a typo in any section is refused. Every section
added after the first lab files (the cameras, the robots' tags, the floor) is optional, so those
files still load. examples/lab.yaml is a commented two-robot lab; docs/lab_file.md explains it.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from m3lab.schema.types import Finite, Matrix4, Positive, Schema, Vector3

#: a pose on the floor or on base_link: x m, y m, yaw rad
Pose2 = Annotated[Vector3, msgspec.Meta(description="a pose: [x m, y m, yaw rad]")]
#: a device URL or path (pyserial URL, /dev/m3lab-..., kinect://N, a fakenect directory)
Url = Annotated[str, msgspec.Meta(min_length=1, description="a device URL or path")]
#: one chunk or several of a Zenoh key expression, without wildcards: `m3lab`, `lab/m3`
KeyPrefix = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*$",
                                        description="key-expression chunks without wildcards, e.g. m3lab")]
#: a Zenoh endpoint `PROTOCOL/ADDRESS:PORT`, e.g. tcp/192.168.1.10:7447
Endpoint = Annotated[str, msgspec.Meta(pattern=r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$",
                                       description="a Zenoh endpoint, e.g. tcp/192.168.1.10:7447")]
RobotId = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_\-]+$",
                                      description="letters, digits, - and _ (it names keys and files)")]


class CameraSpec(Schema):
    """An overhead camera: a V4L2 index, a URL, a video file or an image pattern, and its calibration file."""

    name: str
    device: int | str
    calibration: str
    focus: Finite | None = None
    exposure: Finite | None = None


class CreateSpec(Schema):
    """The robot's iRobot Create: its port (a udev name, e.g. /dev/m3lab-create-1) and which Create."""

    url: Url
    model: Literal["create1", "create2"] = "create1"


class UrgSpec(Schema):
    """The Hokuyo URG laser on its USB ACM port; `model` is what its VV reply should say."""

    url: Url
    model: str = "URG-04LX-UG01"


class ArmSpec(Schema):
    """The CrustCrawler arm's Dynamixel bus (USB2Dynamixel) and its geometry.

    `config` is the arm config file (docs/config/arm.md; relative to the lab file; none: the
    public Smart Arm geometry); `geometry` says where its lengths come from (a drawing, a
    measurement), for the record.
    """

    url: Url
    model: str = "CrustCrawler Smart Arm (AX-12A)"
    config: str | None = None
    geometry: str | None = None
    # the USB adapter's latency timer: the driver waits 2 x it + 2 ms for a servo's status packet
    latency_timer_ms: Annotated[float, msgspec.Meta(gt=0.0, le=500.0, description="ms, the FTDI's 16 by default")] = 16.0


class KinectSpec(Schema):
    """The scanning robot's Kinect: kinect://N (USB) or a fakenect recording directory."""

    url: Url
    model: str = "Kinect for Xbox 360 (1414)"


class DevicesSpec(Schema):
    """The robot's devices; an assembly robot has a Create, a URG and an arm, the scanning robot a Create and a Kinect."""

    create: CreateSpec | None = None
    urg: UrgSpec | None = None
    arm: ArmSpec | None = None
    kinect: KinectSpec | None = None


class KinectMountSpec(Schema):
    """The Kinect's optical centre on base_link at tilt 0, and how far it looks down."""

    x_m: Finite = 0.10
    y_m: Finite = 0.0
    z_m: Positive = 0.55
    pitch_rad: Annotated[float, msgspec.Meta(ge=-1.5708, le=1.5708, description="radians down, within ±pi/2")] = 0.5236


class MountsSpec(Schema):
    """Where the laser and the Kinect sit on base_link (measure them on the robot)."""

    laser: Pose2 | None = None
    kinect: KinectMountSpec | None = None


class SpeedsSpec(Schema):
    """The robot's working speeds (the drivers still hold them to `motion_limits`)."""

    drive_mps: Annotated[float, msgspec.Meta(gt=0.0, le=0.5, description="m/s, > 0 and at most the Create's 0.5")] = 0.1
    turn_radps: Annotated[float, msgspec.Meta(gt=0.0, le=10.0, description="rad/s, > 0 and at most 10")] = 0.5
    arm_radps: Annotated[float, msgspec.Meta(gt=0.0, le=12.0, description="rad/s, > 0 and at most the AX servo's 12")] = 1.0


class RobotSpec(Schema):
    """A robot: its one id, its role, its devices, and the AprilTag on its base that the overhead cameras see."""

    id: RobotId | int
    tag_id: Annotated[int, msgspec.Meta(ge=0, le=586, description="a tag36h11 id, 0..586")]
    tag_size: Positive
    tag_height: Finite
    T_base_tag: Matrix4
    role: Literal["assembly", "scanning"] = "assembly"
    devices: DevicesSpec = DevicesSpec()
    mounts: MountsSpec = MountsSpec()
    speeds: SpeedsSpec = SpeedsSpec()
    start_pose: Pose2 | None = None


class FloorSpec(Schema):
    """Where the structure's origin is on the floor: x m, y m, yaw rad (or `structure.pose`)."""

    structure_pose: Pose2 | None = None


class CacheSpec(Schema):
    """A parts cache: where it is, the tile type it holds, and where a robot stands to take from it."""

    id: RobotId
    pose: Pose2
    tile_type: str
    approach: Pose2
    # the stock tile's yaw on the cache, rad, relative to the cache's pose: the arm has no wrist roll,
    # so a tile keeps its yaw relative to the robot from the cache to the structure
    tile_yaw: Finite = 0.0


class StructureSpec(Schema):
    """The structure to build (a file, relative to the lab file, or a built-in name) and its origin on the floor."""

    file: str
    pose: Pose2 = (0.0, 0.0, 0.0)


class NetworkSpec(Schema):
    """The lab network: Zenoh endpoints to connect to, the prefix of every key, the lab key's file.

    No endpoints: Zenoh's own discovery (multicast scouting on the local network). The key file
    holds the lab's HMAC key in hex (never in the repository; m3lab.coordinator.auth.load_lab_key
    reads it). Declared for the robot and run commands; today's commands (team, localize, behave)
    still take the key from M3LAB_LAB_KEY_FILE / M3LAB_LAB_KEY and the prefix `m3lab`.
    """

    endpoints: list[Endpoint] = []
    prefix: KeyPrefix = "m3lab"
    key_file: str | None = None


class MotionLimitsSpec(Schema):
    """Speed and acceleration limits the drivers enforce (m3lab.runtime.motion); none: the devices' own."""

    wheel_speed_mps: Annotated[float, msgspec.Meta(gt=0.0, le=0.5, description="m/s, > 0 and at most the Create's 0.5")] | None = None
    wheel_accel_mps2: Positive | None = None
    arm_speed_radps: Positive | None = None


class LabFile(Schema):
    """The lab file's top level."""

    cameras: Annotated[list[CameraSpec], msgspec.Meta(min_length=1)]
    robots: Annotated[list[RobotSpec], msgspec.Meta(min_length=1)]
    floor: FloorSpec = FloorSpec()
    caches: list[CacheSpec] = []
    park_poses: dict[RobotId, Pose2] = {}
    structure: StructureSpec | None = None
    network: NetworkSpec = NetworkSpec()
    allow_motion: bool = False
    motion_limits: MotionLimitsSpec = MotionLimitsSpec()
    # a simulated lab's dilated time (`m3lab fake lab --wheel-speedup`): the robots' own time runs this
    # many times faster than the host's, so a robot moves this many times farther per host second
    time_dilation: Annotated[float, msgspec.Meta(ge=1.0, le=64.0, description="1 on a real lab; at most 64")] = 1.0
