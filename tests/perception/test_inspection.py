"""Section 3.4's inspection on frames rendered by the virtual Kinect with its noise model.

The pipeline gets only what a robot has: the depth frame, a pose guess off by centimetres and
degrees, and the structure believed built. The truth (the pose rendered from, the tiles really
there) is used only to check the answers.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from m3lab.cli.main import main
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.errors import ConfigError
from m3lab.perception.inspection import (
    ClassifySettings,
    TileState,
    VirtualStructure,
    classify,
    inspect_view,
    merge_states,
    sensing_vector,
)
from m3lab.perception.inspection.pipeline import InspectionError, pose_error
from m3lab.perception.inspection.views import KinectMount, load_views
from m3lab.perception.kinect_render import KinectNoise, KinectScene, render_frame
from m3lab.structure.loader import load_structure

CAL = KinectCalibration()
MOUNT = KinectMount()


@pytest.fixture(scope="module")
def testbed():
    return load_structure("testbed")


def real_scene(structure, missing=(), moved=None, extra_boxes=()):
    """The structure as it really stands: some tiles missing, one perhaps moved by (dx, dy)."""
    scene = KinectScene()
    scene.add_floor()
    for t, tile in structure.tiles.items():
        if t in missing:
            continue
        kind = structure.tile_types[tile.type]
        x, y, z = tile.position
        if moved and moved[0] == t:
            x, y = x + moved[1], y + moved[2]
        scene.add_prism(kind.footprint, kind.height, (x, y, z), tile.yaw, t)
    for box in extra_boxes:
        scene.add_box(*box)
    return scene


def view(scene, base_pose, rng=0):
    T = MOUNT.T_world_camera(base_pose)
    r = render_frame(scene, T, CAL.intrinsics("depth"), KinectNoise(), rng=rng)
    return CAL.depth_model.raw_to_metres(r.raw), T, r.tile_ids


def facing(angle, radius=0.8, centre=(0.0, 0.05)):
    x, y = centre[0] + radius * math.cos(angle), centre[1] + radius * math.sin(angle)
    return (x, y, math.atan2(centre[1] - y, centre[0] - x))


def off(pose, dx, dy, dyaw_deg):
    return (pose[0] + dx, pose[1] + dy, pose[2] + math.radians(dyaw_deg))


# ---- the rules of section 3.4.3 ------------------------------------------------------------

@pytest.mark.parametrize("p, v, state", [
    (0, 500, TileState.MISSING),        # seen by K_v, no physical support
    (99, 500, TileState.MISSING),       # support under 100 points is 0
    (400, 500, TileState.PRESENT),      # r = 0.8 > 0.7
    (350, 500, TileState.MISSING),      # r = 0.7 is not above t_r
    (500, 700, TileState.PRESENT),      # r = 0.714
    (900, 500, TileState.MISSING),      # r = min(v/p, p/v) = 0.56: far more support than expected
    (300, 99, TileState.OCCLUDED),      # K_v sees under 100 points: occluded, whatever is seen
    (0, 0, TileState.OCCLUDED),
])
def test_classification_rules(p, v, state) -> None:
    assert classify(p, v) is state


def test_thresholds_are_settings() -> None:
    assert classify(350, 500, ClassifySettings(ratio_threshold=0.6)) is TileState.PRESENT
    assert classify(60, 80, ClassifySettings(min_support=50)) is TileState.PRESENT


def test_views_vote_with_their_virtual_support() -> None:
    views = [{1: (TileState.PRESENT, 2000), 2: (TileState.OCCLUDED, 0), 3: (TileState.MISSING, 300)},
             {1: (TileState.MISSING, 150), 2: (TileState.OCCLUDED, 0), 3: (TileState.MISSING, 900)},
             {1: (TileState.OCCLUDED, 0), 2: (TileState.OCCLUDED, 0), 3: (TileState.PRESENT, 1300)}]
    merged = merge_states(views)
    assert merged == {1: TileState.PRESENT, 2: TileState.OCCLUDED, 3: TileState.PRESENT}
    assert sensing_vector(merged) == {1: 1, 2: 0, 3: 1}
    assert merge_states([{4: (TileState.PRESENT, 500)}, {4: (TileState.MISSING, 500)}]) == {4: TileState.MISSING}


# ---- one view, end to end --------------------------------------------------------------------

def test_a_missing_tile_is_found_and_the_pose_recovered(testbed) -> None:
    depth, T_true, truth_ids = view(real_scene(testbed, missing={9}), facing(math.pi))
    guess = MOUNT.T_world_camera(off(facing(math.pi), 0.03, -0.02, 4.0))
    guess[2, 3] -= 0.05  # and the nominal mount 5 cm too low
    result = inspect_view(depth, guess, VirtualStructure(testbed), CAL)
    before = pose_error(guess, T_true)
    after = pose_error(result.T_icp, T_true)
    assert before[0] > 0.04 and math.degrees(before[1]) > 3.0
    assert after[0] < 0.002 and math.degrees(after[1]) < 0.1
    assert result.states[9] is TileState.MISSING
    seen = {t for t in testbed.tiles if np.count_nonzero(truth_ids == t) > 300}
    assert all(result.states[t] is TileState.PRESENT for t in seen)
    assert 9 not in seen


def test_a_tile_hidden_from_the_view_is_occluded_not_missing(testbed) -> None:
    # from the -y side, tile 9 (low, at the +y end) is behind tiles 11 and 6
    pose = facing(1.5 * math.pi)
    depth, T_true, _ = view(real_scene(testbed), pose, rng=3)
    virtual_only = VirtualStructure(testbed).cast(T_true, CAL.intrinsics("depth"))["tile_ids"]
    assert np.count_nonzero(virtual_only == 9) < 100
    result = inspect_view(depth, MOUNT.T_world_camera(off(pose, -0.02, 0.01, -3.0)), VirtualStructure(testbed), CAL)
    assert result.states[9] is TileState.OCCLUDED
    assert TileState.MISSING not in result.states.values()


def test_a_tile_placed_three_centimetres_off_counts_as_missing(testbed) -> None:
    pose = facing(math.pi)
    depth, _, _ = view(real_scene(testbed, moved=(13, 0.0, 0.03)), pose, rng=5)
    result = inspect_view(depth, MOUNT.T_world_camera(off(pose, 0.01, 0.01, 2.0)), VirtualStructure(testbed), CAL)
    assert result.states[13] is TileState.MISSING
    assert [t for t, s in result.states.items() if s is TileState.MISSING] == [13]


def test_only_the_tiles_believed_built_are_judged(testbed) -> None:
    """A tile placed but not yet reported is in the frame, not in S_a: the others still classify."""
    built = [t for t in testbed.tiles if t != 14]
    pose = facing(math.pi)
    depth, _, _ = view(real_scene(testbed), pose, rng=7)
    result = inspect_view(depth, MOUNT.T_world_camera(off(pose, 0.02, 0.0, 2.0)), VirtualStructure(testbed, built), CAL)
    assert 14 not in result.states
    assert TileState.MISSING not in {s for t, s in result.states.items() if t != 12}  # 14 stands on 12


def test_a_view_without_the_structure_says_so(testbed) -> None:
    pose = facing(math.pi)
    away = (pose[0], pose[1], pose[2] + math.pi)  # facing away from it
    depth, _, _ = view(real_scene(testbed), away)
    with pytest.raises(InspectionError, match="readings near the structure"):
        inspect_view(depth, MOUNT.T_world_camera(away), VirtualStructure(testbed), CAL)


def test_a_frame_without_a_floor_says_so(testbed) -> None:
    with pytest.raises(InspectionError, match="floor correction"):
        inspect_view(np.full((480, 640), np.nan), MOUNT.T_world_camera(facing(0.0)), VirtualStructure(testbed), CAL)


def test_unknown_built_tiles_are_refused(testbed) -> None:
    with pytest.raises(ConfigError, match=r"\[99\]"):
        VirtualStructure(testbed, [1, 99])
    with pytest.raises(ConfigError, match="nothing to inspect"):
        VirtualStructure(testbed, [])


# ---- the command, on a simulated patrol ------------------------------------------------------

def test_simulate_then_inspect_finds_exactly_the_missing_tiles(tmp_path, capsys) -> None:
    out = tmp_path / "views"
    assert main(["inspect", "simulate", "--structure", "testbed", "--out", str(out), "--missing", "9,13",
                 "--views", "4", "--seed", "2"]) == 0
    capsys.readouterr()
    png = tmp_path / "inspection.png"
    assert main(["inspect", "views", str(out), "--structure", "testbed", "--plot", str(png), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["missing"] == [9, 13]
    assert result["sensing_vector"]["9"] == -1 and result["sensing_vector"]["1"] == 1
    assert len(result["views"]) == 4 and all(v["icp_fitness"] > 0.9 for v in result["views"])
    assert png.stat().st_size > 10_000
    # the views never overwrite, and a second simulation into them is refused
    assert main(["inspect", "simulate", "--structure", "testbed", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err


def test_bad_view_directories_are_named(tmp_path, capsys) -> None:
    assert main(["inspect", "views", str(tmp_path), "--structure", "testbed"]) == 2
    err = capsys.readouterr().err
    assert "views.json" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    (tmp_path / "views.json").write_text("{not json")
    with pytest.raises(ConfigError, match="views.json line 1: views.json is not JSON"):
        load_views(tmp_path)
    (tmp_path / "views.json").write_text(json.dumps({"captured": [{"index": 0, "believed_pose": [0, 0], "depth": "d.npy"}]}))
    with pytest.raises(ConfigError, match=r"captured\[0\]\.believed_pose"):
        load_views(tmp_path)
    (tmp_path / "views.json").write_text(json.dumps({"captured": [{"index": 0, "believed_pose": [0, 0, 0], "depth": "d.npy"}]}))
    with pytest.raises(ConfigError, match="cannot read depth file"):
        load_views(tmp_path)
    assert main(["inspect", "views", str(tmp_path), "--structure", "testbed", "--kinect-mount", "1,2"]) == 2
    assert "X,Y,Z,PITCH_DEG" in capsys.readouterr().err
    for bad, named in ((["--position-error-m", "-1"], "--position-error-m"), (["--yaw-error-deg", "nan"], "--yaw-error-deg"),
                       (["--radius-m", "-1"], "--radius-m")):
        out = tmp_path / f"sim{named}"
        assert main(["inspect", "simulate", "--structure", "testbed", "--out", str(out), *bad]) == 2
        err = capsys.readouterr().err
        assert named in err and "Traceback" not in err and not out.exists()


def test_mount_places_the_kinect_on_the_base() -> None:
    T = KinectMount(0.1, 0.05, 0.5, 30.0).T_world_camera((1.0, 2.0, math.pi / 2))
    assert np.allclose(T[:3, 3], (1.0 - 0.05, 2.0 + 0.1, 0.5))
    assert np.allclose(T[:3, 2], (0.0, math.cos(math.radians(30)), -math.sin(math.radians(30))))  # optical z: ahead and down
    tilted = KinectMount(0.1, 0.05, 0.5, 30.0).T_world_camera((1.0, 2.0, math.pi / 2), tilt_deg=10.0)
    assert np.isclose(math.degrees(math.asin(-tilted[2, 2])), 20.0)


def test_a_view_that_does_not_line_up_classifies_nothing(testbed) -> None:
    pose = facing(math.pi)
    depth, _, _ = view(real_scene(testbed, missing={9}), pose, rng=11)
    result = inspect_view(depth, MOUNT.T_world_camera(off(pose, 0.0, 0.0, 35.0)), VirtualStructure(testbed), CAL)
    assert not result.aligned and result.alignment < 0.8
    assert set(result.states.values()) == {TileState.OCCLUDED}
    good = inspect_view(depth, MOUNT.T_world_camera(off(pose, 0.0, 0.0, 8.0)), VirtualStructure(testbed), CAL)
    assert good.aligned and good.alignment > 0.95 and good.states[9] is TileState.MISSING
