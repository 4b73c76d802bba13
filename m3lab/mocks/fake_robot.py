"""A simulated assembly robot: a Create, its URG and its arm's Dynamixel bus, each on its own pty,
all three acting on one `m3lab.world.World`.

The three device models are the ones `m3lab fake create|urg|arm` run alone; here they share a
body in the world. The Create's wheels carry the robot's base_link across the floor
(`BodyOnCreate`), the URG mounted on it scans the world's geometry from where the body is
(`MountedUrg`: caches, standing and fallen tiles, other robots), and the arm's gripper closes on
a real tile of the world and lets it go into it (`GraspingArm`). That is what lets the
behaviours run unchanged against their real drivers in a test. The world is the simulator's
truth: tests may read it, the drivers and behaviours never do.

Alone (`FakeRobot.build`, `m3lab fake robot`), the robot gets a world of its own made from a
laser scene: the scene's segments are fixed walls, and the default scene's parts cache and
structure base get bodies (a cache whose tile sits 4 cm behind its face, a base block whose top
is at 4 cm). In a simulated lab (m3lab.mocks.fake_lab) every robot is built on the lab's one world.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT
from m3lab.cli.argtypes import nonnegative_float
from m3lab.config import parse_pose2d
from m3lab.drivers.crustcrawler import control_table as ct
from m3lab.drivers.crustcrawler.config import ArmConfig, default_config
from m3lab.drivers.crustcrawler.kinematics import forward
from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_urg import FakeUrg, Scene, default_scene, load_scene
from m3lab.mocks.pty_device import Faults, LinkFaults, PtyDevice, link_from_args
from m3lab.structure.model import TileType
from m3lab.world import World
from m3lab.world.bodies import GRASP_ABOVE_BOTTOM_M, CacheBody, RobotBody, WorldTile
from m3lab.world.poses import between, compose, contains
from m3lab.world.support import Solid

__all__ = ["BodyOnCreate", "DEFAULT_LASER_MOUNT", "FakeRobot", "GraspingArm", "MountedUrg", "Tile", "compose"]

#: the gripper angle at which the fingers meet a tile's sides (every testbed tile is gripped alike)
TILE_WIDTH_RAD = 0.1
#: the default scene's parts cache (its face toward the robot at x 1.35 m) and structure base
DEFAULT_CACHE = CacheBody("cache", (1.5, 0.8, math.pi), "square", drawn=False)
DEFAULT_BASE = Solid(((1.9, -0.3), (2.5, -0.3), (2.5, 0.3), (1.9, 0.3)), 0.0, 0.04)


class BodyOnCreate:
    """The Create's device model, whose wheels carry a robot's body in the world: each change of
    the Create's integrated pose is applied to the body (refused by the world if it would drive
    into another robot: then the wheels slip, and the odometry counts what the floor did not)."""

    def __init__(self, create: FakeCreate, world: World, robot_id: str) -> None:
        self.create, self.world, self.robot_id = create, world, robot_id
        self._last = create.pose

    def _sync(self) -> None:
        now = self.create.pose
        if now != self._last:
            delta, self._last = between(self._last, now), now
            self.world.move_robot(self.robot_id, compose(self.world.robot_pose(self.robot_id), delta))

    def feed(self, data: bytes, now: float) -> bytes:
        out = self.create.feed(data, now)
        self._sync()
        return out

    def tick(self, now: float) -> bytes:
        out = self.create.tick(now)
        self._sync()
        return out


class MountedUrg:
    """A FakeUrg mounted on a robot's body: each scan is measured from body ∘ mount, against the
    world's geometry as it is then (the robot's own body left out)."""

    def __init__(self, urg: FakeUrg, world: World, robot_id: str,
                 mount: tuple[float, float, float] = DEFAULT_LASER_MOUNT) -> None:
        self.urg, self.world, self.robot_id, self.mount = urg, world, robot_id, mount
        self._seen = -1
        urg.sensor_pose = self._sensor_pose  # asked once per scan, not per tick

    def _sensor_pose(self) -> tuple[float, float, float]:
        pose = compose(self.body_pose(), self.mount)
        version = self.world.version
        if version != self._seen:
            self._seen = version
            self.urg.set_segments(self.world.laser_segments(exclude_robot=self.robot_id), pose)
        return pose

    def body_pose(self) -> tuple[float, float, float]:
        """The robot's base_link on the floor (truth)."""
        return self.world.robot_pose(self.robot_id)

    def feed(self, data: bytes, now: float) -> bytes:
        return self.urg.feed(data, now)

    def tick(self, now: float) -> bytes:
        return self.urg.tick(now)

    def replugged(self, now: float) -> None:
        self.urg.replugged(now)


