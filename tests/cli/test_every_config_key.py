"""Every key of every config kind: a wrong value or an unknown key beside it is refused naming it.

Each kind has one good example; the test walks it, puts a mapping where each value is (wrong for
every leaf), and adds an unknown key to each mapping, and loads the file with the kind's own
loader: a ConfigError naming the key, never a traceback.
"""

from __future__ import annotations

import copy
import json
import math

import pytest
import yaml

from m3lab.calibration.extrinsics import load_survey
from m3lab.calibration.floor import FloorCalibration
from m3lab.drivers.crustcrawler.config import config_to_dict, default_config, load_config
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.drivers.overhead_cams.calibration_file import load_calibration
from m3lab.errors import ConfigError
from m3lab.labconfig import load_lab_config
from m3lab.perception.inspection.views import load_views
from m3lab.structure.loader import load_structure_file

EYE4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
c, s = math.cos(0.5), math.sin(0.5)
EXAMPLES = {
    "structure": (load_structure_file, "yaml", {
        "name": "two", "notes": "n",
        "tile_types": {"plank": {"footprint": [[-0.085, -0.02], [0.085, -0.02], [0.085, 0.02], [-0.085, 0.02]],
                                 "height": 0.02}},
        "tiles": [{"id": 1, "type": "square", "position": [0.0, 0.0, 0.0], "yaw": 0.0},
                  {"id": 2, "type": "plank", "position": [0.0, 0.0, 0.04], "yaw": 1.5708, "build_time": 6.0}],
        "constraints": [[1, 2]], "prebuilt": [], "exterior": [1, 2]}),
    "lab": (load_lab_config, "yaml", {
        "cameras": [{"name": "n", "device": 0, "calibration": "c.yaml", "focus": 0.0, "exposure": 150.0}],
        "robots": [{"id": "m3-1", "tag_id": 0, "tag_size": 0.1, "tag_height": 0.4, "T_base_tag": EYE4}],
        "floor": {"structure_pose": [1.0, 0.5, 0.0]}, "time_dilation": 2.0}),
    "camera_calibration": (load_calibration, "yaml", {
        "image_size": [1280, 720], "camera_matrix": [[1000.0, 0.0, 640.0], [0.0, 1000.0, 360.0], [0.0, 0.0, 1.0]],
        "dist_coeffs": [0.0, 0.0, 0.0, 0.0, 0.0], "T_world_camera": EYE4}),
    "survey": (load_survey, "yaml", [{"id": 0, "x": 0.0, "y": 0.0, "yaw": 0.0, "z": 0.0, "size": 0.1},
                                     {"id": 1, "x": 1.0, "y": 0.0, "yaw": 0.0, "size": 0.1}]),
    "arm": (load_config, "yaml", config_to_dict(default_config())),
    "kinect": (KinectCalibration.load, "yaml", KinectCalibration().to_dict()),
    "kinect_floor": (FloorCalibration.load, "yaml",
                     FloorCalibration((0.0, -c, -s), 0.6, 0.0, 1000, 0.002, 3, "test").to_dict()),
    "views": (lambda p: load_views(p.parent), "json",
              {"source": "test", "captured": [{"index": 0, "believed_pose": [0.0, 0.0, 0.0], "depth": "d.npy",
                                               "depth_format": "11bit", "tilt_deg": 0.0}]}),
}


def _paths(data, here=()):
    """Every (path, is_mapping) in data."""
    if isinstance(data, dict):
        yield here, True
        for k, v in data.items():
            yield from _paths(v, (*here, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _paths(v, (*here, i))
    else:
        yield here, False


def _cases():
    for kind, (_, _, example) in EXAMPLES.items():
        for path, is_mapping in _paths(example):
            if is_mapping:
                if kind != "views" or path:  # views.json's top level is the patrol's result: kept
                    yield kind, path, "unknown"
            elif kind != "views" or path[-1] != "source":  # a patrol result's own keys are kept
                yield kind, path, "wrong"


CASES = list(_cases())


def _set(data, path, value):
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


@pytest.mark.parametrize("kind, path, change", CASES, ids=[f"{k}:{'.'.join(map(str, p))}:{c}" for k, p, c in CASES])
def test_every_key_is_checked(tmp_path, kind, path, change):
    load, fmt, example = EXAMPLES[kind]
    data = copy.deepcopy(example)
    if change == "unknown":
        node = data
        for key in path:
            node = node[key]
        node["zzz_unknown"] = 1
        named = "zzz_unknown"
    else:
        _set(data, path, {"not": "this"})
        named = str(path[-1])
    file = tmp_path / ("views.json" if kind == "views" else f"{kind}.{fmt}")
    file.write_text(json.dumps(data) if fmt == "json" else yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        load(file)
    message = str(err.value)
    assert str(file) in message and named in message and "\n" not in message, message


def test_the_examples_are_good(tmp_path):
    for kind, (load, fmt, example) in EXAMPLES.items():
        if kind == "views":
            continue  # its depth file is not there: checked past the schema
        file = tmp_path / f"{kind}.{fmt}"
        file.write_text(yaml.safe_dump(example))
        load(file)
