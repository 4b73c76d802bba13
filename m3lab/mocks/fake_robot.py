"""A simulated assembly robot: a Create, its URG and its arm's Dynamixel bus, each on its own pty.

The three device models are the ones `m3lab fake create|urg|arm` run alone; here the laser is
mounted on the Create, so every scan sees the scene from where the simulated wheels have
carried the robot. That is what lets a behaviour that drives by laser (the LRF alignment in
front of a parts cache) run unchanged against its real drivers in a test. The robot's pose in
the scene is the simulator's truth: tests may read it, the drivers and behaviours never do.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace

from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_urg import FakeUrg, Scene, default_scene, load_scene
from m3lab.mocks.pty_device import Faults, PtyDevice

#: where the laser sits on the Create's base_link (x forward, y left, yaw), metres and radians
DEFAULT_LASER_MOUNT = (0.12, 0.0, 0.0)


def compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """Pose b, given in the frame of pose a, in a's parent frame (SE(2) composition)."""
    ax, ay, ayaw = a
    bx, by, byaw = b
    c, s = math.cos(ayaw), math.sin(ayaw)
    return ax + c * bx - s * by, ay + s * bx + c * by, math.atan2(math.sin(ayaw + byaw), math.cos(ayaw + byaw))


class MountedUrg:
    """A FakeUrg that follows the Create it is mounted on: before it answers or streams, it
    moves its sensor to start ∘ (the Create's integrated pose) ∘ mount."""

    def __init__(self, urg: FakeUrg, create: FakeCreate, start: tuple[float, float, float],
                 mount: tuple[float, float, float] = DEFAULT_LASER_MOUNT) -> None:
        self.urg, self.create, self.start, self.mount = urg, create, start, mount
        self._follow()

    def body_pose(self) -> tuple[float, float, float]:
        """The robot's base_link in the scene (truth)."""
        return compose(self.start, self.create.pose)

    def _follow(self) -> None:
        self.urg.place_sensor(compose(self.body_pose(), self.mount))

    def feed(self, data: bytes, now: float) -> bytes:
        self._follow()
        return self.urg.feed(data, now)

    def tick(self, now: float) -> bytes:
        self._follow()
        return self.urg.tick(now)


@dataclass
class FakeRobot:
    """The three simulated devices of one assembly robot, served on ptys (`paths`)."""

    create: FakeCreate
    laser: MountedUrg
    arm: AxBus
    devices: dict[str, PtyDevice]

    @classmethod
    def build(cls, scene: Scene | None = None, start: tuple[float, float, float] = (0.0, 0.0, 0.0),
              model: str = "create1", noise_mm: float = 0.0, seed: int = 0,
              faults: Faults | None = None) -> "FakeRobot":
        create = FakeCreate(model)
        laser = MountedUrg(FakeUrg(scene or default_scene(), noise_mm=noise_mm, seed=seed), create, start)
        arm = AxBus([AxServo(i, 12) for i in range(1, 7)])
        devices = {name: PtyDevice(model_, replace(faults) if faults else None) for name, model_ in
                   (("create", create), ("urg", laser), ("arm", arm))}  # each its own fault generator
        return cls(create, laser, arm, devices)

    @property
    def paths(self) -> dict[str, str]:
        return {name: d.path for name, d in self.devices.items()}

    @property
    def pose(self) -> tuple[float, float, float]:
        """Truth: base_link in the scene."""
        return self.laser.body_pose()

    def start(self) -> "FakeRobot":
        for d in self.devices.values():
            d.start()
        return self

    def stop(self) -> None:
        for d in self.devices.values():
            d.stop()

    def __enter__(self) -> "FakeRobot":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", help="YAML scene for the laser (polygons, segments); default: arena, caches, structure")
    parser.add_argument("--start", default="0,0,0", metavar="X,Y,YAW",
                        help="the robot's start pose in the scene, metres and radians (default 0,0,0)")
    parser.add_argument("--model", choices=("create1", "create2"), default="create1", help="which Create to simulate")
    parser.add_argument("--noise-mm", type=float, default=0.0, help="standard deviation of laser range noise, mm")


def parse_pose(text: str) -> tuple[float, float, float]:
    from m3lab.errors import ConfigError

    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"--start {text!r}: expected X,Y,YAW in metres and radians, e.g. 0.2,0.8,0.1") from None
    return x, y, yaw


def build_robot(args: argparse.Namespace, faults: Faults) -> FakeRobot:
    scene = load_scene(args.scene) if args.scene else default_scene()
    return FakeRobot.build(scene, parse_pose(args.start), args.model, args.noise_mm, args.seed, faults)