@dataclass
class Tile:
    """A loose tile to put in a robot's own world (`FakeRobot.build(tiles=...)`), by its grasp point."""

    position: np.ndarray          # the grasp point between the fingers, floor frame (z up), m
    width_rad: float = TILE_WIDTH_RAD
    held: bool = False


class TileView:
    """A world tile as the single-robot tests read it: its grasp point and whether it is held."""

    def __init__(self, tile: WorldTile) -> None:
        self._tile = tile

    @property
    def position(self) -> np.ndarray:
        return np.asarray(self._tile.grasp_point(), dtype=float)

    @property
    def held(self) -> bool:
        return self._tile.state == "held"

    @property
    def state(self) -> str:
        return self._tile.state


class GraspingArm:
    """The arm's bus with the world around the gripper: a free tile whose grasp point is within
    `reach_m` of the fingers blocks the gripper at the tile's width, and once gripped it moves
    with the fingers until they open again, when the world settles it where it was let go. The
    arm's geometry is the physical arm's, here the default config, which the driver under test
    merely happens to share."""

    def __init__(self, bus: AxBus, world: World, robot_id: str, config: ArmConfig | None = None,
                 reach_m: float = 0.015) -> None:
        self.bus, self.world, self.robot_id, self.reach_m = bus, world, robot_id, reach_m
        self.config = config or default_config()

    @property
    def tiles(self) -> list[TileView]:
        """Every tile of the world, oldest first (truth, for tests)."""
        with self.world._lock:
            return [TileView(t) for t in self.world.tiles.values()]

    def fingers_on_base(self) -> np.ndarray:
        """The grasp point on base_link, from the servos' present positions."""
        cfg = self.config
        q = [j.from_servo(ct.AX["present_position"].to_si(self.bus.servo(j.servo_id).get("present_position")))
             for j in cfg.joints]
        return (cfg.arm_to_base_link() @ forward(cfg, q))[:3, 3]

    def fingers(self) -> np.ndarray:
        """The grasp point on the floor frame (truth)."""
        return self.world.to_world(self.robot_id, self.fingers_on_base())

    def gripper_rad(self) -> float:
        g = self.config.gripper
        return g.from_servo(ct.AX["present_position"].to_si(self.bus.servo(g.servo_id).get("present_position")))

    def _update(self) -> None:
        g = self.config.gripper
        servo = self.bus.servo(g.servo_id)
        with self.world._lock:
            if self.world.held_by(self.robot_id) is not None:
                if self.gripper_rad() > TILE_WIDTH_RAD + 0.05:  # opened: let go where it is
                    self.world.release(self.robot_id)
                    servo.obstacle = None
                else:
                    self.world.carry(self.robot_id, self.fingers_on_base())
                return
            near = self.world.tile_at(self.fingers(), self.reach_m)
            if near is None or self.gripper_rad() < TILE_WIDTH_RAD:
                servo.obstacle = None
                return
            edge = ct.AX["goal_position"].from_si(g.to_servo(TILE_WIDTH_RAD))
            servo.obstacle = (0.0, float(edge)) if g.sign > 0 else (float(edge), 1023.0)
            if abs(servo.position - edge) <= 1.0:
                self.world.grasp(self.robot_id, near.key)

    def feed(self, data: bytes, now: float) -> bytes:
        self._update()
        out = self.bus.feed(data, now)
        self._update()
        return out

    def tick(self, now: float) -> bytes:
        return self.bus.tick(now)


def arm_bus(speedup: float = 1.0) -> AxBus:
    """The CrustCrawler arm's six AX-12 servos on one bus."""
    return AxBus([AxServo(i, 12, speedup=speedup) for i in range(1, 7)])


