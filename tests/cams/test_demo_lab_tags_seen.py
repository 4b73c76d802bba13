"""Every assembly robot's tag is found at each of its caches on the demo lab, in the simulated
lab's cameras, by the localizer's OpenCV detector with the localizer's last sighting as a hint.

A demo robot stood at its far cache for minutes unseen, and its deadman stopped it: OpenCV's
detector lost its 20 px tag near the edge of the north camera (5 m up). A tag the full-frame pass
misses is now looked for again with AprilTag 3 about where it was last seen."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from m3lab.drivers.overhead_cams.robots import TagSpec, observe
from m3lab.drivers.overhead_cams.tags import TagDetector
from m3lab.labconfig import load_lab_config
from m3lab.mocks.lab_sensors import OverheadCameraServer, cameras_over, load_tag_images
from m3lab.world.lab import world_from_lab

DEMO_LAB = Path(__file__).resolve().parents[2] / "examples" / "demo-lab.yaml"


@pytest.mark.parametrize("robot_id", ["m3-1", "m3-2"])
def test_each_assembly_robot_is_seen_at_each_of_its_caches(robot_id, shared_dir):
    lab = load_lab_config(DEMO_LAB)
    points = [lab.floor.structure_pose[:2], *[c.pose[:2] for c in lab.caches], *[c.approach[:2] for c in lab.caches],
              *[p[:2] for p in lab.park_poses.values()], *[r.start_pose[:2] for r in lab.robots if r.start_pose]]
    cameras = cameras_over(points, len(lab.cameras))   # as m3lab fake lab makes them for this lab
    tags = load_tag_images(shared_dir / "tags")
    robot = next(r for r in lab.robots if r.id == robot_id)
    specs = {robot.tag_id: TagSpec(robot.tag_size, robot.tag_height)}
    detector = TagDetector(backend="opencv")
    places = [tuple(c.approach) for c in lab.caches if c.id.startswith(robot_id)]
    places += [(-2.391, -0.193, -1.55)] if robot_id == "m3-2" else []   # where the demo's m3-2 stood unseen
    unseen, unhinted = [], []
    for x, y, yaw in places:
        for dy, dyaw in ((0.0, 0.0), (0.01, 0.03), (-0.015, -0.05)):  # where and how a go-to may end
            world = world_from_lab(lab)
            world.move_robot(robot_id, (x, y + dy, yaw + dyaw))
            frames = [OverheadCameraServer(world.snapshot, c, tags, f"c{k}", seed=k).render() for k, c in enumerate(cameras)]
            tag_xy = (x + 0.05 * math.cos(yaw + dyaw), y + dy + 0.05 * math.sin(yaw + dyaw))  # T_base_tag's 5 cm
            last = {robot.tag_id: (tag_xy[0] + 0.03, tag_xy[1] - 0.02)}   # a sighting a few cm back
            if not observe(frames, cameras, specs, detector, expected=last):
                unseen.append((x, y + dy, round(math.degrees(dyaw), 1)))
            if not observe(frames, cameras, specs, detector):
                unhinted.append((x, y + dy))
    assert not unseen, f"{robot_id}'s tag not found at {unseen}"
    print(f"{robot_id}: without the hint, {len(unhinted)} of {3 * len(places)} missed")


def test_a_hint_finds_only_the_tag_it_names(shared_dir):
    """A hint for a tag not in the picture, or off the image, adds nothing; the box's search keeps
    only the id it was asked for."""
    lab = load_lab_config(DEMO_LAB)
    camera = cameras_over([(0.0, 0.0), (1.0, 1.0)], 1)[0]
    world = world_from_lab(lab)
    frame = OverheadCameraServer(world.snapshot, camera, load_tag_images(shared_dir / "tags"), "c", seed=0).render()
    plain = {d.tag_id for d in TagDetector(backend="opencv").detect(frame, camera)}
    hinted = TagDetector(backend="opencv").detect(frame, camera, near={7: (640.0, 360.0), 9: (-50.0, 10.0)})
    assert {d.tag_id for d in hinted} == plain and 7 not in plain
