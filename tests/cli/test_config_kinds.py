"""The schema layer: every config kind declared once, its docs page current, no number unbounded."""

from __future__ import annotations

import typing

import msgspec
import pytest

from m3lab.calibration.extrinsics import load_survey
from m3lab.errors import ConfigError
from m3lab.labconfig import load_lab_config
from m3lab.schema import docs
from m3lab.schema.kinds import KINDS


def test_the_docs_pages_are_generated_from_the_declarations():
    assert docs.main(["--check"]) == 0, "run: python -m m3lab.schema.docs"


def _floats(t, seen, where):
    """Every field typed as a bare float (no bounds: NaN and inf would pass)."""
    info = msgspec.inspect.type_info(t)
    out = []

    def walk(i, path):
        if isinstance(i, msgspec.inspect.FloatType):
            if i.ge is None and i.gt is None:
                out.append(path)
        elif isinstance(i, msgspec.inspect.StructType):
            if i.cls in seen:
                return
            seen.add(i.cls)
            for f in i.fields:
                walk(f.type, f"{i.cls.__name__}.{f.name}")
        elif isinstance(i, msgspec.inspect.UnionType):
            for t2 in i.types:
                walk(t2, path)
        elif hasattr(i, "item_type"):
            walk(i.item_type, path)
        elif hasattr(i, "item_types"):
            for t2 in i.item_types:
                walk(t2, path)
        elif isinstance(i, msgspec.inspect.DictType):
            walk(i.value_type, path)

    walk(info, where)
    return out


@pytest.mark.parametrize("kind", list(KINDS))
def test_no_schema_has_an_unbounded_float(kind):
    for t in KINDS[kind][2]:
        assert _floats(t, set(), kind) == []


LAB = """cameras: [{name: n, device: 0, calibration: c.yaml}]
robots:
  - {id: m3-1, tag_id: 0, tag_size: 0.1, tag_height: 0.4, T_base_tag: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]%s}
floor: {}
"""


@pytest.mark.parametrize("extra, message", [
    (", tagid: 3", r"lab.yaml line 3: robots\[0\].tagid: unknown key"),
    (", create: /dev/ttyUSB0", r"lab.yaml line 3: robots\[0\].create: unknown key"),
])
def test_the_lab_file_refuses_unknown_keys_in_a_robot(tmp_path, extra, message):
    path = tmp_path / "lab.yaml"
    path.write_text(LAB % extra)
    assert load_lab_config(path).robots[0].id == "m3-1" if not extra else True
    with pytest.raises(ConfigError, match=message):
        load_lab_config(path)


def test_a_survey_with_every_tag_at_one_point_is_refused(tmp_path):
    path = tmp_path / "survey.yaml"
    path.write_text("".join(f"- {{id: {i}, x: 1.0, y: 2.0, yaw: 0, size: 0.1}}\n" for i in range(4)))
    with pytest.raises(ConfigError, match="every surveyed tag is at one point"):
        load_survey(path)


def test_a_structure_too_big_for_the_memory_is_refused_up_front_with_the_estimate(monkeypatch):
    from m3lab.structure import budget
    from m3lab.structure.loader import load_structure

    monkeypatch.setattr(budget, "available_bytes", lambda: 1_000_000_000)  # 1 GB available
    with pytest.raises(ConfigError, match=r"cube:100.*1,000,000 tiles need about 10.0 GB .* 1.0 GB available"):
        load_structure("cube:100")
    budget.check_fits(27_000, "cube:30")  # 0.27 GB fits
