"""The inspection with things beside the structure that S_a does not hold (issue 15).

Another robot (a 0.33 x 0.33 x 0.10 m base, its 5 x 5 x 40 cm arm on the side toward the
structure) and a tile hanging in a gripper are rendered into the virtual Kinect's frames; the
inspection gets only the frames, the pose guess and S_a.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.perception.inspection import TileState, VirtualStructure, inspect_view
from m3lab.perception.inspection.align import IcpStage, icp
from m3lab.perception.inspection.pipeline import pose_error
from m3lab.perception.inspection.views import KinectMount
from m3lab.perception.kinect_render import CLUTTER, KinectNoise, KinectScene, render_frame, structure_meshes
from m3lab.structure.loader import load_structure

CAL = KinectCalibration()
MOUNT = KinectMount()


@pytest.fixture(scope="module")
def testbed():
    return load_structure("testbed")


def near_side_x(structure) -> float:
    """The structure's smallest x (its side toward a Kinect on the -x side)."""
    return min(v[:, 0].min() for v, _ in structure_meshes(structure).values())


def scene_with_robot(structure, gap_m: float, y: float = 0.05, missing=()):
    """The structure, and a robot on its -x side, its arm's face gap_m from the nearest tile."""
    scene = KinectScene()
    scene.add_floor()
    scene.add_structure(structure, tiles=[t for t in structure.tiles if t not in missing])
    scene.add_robot((near_side_x(structure) - gap_m - 0.165, y), 0.0)
    return scene


def frame(scene, pose, rng):
    T = MOUNT.T_world_camera(pose)
    r = render_frame(scene, T, CAL.intrinsics("depth"), KinectNoise(), rng=rng)
    return CAL.depth_model.raw_to_metres(r.raw), T, r


def facing_from_minus_x(structure, dy=0.0):
    cx, cy = structure.centroid()
    return (cx - 0.8, cy + dy, 0.0)


def test_the_robot_is_rendered_as_clutter(testbed) -> None:
    scene = scene_with_robot(testbed, 0.08)
    _, _, r = frame(scene, facing_from_minus_x(testbed), 0)
    assert np.count_nonzero(r.tile_ids == CLUTTER) > 5000
    # the arm stands in front of tiles: it hides pixels that would show a tile without the robot
    bare = KinectScene()
    bare.add_floor()
    bare.add_structure(testbed)
    _, _, b = frame(bare, facing_from_minus_x(testbed), 0)
    assert np.count_nonzero((b.tile_ids >= 0) & (r.tile_ids == CLUTTER)) > 300


@pytest.mark.parametrize("gap_m", [0.03, 0.08])
def test_a_robot_beside_the_structure_neither_slips_the_view_nor_invents_a_missing_tile(testbed, gap_m) -> None:
    pose = facing_from_minus_x(testbed)
    depth, T_true, _ = frame(scene_with_robot(testbed, gap_m), pose, 3)
    guess = MOUNT.T_world_camera((pose[0] + 0.03, pose[1] - 0.03, math.radians(7.0)))
    result = inspect_view(depth, guess, VirtualStructure(testbed), CAL)
    position, angle = pose_error(result.T_icp, T_true)
    assert result.aligned, (result.alignment, result.explained)
    assert position < 0.003 and math.degrees(angle) < 0.2
    assert abs(result.T_icp[2, 3] - T_true[2, 3]) < 0.002  # the height stays the floor's, no layer slip
    assert TileState.MISSING not in result.states.values()


def test_a_robot_in_front_of_tiles_makes_them_occluded_and_a_missing_tile_is_still_found(testbed) -> None:
    pose = facing_from_minus_x(testbed)
    depth, T_true, r = frame(scene_with_robot(testbed, 0.05, missing={9}), pose, 5)
    result = inspect_view(depth, MOUNT.T_world_camera((pose[0] - 0.02, pose[1] + 0.02, math.radians(-5.0))),
                          VirtualStructure(testbed), CAL)
    assert result.aligned
    cast = VirtualStructure(testbed).cast(T_true, CAL.intrinsics("depth"))["tile_ids"]
    hidden = [t for t in testbed.tiles if np.count_nonzero(cast == t) > 300
              and np.count_nonzero((cast == t) & (r.tile_ids == CLUTTER)) > 0.9 * np.count_nonzero(cast == t)]
    assert hidden, "the arm should hide at least one tile entirely"
    assert all(result.states[t] is TileState.OCCLUDED for t in hidden)
    assert [t for t, s in result.states.items() if s is TileState.MISSING] == [9]


def test_a_tile_hanging_above_the_structure_pulls_nothing(testbed) -> None:
    scene = KinectScene()
    scene.add_floor()
    scene.add_structure(testbed)
    top = max(v[:, 2].max() for v, _ in structure_meshes(testbed).values())
    cx, cy = testbed.centroid()
    scene.add_box((cx, cy, top + 0.05 + 0.02), (0.085, 0.085, 0.04), 0.3, CLUTTER)
    pose = facing_from_minus_x(testbed, dy=0.02)
    depth, T_true, _ = frame(scene, pose, 7)
    result = inspect_view(depth, MOUNT.T_world_camera((pose[0] + 0.04, pose[1], math.radians(-9.0))), VirtualStructure(testbed), CAL)
    assert result.aligned and pose_error(result.T_icp, T_true)[0] < 0.002
    assert TileState.MISSING not in result.states.values()


def test_the_icp_holds_height_roll_and_pitch(testbed) -> None:
    """Points pulled toward a lower layer move the pose in x, y and yaw only."""
    virtual = VirtualStructure(testbed)
    rng = np.random.default_rng(0)
    points = rng.uniform(virtual.aabb[0], virtual.aabb[1], (2000, 3))
    T0 = np.eye(4)
    T0[:3, :3] = np.array([[1, 0, 0], [0, math.cos(0.05), -math.sin(0.05)], [0, math.sin(0.05), math.cos(0.05)]])
    T0[:3, 3] = (0.01, -0.02, 0.03)
    T = icp(points, virtual.field, T0, [IcpStage(0.08, 10), IcpStage(0.02, 3, exact=True)])
    assert T[2, 3] == pytest.approx(T0[2, 3], abs=1e-12)
    assert np.allclose(T[:3, :3].T @ [0, 0, 1], T0[:3, :3].T @ [0, 0, 1], atol=1e-12)  # the up direction in the moved frame
