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
from pathlib import Path

import numpy as np

from m3lab.cli.argtypes import nonnegative_float
from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT
from m3lab.config import parse_pose2d
from m3lab.drivers.crustcrawler import control_table as ct
from m3lab.drivers.crustcrawler.config import ArmConfig, default_config
from m3lab.drivers.crustcrawler.kinematics import forward
from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_urg import FakeUrg, Scene, default_scene, load_scene
from m3lab.mocks.pty_device import Faults, LinkFaults, PtyDevice, link_from_args


def compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """Pose b, given in the frame of pose a, in a's parent frame (SE(2) composition)."""
    ax, ay, ayaw = a
    bx, by, byaw = b
    c, s = math.cos(ayaw), math.sin(ayaw)
    return ax + c * bx - s * by, ay + s * bx + c * by, math.atan2(math.sin(ayaw + byaw), math.cos(ayaw + byaw))


class MountedUrg:
    """A FakeUrg that follows the Create it is mounted on: each scan is measured from
    start ∘ (the Create's integrated pose) ∘ mount, where the wheels have carried it."""

    def __init__(self, urg: FakeUrg, create: FakeCreate, start: tuple[float, float, float],
                 mount: tuple[float, float, float] = DEFAULT_LASER_MOUNT) -> None:
        self.urg, self.create, self.start, self.mount = urg, create, start, mount
        urg.sensor_pose = lambda: compose(self.body_pose(), self.mount)  # asked once per scan, not per tick

    def body_pose(self) -> tuple[float, float, float]:
        """The robot's base_link in the scene (truth)."""
        return compose(self.start, self.create.pose)

    def feed(self, data: bytes, now: float) -> bytes:
        return self.urg.feed(data, now)

    def tick(self, now: float) -> bytes:
        return self.urg.tick(now)

    def replugged(self, now: float) -> None:
        self.urg.replugged(now)


@dataclass
class Tile:
    """A tile in the world (truth): where its grasp point is, and whether the gripper holds it."""

    position: np.ndarray          # the grasp point between the fingers, world frame (z up), m
    width_rad: float = 0.1        # the gripper angle at which the fingers meet its sides
    held: bool = False


class GraspingArm:
    """The arm's bus with the world around the gripper: a tile whose grasp point is within
    `reach_m` of the fingers blocks the gripper at the tile's width, and once gripped it moves
    with the fingers until they open again. The arm's geometry is the physical arm's, here the
    default config, which the driver under test merely happens to share."""

    def __init__(self, bus: AxBus, laser: MountedUrg, tiles: list[Tile], config: ArmConfig | None = None,
                 reach_m: float = 0.015, refill: np.ndarray | None = None) -> None:
        """`refill`: a cache spot where a new tile appears once the last one there has been
        lifted 3 cm off it (a parts cache that an operator keeps stocked)."""
        self.bus, self.laser, self.tiles, self.reach_m = bus, laser, tiles, reach_m
        self.config = config or default_config()
        self.refill = refill

    def fingers(self) -> np.ndarray:
        """The grasp point in the world (truth), from the servos' present positions."""
        cfg = self.config
        q = [j.from_servo(ct.AX["present_position"].to_si(self.bus.servo(j.servo_id).get("present_position")))
             for j in cfg.joints]
        point = (cfg.arm_to_base_link() @ forward(cfg, q))[:3, 3]
        x, y, yaw = self.laser.body_pose()
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([x + c * point[0] - s * point[1], y + s * point[0] + c * point[1], point[2]])

    def gripper_rad(self) -> float:
        g = self.config.gripper
        return g.from_servo(ct.AX["present_position"].to_si(self.bus.servo(g.servo_id).get("present_position")))

    def _update(self) -> None:
        g = self.config.gripper
        servo = self.bus.servo(g.servo_id)
        fingers = self.fingers()
        held = next((t for t in self.tiles if t.held), None)
        if held is not None:
            if self.gripper_rad() > held.width_rad + 0.05:  # opened: let go where it is
                held.held = False
                servo.obstacle = None
            else:
                held.position = fingers
                self._restock()
            return
        near = next((t for t in self.tiles if np.linalg.norm(t.position - fingers) <= self.reach_m), None)
        if near is None or self.gripper_rad() < near.width_rad:
            servo.obstacle = None
            return
        edge = ct.AX["goal_position"].from_si(g.to_servo(near.width_rad))
        servo.obstacle = (0.0, float(edge)) if g.sign > 0 else (float(edge), 1023.0)
        if abs(servo.position - edge) <= 1.0:
            near.held = True

    def _restock(self) -> None:
        if self.refill is None:
            return
        spot = np.asarray(self.refill, dtype=float)
        if all(np.linalg.norm(t.position - spot) > 0.03 for t in self.tiles):
            self.tiles.append(Tile(spot.copy()))

    def feed(self, data: bytes, now: float) -> bytes:
        self._update()
        out = self.bus.feed(data, now)
        self._update()
        return out

    def tick(self, now: float) -> bytes:
        return self.bus.tick(now)


