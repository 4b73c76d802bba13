"""The scanning robot holds a face's zone only on the legs of its patrol that pass the face's corridor."""

from __future__ import annotations

import math
import threading
from types import SimpleNamespace

import pytest

from m3lab.behaviours.patrol import PatrolPlan
from m3lab.runtime.patrol_zones import PATROL_CLEARANCE_M, face_corridors, faces_for_leg, segment_distance
from m3lab.runtime.placement import place_all, structure_on_floor
from m3lab.structure.loader import load_structure

DEMO_STRUCTURE_POSE = (1.5, 1.0, 0.0)     # examples/demo-lab.yaml
DEMO_SCANNER_HOME = (3.0, 1.0)
DEMO_ASSEMBLY_HOMES = [(0.3, 2.3), (0.3, -0.3)]   # m3-1's and m3-2's park poses


def _demo_patrol() -> tuple[dict, list]:
    structure = load_structure("testbed")
    corridors = face_corridors(place_all(structure, DEMO_STRUCTURE_POSE).values(), DEMO_ASSEMBLY_HOMES)
    centre = structure_on_floor(structure, DEMO_STRUCTURE_POSE).centroid()
    first = math.atan2(DEMO_SCANNER_HOME[1] - centre[1], DEMO_SCANNER_HOME[0] - centre[0])
    return corridors, PatrolPlan(centre, 1.0, 6, first_angle_rad=first, keep_out_m=0.5).viewpoints()


def test_the_testbed_is_placed_from_its_front_face_alone() -> None:
    corridors, _ = _demo_patrol()
    assert list(corridors) == ["face-front"]
    (approach, middle), (_, leave_1), (_, leave_2) = corridors["face-front"]   # in, and out to each side
    # the face's station: 4.5 cm left of the base's middle (y 1.0), halfway along its tiles' span
    assert approach == pytest.approx((0.31, 1.045), abs=0.01) and middle == pytest.approx((1.41, 1.045), abs=0.01)
    assert leave_1 == pytest.approx((0.31, 1.745), abs=0.01) and leave_2 == pytest.approx((0.31, 0.345), abs=0.01)


def test_the_demo_patrol_holds_the_front_face_on_the_two_legs_in_front_of_it() -> None:
    """Of the six legs around the testbed, only those to and from the viewpoint in front of the
    face pass its corridor: the face is free for two thirds of the patrol."""
    corridors, points = _demo_patrol()
    legs = [(points[k - 1], points[k]) for k in range(len(points))]   # leg k ends at viewpoint k (0: from 5)
    needs = [faces_for_leg(a[:2], b[:2], corridors) for a, b in legs]
    assert needs == [(), (), (), ("face-front",), ("face-front",), ()]
    front = points[3]
    assert math.hypot(front[0] - 0.31, front[1] - 1.045) < PATROL_CLEARANCE_M   # the viewpoint stands in it


def test_a_robot_backing_straight_to_its_leave_pose_would_have_swept_past_a_waiting_scanner() -> None:
    """A demo's m3-2 backed from the face diagonally to its leave pose and passed the scanning
    robot, waiting at viewpoint 4 for the face, 9.98 cm off: the way out now runs back along the
    corridor, then sideways (runtime.placement.leave_path), clear of every viewpoint outside it."""
    from m3lab.runtime.placement import leave_path

    corridors, points = _demo_patrol()
    path = leave_path((0.31, 1.0, 0.0), DEMO_ASSEMBLY_HOMES[1])
    assert [p[:2] for p in path] == [pytest.approx((0.31, 1.0)), pytest.approx((0.31, 0.3))]
    outside = [p for k, p in enumerate(points) if k not in (3,)]
    diagonal = ((1.23, 0.96), (0.31, 0.3))      # face to leave pose, as it was driven
    assert min(segment_distance(p[:2], p[:2], *diagonal) for p in outside) < PATROL_CLEARANCE_M
    for p in outside:
        assert all(segment_distance(p[:2], p[:2], a, b) >= PATROL_CLEARANCE_M for a, b in corridors["face-front"])


def test_segment_distance() -> None:
    assert segment_distance((0, -1), (0, 1), (-1, 0), (1, 0)) == 0.0                       # they cross
    assert segment_distance((0, 0), (1, 0), (0, 0.5), (1, 0.5)) == pytest.approx(0.5)      # side by side
    assert segment_distance((0, 0), (1, 0), (2, 1), (3, 1)) == pytest.approx(math.hypot(1, 1))  # end to end
    assert segment_distance((0, 0), (0, 0), (0, 2), (0, 2)) == pytest.approx(2.0)          # two points


class _Zones:
    """Zones as ZoneService offers them, with the order of takes and frees recorded."""

    def __init__(self) -> None:
        self.log: list[tuple[str, str]] = []

    def acquire(self, zone, cancelled, waiting) -> bool:  # type: ignore[no-untyped-def]
        self.log.append(("take", zone))
        return True

    def release(self, zone: str) -> None:
        self.log.append(("free", zone))


def test_a_patrol_frees_a_face_once_past_it_and_says_when_it_held_faces() -> None:
    from m3lab.runtime.robot import _PatrolFaces

    corridors, points = _demo_patrol()
    clock = iter(range(100))
    robot = SimpleNamespace(zones=_Zones(), waiting_for="", robot=SimpleNamespace(id="scanner"), events=[],
                            _changed=threading.Event(), _t=lambda: float(next(clock)))
    robot.event = robot.events.append
    faces = _PatrolFaces(robot, corridors)
    here = (DEMO_SCANNER_HOME[0], DEMO_SCANNER_HOME[1], math.pi)
    for point in points:
        faces.before_leg(here, point)
        here = point
    faces.release_all()
    assert robot.zones.log == [("take", "face-front"), ("free", "face-front")]
    took = [e for e in robot.events if e["kind"] == "zone"]
    assert len(took) == 1 and took[0]["zone"] == "face-front"
    times = faces.times()
    assert times["faces_asked"] < times["faces_freed"]
    # held from the leg to viewpoint 3 to the leg to viewpoint 5, which frees it before it is driven
    assert not faces.zones.held


def test_a_patrol_that_passes_no_face_says_no_times() -> None:
    from m3lab.runtime.robot import _PatrolFaces

    faces = _PatrolFaces(SimpleNamespace(), {})
    faces.before_leg((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    faces.release_all()
    assert faces.times() == {}