@dataclass
class FakeRobot:
    """The three simulated devices of one assembly robot, served on ptys (`paths`), on a world."""

    create: FakeCreate
    laser: MountedUrg
    arm: GraspingArm
    devices: dict[str, PtyDevice]
    world: World
    robot_id: str

    @classmethod
    def on_world(cls, world: World, robot_id: str, laser_mount: tuple[float, float, float] = DEFAULT_LASER_MOUNT,
                 arm_config: ArmConfig | None = None, model: str = "create1", noise_mm: float = 0.0, seed: int = 0,
                 faults: Faults | None = None, link_dir: str | Path | None = None,
                 link_faults: LinkFaults | None = None, speedup: float = 1.0, tick_s: float = 0.001,
                 wheel_speedup: float | None = None) -> FakeRobot:
        """The devices of `robot_id`, already a body of `world`. With `link_dir`, each device is
        reached through a symlink there (`create`, `urg`, `arm`) that survives an unplug;
        `link_faults` unplug and stall each device on that schedule. `tick_s`: how often each
        device's thread wakes when no byte arrives (its streams' time grain). `speedup`: the servos'
        time, and the wheels' unless `wheel_speedup` is given; the laser scans as often as the wheels
        are fast, so that each scan sees the robot moved as far as at 1x."""
        wheels = speedup if wheel_speedup is None else wheel_speedup
        create = FakeCreate(model, speedup=wheels)
        laser = MountedUrg(FakeUrg(noise_mm=noise_mm, seed=seed, speedup=wheels), world, robot_id, laser_mount)
        arm = GraspingArm(arm_bus(speedup), world, robot_id, arm_config)
        models = (("create", BodyOnCreate(create, world, robot_id)), ("urg", laser), ("arm", arm))
        devices = {name: PtyDevice(model_, replace(faults) if faults else None, tick_s,
                                   link=Path(link_dir) / name if link_dir is not None else None,
                                   link_faults=link_faults)
                   for name, model_ in models}  # each its own fault generator
        return cls(create, laser, arm, devices, world, robot_id)

    @classmethod
    def build(cls, scene: Scene | None = None, start: tuple[float, float, float] = (0.0, 0.0, 0.0),
              model: str = "create1", noise_mm: float = 0.0, seed: int = 0,
              faults: Faults | None = None, tiles: list[Tile] | None = None, restock: bool = False,
              link_dir: str | Path | None = None, link_faults: LinkFaults | None = None,
              tile_type: TileType | None = None) -> FakeRobot:
        """A robot alone on a world of its own made from `scene` (default: the default scene).
        `tiles` default: one tile on the default scene's parts cache at (1.5, 0.8), its grasp
        point 4 cm behind the cache's front face and 5 cm up; with `restock`, a new one appears
        there whenever the last is taken. `tile_type`: the tiles' shape (default: the testbed's
        8.5 cm square), which the world's settling judges a released tile by: a structure of 4 cm
        blocks built with squares has its second block cut into the first, and it falls."""
        types = None if tile_type is None else {tile_type.name: tile_type}
        world = World(static_segments=(scene or default_scene()).segments, tile_types=types)
        world.pedestals.append(DEFAULT_BASE)
        cache = replace(DEFAULT_CACHE, stock=None if restock else 0,
                        tile_type=DEFAULT_CACHE.tile_type if tile_type is None else tile_type.name)
        world.add_cache(cache, stocked=tiles is None)
        for t in tiles or ():
            bottom = (float(t.position[0]), float(t.position[1]), float(t.position[2]) - GRASP_ABOVE_BOTTOM_M)
            on_cache = contains(cache.polygon(), bottom[:2])
            world.add_tile(cache.tile_type, bottom, cache.pose[2], "cache" if on_cache else "floor",
                           cache=cache.id if on_cache else None)
        world.add_robot(RobotBody("robot", "assembly", start))
        return cls.on_world(world, "robot", model=model, noise_mm=noise_mm, seed=seed, faults=faults,
                            link_dir=link_dir, link_faults=link_faults)

    @property
    def paths(self) -> dict[str, str]:
        return {name: d.path for name, d in self.devices.items()}

    @property
    def pose(self) -> tuple[float, float, float]:
        """Truth: base_link on the floor."""
        return self.world.robot_pose(self.robot_id)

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
