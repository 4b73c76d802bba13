"""load_structure: specs, the YAML format, and errors that name the file, the tile and the key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from m3lab.errors import ConfigError, StructureError
from m3lab.structure.loader import load_structure

GOOD = {
    "name": "two",
    "tile_types": {"plank": {"footprint": [[-0.085, -0.02], [0.085, -0.02], [0.085, 0.02], [-0.085, 0.02]],
                             "height": 0.02}},
    "tiles": [
        {"id": 1, "type": "square", "position": [0.0, 0.0, 0.0], "yaw": 0.0},
        {"id": 2, "type": "plank", "position": [0.0, 0.0, 0.04], "yaw": 1.5708, "build_time": 6.0},
    ],
    "constraints": [[1, 2]],
}


def write(tmp_path: Path, data: object, name: str = "s.yaml") -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return str(path)


def with_tile(**changes: object) -> dict:
    data = yaml.safe_load(yaml.safe_dump(GOOD))
    data["tiles"][1].update(changes)
    return data


def test_issue_example_format_loads(tmp_path: Path) -> None:
    s = load_structure(write(tmp_path, GOOD))
    assert s.name == "two" and s.size == 2
    assert s.tiles[2].build_time == 6.0 and s.tiles[1].build_time is None
    assert s.tiles[2].yaw == pytest.approx(1.5708)
    assert list(s.supports.edges) == [(1, 2)]  # the plank rests on the square
    assert s.root_candidates == [2]
    assert set(s.tile_types) == {"square", "plank"}


def test_extra_constraints_join_g_c_but_not_the_supports(tmp_path: Path) -> None:
    data = yaml.safe_load(yaml.safe_dump(GOOD))
    data["tiles"][1]["position"] = [0.085 / 2 + 0.085, 0.0, 0.0]  # beside the square, on the floor
    data["tiles"][1]["yaw"] = 0.0
    data["constraints"] = [[2, 1]]
    s = load_structure(write(tmp_path, data))
    assert s.constraint_graph.has_edge(2, 1) and not s.supports.has_edge(2, 1)
    assert not s.route_graph.has_edge(1, 2) and s.route_graph.has_edge(2, 1)


def test_prebuilt_tiles_are_not_built_nor_roots(tmp_path: Path) -> None:
    data = yaml.safe_load(yaml.safe_dump(GOOD))
    data["prebuilt"] = [1]
    s = load_structure(write(tmp_path, data))
    assert s.prebuilt == frozenset({1}) and s.to_build() == [2]


@pytest.mark.parametrize("data, pattern", [
    (with_tile(type="octogon"), r"s\.yaml\.tiles\[1\] \(tile 2\)\.type: unknown tile type 'octogon'"),
    (with_tile(id=1), r"s\.yaml\.tiles\[1\] \(tile 1\)\.id: duplicate tile id 1"),
    (with_tile(position=[0.0, "x", 0.0]), r"s\.yaml line \d+: tiles\[1\]\.position\[1\]: expected a number, got a string"),
    (with_tile(position=[0.0, 0.0]), r"s\.yaml line \d+: tiles\[1\]\.position: expected a list of length 3, got 2"),
    (with_tile(yaw="north"), r"s\.yaml line \d+: tiles\[1\]\.yaw: expected a number, got a string"),
    (with_tile(build_time=-1), r"tiles\[1\]\.build_time: expected a number > 0"),
    (with_tile(colour="red"), r"s\.yaml line \d+: tiles\[1\]\.colour: unknown key"),
    ({**GOOD, "constraints": [[1, 7]]}, r"s\.yaml\.constraints\[0\]: unknown tile 7"),
    ({**GOOD, "constraints": [[1]]}, r"constraints\[0\]: expected a list of length 2, got 1"),
    ({**GOOD, "prebuilt": [9]}, r"s\.yaml\.prebuilt: unknown tile 9"),
    ({**GOOD, "tilez": []}, r"s\.yaml line \d+: tilez: unknown key"),
    ({"name": "x"}, r"s\.yaml line 1: tiles: missing key"),
    ({**GOOD, "tile_types": {"bent": {"footprint": [[0, 0], [1, 0], [0.2, 0.2], [0, 1]], "height": 1}}},
     r"tile_types\.bent\.footprint: the footprint is not convex"),
    ({**GOOD, "tile_types": {"square": {"footprint": [[0, 0], [1, 0], [0, 1]], "height": 1}}},
     r"tile_types\.square: 'square' is a built-in tile type"),
    ({**GOOD, "tile_types": {"flat": {"footprint": [[0, 0], [1, 0], [0, 1]], "height": 0}}},
     r"s\.yaml line \d+: tile_types\.flat\.height: expected a number > 0"),
])
def test_bad_files_name_file_tile_and_key(tmp_path: Path, data: dict, pattern: str) -> None:
    with pytest.raises(ConfigError, match=pattern):
        load_structure(write(tmp_path, data))


def test_invalid_yaml_names_the_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"s\.yaml: invalid YAML at line 3"):
        load_structure(write(tmp_path, "tiles:\n  - {id: 1, type: [\n"))


def test_overlapping_tiles_name_the_file_and_tiles(tmp_path: Path) -> None:
    data = with_tile(position=[0.01, 0.0, 0.0], type="square", yaw=0.0)
    with pytest.raises(StructureError, match=r"s\.yaml: tiles 1 and 2 overlap"):
        load_structure(write(tmp_path, data))


@pytest.mark.parametrize("spec, pattern", [
    ("cube:0", r"cube:0.*positive integer"),
    ("cube:x", r"cube:x.*positive integer"),
    ("cube:1000", r"cube:1000.*at most 100"),
    ("pyramid", r"unknown structure 'pyramid'"),
    ("no/such/file.yaml", r"unknown structure 'no/such/file.yaml'"),
])
def test_bad_specs(spec: str, pattern: str) -> None:
    with pytest.raises(ConfigError, match=pattern):
        load_structure(spec)


def test_cube_counts() -> None:
    for n in (1, 2, 3, 5):
        s = load_structure(f"cube:{n}")
        assert s.size == n ** 3
        assert len(s.root_candidates) == n * n
        assert all(s.tiles[r].position[2] == n - 1 for r in s.root_candidates)
        assert s.supports.number_of_edges() == n * n * (n - 1)


def test_cube_40_loads_fast_enough_for_planning() -> None:
    # `m3lab plan` on cube:40 must take < 60 s as a whole; the load is a small part of that
    code = ("import time; t = time.perf_counter(); from m3lab.structure.loader import load_structure; "
            "s = load_structure('cube:40'); print(s.size, len(s.root_candidates), time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[:2] == ["64000", "1600"]
    assert float(out[2]) < 15.0  # generous for a loaded CI machine; the bench reports the real figure


def test_exterior_override(tmp_path: Path) -> None:
    data = yaml.safe_load(yaml.safe_dump(GOOD))
    data["exterior"] = [1]  # only the square is reachable from outside: the plank is no root
    with pytest.raises(StructureError, match="no root candidates"):
        load_structure(write(tmp_path, data))
    s = load_structure(write(tmp_path, data), check=False)
    assert s.root_candidates == []


@pytest.mark.parametrize("data, pattern", [
    ({"tiles": {"id": 1}}, r"s\.yaml line 1: tiles: expected a list, got a mapping"),
    ({"tiles": []}, r"s\.yaml line 1: tiles: expected a list of length >= 1"),
    ({"tiles": [{"id": "one", "type": "square", "position": [0, 0, 0]}]}, r"tiles\[0\]\.id: expected a whole number, got a string"),
    ({"tiles": [{"id": 1, "position": [0, 0, 0]}]}, r"tiles\[0\]\.type: missing key"),
    ({"tiles": [{"id": 1, "type": "square", "position": [0, 0, float("nan")]}]}, r"tiles\[0\]\.position\[2\]: expected a finite number"),
    ([1, 2], r"s\.yaml line 1: \(top level\): expected a mapping, got a list"),
])
def test_malformed_tiles(tmp_path: Path, data: object, pattern: str) -> None:
    with pytest.raises(ConfigError, match=pattern):
        load_structure(write(tmp_path, data))


def test_cli_refuses_a_bad_structure_with_one_line_and_code_2(tmp_path: Path) -> None:
    path = write(tmp_path, with_tile(type="octogon"), name="bad.yaml")
    m3lab = Path(sys.executable).with_name("m3lab")
    proc = subprocess.run([str(m3lab), "plan", "--structure", path, "--robots", "2"], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.yaml.tiles[1] (tile 2).type: unknown tile type 'octogon'" in lines[0]
    assert "Traceback" not in proc.stderr