@dataclass
class FakeRobot:
    """The three simulated devices of one assembly robot, served on ptys (`paths`)."""

    create: FakeCreate
    laser: MountedUrg
    arm: GraspingArm
    devices: dict[str, PtyDevice]

    @classmethod
    def build(cls, scene: Scene | None = None, start: tuple[float, float, float] = (0.0, 0.0, 0.0),
              model: str = "create1", noise_mm: float = 0.0, seed: int = 0,
              faults: Faults | None = None, tiles: list[Tile] | None = None, restock: bool = False,
              link_dir: str | Path | None = None, link_faults: LinkFaults | None = None) -> FakeRobot:
        """`tiles` default: one tile on the default scene's parts cache at (1.5, 0.8), its grasp
        point 4 cm behind the cache's front face and 5 cm up; with `restock`, a new one appears
        there whenever the last is taken. With `link_dir`, each device is reached through a
        symlink there (`create`, `urg`, `arm`) that survives an unplug; `link_faults` unplug and
        stall each device on that schedule."""
        create = FakeCreate(model)
        laser = MountedUrg(FakeUrg(scene or default_scene(), noise_mm=noise_mm, seed=seed), create, start)
        spot = np.array([1.39, 0.8, 0.05])
        if tiles is None:
            tiles = [Tile(spot.copy())]
        arm = GraspingArm(AxBus([AxServo(i, 12) for i in range(1, 7)]), laser, tiles, refill=spot if restock else None)
        devices = {name: PtyDevice(model_, replace(faults) if faults else None,
                                   link=Path(link_dir) / name if link_dir is not None else None,
                                   link_faults=link_faults)
                   for name, model_ in (("create", create), ("urg", laser), ("arm", arm))}  # each its own fault generator
        return cls(create, laser, arm, devices)

    @property
    def paths(self) -> dict[str, str]:
        return {name: d.path for name, d in self.devices.items()}

    @property
    def pose(self) -> tuple[float, float, float]:
        """Truth: base_link in the scene."""
        return self.laser.body_pose()

    def start(self) -> FakeRobot:
        for d in self.devices.values():
            d.start()
        return self

    def stop(self) -> None:
        for d in self.devices.values():
            d.stop()

    def __enter__(self) -> FakeRobot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", help="YAML scene for the laser (polygons, segments); default: arena, caches, structure")
    parser.add_argument("--start", default="0,0,0", metavar="X,Y,YAW",
                        help="the robot's start pose in the scene, metres and radians (default 0,0,0)")
    parser.add_argument("--model", choices=("create1", "create2"), default="create1", help="which Create to simulate")
    parser.add_argument("--noise-mm", type=nonnegative_float, default=0.0, help="standard deviation of laser range noise, mm")
    parser.add_argument("--restock", action="store_true", help="a new tile appears on the cache whenever one is taken")


def build_robot(args: argparse.Namespace, faults: Faults) -> FakeRobot:
    scene = load_scene(args.scene) if args.scene else default_scene()
    link, link_faults = link_from_args(args, "robot")
    return FakeRobot.build(scene, parse_pose2d(args.start, "--start"), args.model, args.noise_mm, args.seed, faults,
                           restock=args.restock, link_dir=link, link_faults=link_faults)
