"""A tile's pose in the structure file and the structure's pose on the floor -> where it goes, from where."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from m3lab.behaviours.placer import structure_targets
from m3lab.runtime.placement import half_turn, place_all, place_tile, structure_on_floor
from m3lab.structure.loader import load_structure

TWO_BLOCKS = Path(__file__).parents[1] / "behaviours" / "data" / "two_blocks.yaml"


def test_a_structure_rotated_90_degrees_on_the_floor() -> None:
    s = load_structure(str(TWO_BLOCKS))   # tiles at (0.04, -0.02) and (0.04, 0.02), yaw 0
    pose = (2.0, 1.0, math.pi / 2)        # origin at (2, 1), its x axis along the floor's y
    p1, p2 = place_tile(s, 1, pose, base_top_z_m=0.05), place_tile(s, 2, pose, base_top_z_m=0.05)
    assert p1.floor_xyz == pytest.approx((2.02, 1.04, 0.0))
    assert p2.floor_xyz == pytest.approx((1.98, 1.04, 0.0))
    assert p1.floor_yaw_rad == pytest.approx(math.pi / 2)
    assert p1.face == p2.face == "front"
    # the robot stands 1.1 m in front of the front face (the origin), looking along the structure's x: +y
    assert p1.approach == pytest.approx((2.0, 1.0 - 1.1, math.pi / 2))
    # seen from the face: 4 cm behind it, 2 cm to the right / left, at the base's top + the tile's z
    assert (p1.target.behind_m, p1.target.along_m, p1.target.z_m) == pytest.approx((0.04, -0.02, 0.05))
    assert (p2.target.behind_m, p2.target.along_m) == pytest.approx((0.04, 0.02))
    assert p1.gripper_yaw_rad == pytest.approx(0.0)


def test_the_front_face_targets_are_the_structure_frame_ones() -> None:
    s = load_structure(str(TWO_BLOCKS))
    old = structure_targets(s, 0.05)
    for t, p in place_all(s, (0.3, -0.7, 1.2)).items():
        assert (p.target.behind_m, p.target.along_m, p.target.z_m) == pytest.approx(
            (old[t].behind_m, old[t].along_m, old[t].z_m))


def test_a_deep_tile_is_placed_from_the_nearest_other_face_with_its_yaw(tmp_path: Path) -> None:
    f = tmp_path / "deep.yaml"
    f.write_text("name: deep\ntile_types:\n  block: {footprint: [[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], "
                 "[-0.02, 0.02]], height: 0.04}\ntiles:\n  - {id: 1, type: block, position: [0.04, 0.0, 0.0], yaw: 0.0}\n"
                 "  - {id: 2, type: block, position: [0.50, 0.0, 0.0], yaw: 0.3}\n")
    s = load_structure(str(f))   # the base's box: x 0 .. 0.5 + 0.02 (cos 0.3 + sin 0.3), y about -0.026..0.026
    back_x = 0.5 + 0.02 * (math.cos(0.3) + math.sin(0.3))
    pose = (1.0, 2.0, -math.pi / 2)
    p = place_tile(s, 2, pose, reach_m=0.25)
    assert p.face == "back"      # 2.5 cm from the back face, 50 cm from the front
    assert p.floor_xyz == pytest.approx((1.0, 1.5, 0.0))     # (0.5, 0) turned by -90 degrees, moved to (1, 2)
    # the back face's middle (back_x, 0) is (1.0, 2 - back_x) on the floor; its inward normal, -x, is +y
    # there: the robot stands 1.1 m before it, on the -y side, looking +y
    assert p.approach == pytest.approx((1.0, 2.0 - back_x - 1.1, math.pi / 2))
    assert (p.target.behind_m, p.target.along_m) == pytest.approx((back_x - 0.5, 0.0))
    # the robot faces the structure's -x: the tile's yaw 0.3 less pi, modulo a half turn
    assert p.gripper_yaw_rad == pytest.approx(0.3)
    assert place_tile(s, 1, pose).face == "front"


def test_half_turn() -> None:
    assert half_turn(math.pi) == pytest.approx(0.0)
    assert half_turn(-math.pi / 2) == pytest.approx(math.pi / 2)
    assert half_turn(3 * math.pi / 4) == pytest.approx(-math.pi / 4)


def test_the_structure_on_the_floor_keeps_its_graphs() -> None:
    s = load_structure(str(TWO_BLOCKS))
    w = structure_on_floor(s, (1.9, 0.0, 0.0))
    assert w.tiles[1].position == pytest.approx((1.94, -0.02, 0.0)) and w.structure_graph is s.structure_graph


def test_the_testbed_is_placed_from_its_bases_front_edge_with_heights_from_the_floor() -> None:
    """The testbed holds its base (tiles 1 and 2, prebuilt on the floor): the laser sees the base's
    front edge, 8.5 cm in front of the structure's origin, and a tile at z = 0 lies on the floor, so
    the fingers (1 cm above a tile's bottom) go down to 1 cm; tile 4 (z 4 cm) to 5 cm."""
    s = load_structure("testbed")
    places = place_all(s, (1.5, 1.0, 0.0), base_top_z_m=0.05)
    assert {p.face for p in places.values()} == {"front"}
    # from the face's station, halfway along the span of its tiles' centres (-12.3 .. +21.3 cm)
    station = (-0.122777778 + 0.2125) / 2
    assert places[3].approach == pytest.approx((1.5 - 0.085 - 1.1, 1.0 + station, 0.0))
    assert places[3].face_middle_floor == pytest.approx((1.5 - 0.085, 1.0 + station))
    assert (places[3].target.behind_m, places[3].target.along_m, places[3].target.z_m) == pytest.approx(
        (0.085, 0.1275 - station, 0.01))
    assert places[4].target.z_m == pytest.approx(0.05)
    assert places[3].floor_xyz == pytest.approx((1.5, 1.1275, 0.0))


def test_the_arm_reaches_every_testbed_tile_from_the_alignment_it_is_given() -> None:
    """From the cache's 13 cm the default arm reaches 2 of the testbed's 12 goals; the placement
    alignment is the longest distance that reaches all with the robot up to 4 cm to a side of the
    station, and the two blocks keep the cache's."""
    from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT, PICKUP_DISTANCE_M, PickupSettings
    from m3lab.drivers.crustcrawler.config import default_config
    from m3lab.runtime.placement import place_alignment_m

    arm, approach = default_config(), PickupSettings().approach_m
    testbed = load_structure("testbed")
    goals = [p.target for t, p in place_all(testbed, (1.5, 1.0, 0.0)).items() if t not in testbed.prebuilt]
    d = place_alignment_m(goals, arm, DEFAULT_LASER_MOUNT, approach, PICKUP_DISTANCE_M)
    assert d == pytest.approx(0.06)    # the bumper 1.5 cm before the face
    blocks = load_structure(str(TWO_BLOCKS))
    goals = [p.target for p in place_all(blocks, (1.9, 0.0, 0.0)).values()]
    assert place_alignment_m(goals, arm, DEFAULT_LASER_MOUNT, approach, PICKUP_DISTANCE_M) == PICKUP_DISTANCE_M


def test_from_the_station_the_testbed_is_in_reach_4_cm_to_either_side() -> None:
    """Row 39 of docs/demo.md: from the base's middle, aligned at 6 cm, tile 9 (21 cm to its left)
    was out of reach with the robot 1 cm to the right, while tiles 7 and 10 at the other end had 11 cm
    to spare. From the station every tile is in reach 4 cm to either side (5.4 cm right, 6.7 cm left)."""
    from m3lab.behaviours.pickup import DEFAULT_LASER_MOUNT, PickupSettings
    from m3lab.drivers.crustcrawler.config import default_config
    from m3lab.runtime.placement import _reaches, base_faces

    arm, up = default_config(), PickupSettings().approach_m
    testbed = load_structure("testbed")
    places = place_all(testbed, (1.5, 1.0, 0.0))
    mine = [t for t in places if t not in testbed.prebuilt]

    def in_reach(side: float, from_middle: bool = False) -> bool:
        shift = 0.0
        if from_middle:    # the targets measured from the base's middle, not the station
            shift = places[3].face_middle_floor[1] - 1.0
        return all(_reaches(arm, DEFAULT_LASER_MOUNT, replace(places[t].target, along_m=places[t].target.along_m + shift),
                            0.06, side, dz) for t in mine for dz in (0.0, up))

    assert all(in_reach(side) for side in (-0.04, -0.02, 0.0, 0.02, 0.04))
    assert in_reach(0.0, from_middle=True) and not in_reach(-0.01, from_middle=True)
    assert base_faces(testbed)["front"].middle == pytest.approx((-0.085, 0.0))   # the geometry keeps the middle


def test_each_robot_fetches_from_the_cache_of_the_type_nearest_its_home() -> None:
    from m3lab.labconfig import load_lab_config
    from m3lab.runtime.placement import cache_for

    lab = load_lab_config(Path(__file__).parents[2] / "examples" / "demo-lab.yaml")
    for robot, side in (("m3-1", 1), ("m3-2", -1)):
        home = lab.park_poses[robot][:2]
        for tile_type in ("square", "long_rectangle", "trapezoid", "octagon", "triangle"):
            cache = cache_for(lab.caches, tile_type, home)
            assert cache.tile_type == tile_type and cache.id.startswith(robot)
            assert (cache.pose[1] - 1.0) * side > 0.6      # on its own side of the structure (y 1.0)
    assert cache_for(lab.caches, "square", None).id == "m3-1-square"


def test_a_robot_backs_away_from_the_face_toward_its_own_side() -> None:
    from m3lab.runtime.placement import leave_pose

    approach = (0.315, 1.0, 0.0)                                   # facing +x: the face's tangent is +y
    assert leave_pose(approach, (0.3, 2.3)) == pytest.approx((0.315, 1.7, 0.0))
    assert leave_pose(approach, (0.3, -0.3)) == pytest.approx((0.315, 0.3, 0.0))
    assert leave_pose(approach, None) == approach
    from m3lab.runtime.placement import leave_path
    assert leave_path(approach, (0.3, -0.3)) == (approach, pytest.approx((0.315, 0.3, 0.0)))   # out, then sideways
    assert leave_path(approach, None) == (approach,)


def test_the_face_middle_seen_from_the_cameras_pose_replaces_the_seen_stretchs_middle() -> None:
    """The laser saw the stretch of tiles 2, 1 and 3 (its middle 4.25 cm left of the base's); the
    robot's pose puts the base's middle 1 cm right of the laser: that is the face's lateral now."""
    from m3lab.behaviours.lrf_face import Face
    from m3lab.behaviours.runner import face_middle_seen

    seen = Face(distance_m=0.06, yaw_rad=0.0, lateral_m=0.0425, width_m=0.255, points=40, rms_m=0.001)
    robot = (1.5 - 0.085 - 0.06 - 0.12, 1.01, 0.0)              # base_link 18 cm before the face, 1 cm left
    face = face_middle_seen(seen, robot, (1.415, 1.0), (0.12, 0.0, 0.0))
    assert face.lateral_m == pytest.approx(-0.01)
    assert (face.distance_m, face.yaw_rad, face.width_m) == (seen.distance_m, seen.yaw_rad, seen.width_m)
    turned = face_middle_seen(seen, (robot[0], robot[1], 0.1), (1.415, 1.0), (0.12, 0.0, 0.0))
    assert turned.lateral_m == pytest.approx(-math.sin(0.1) * (1.415 - robot[0]) + math.cos(0.1) * -0.01 - 0.0, abs=1e-9)
