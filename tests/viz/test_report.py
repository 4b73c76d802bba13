"""The HTML report: its tables hold what the paper's section 6 tables hold, and a real browser
(Debian's chromium-headless-shell, driven by playwright) shows it without a console error."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from m3lab.errors import ConfigError
from m3lab.viz.events import EventLog
from m3lab.viz.report import render_report, write_report
from m3lab.viz.tables import allocation_updates, initial_allocation, manipulation_times
from tests.viz.conftest import lab_events

#: the paper's Table 2, as its rows read: robot 1's tiles and robot 2's, in build order
TABLE_2 = {"1": [("Long Rectangle", 3), ("Trapezoid", 6), ("Octagon", 4), ("Square", 9), ("Long Rectangle", 11),
                 ("Triangle", 13)],
           "2": [("Trapezoid", 7), ("Octagon", 5), ("Square", 10), ("Square", 8), ("Long Rectangle", 12),
                 ("Triangle", 14)]}
BROWSER = shutil.which("chromium-headless-shell") or "/usr/bin/chromium-headless-shell"


def test_the_initial_allocation_is_table_2(sim_events):
    structure, events, _ = sim_events
    alloc = initial_allocation(events, structure)
    # the planner swaps 8 and 10 of robot 2 against the printed table (both squares, both on 5)
    assert alloc["1"] == TABLE_2["1"]
    assert sorted(alloc["2"]) == sorted(TABLE_2["2"])


def test_the_update_names_each_removed_tile_on_the_row_of_its_placer(sim_events):
    structure, events, _ = sim_events
    rows = allocation_updates(events, structure)
    removed = {(r.robot, r.tile) for r in rows if r.removed}
    assert removed == {("2", 7), ("1", 4), ("2", 5), ("1", 13), ("2", 8)}  # the five --remove tiles
    for robot, tile in removed:  # each placed again after it went, by whoever won it
        gone = next(r.t for r in rows if r.removed and r.tile == tile)
        assert any(not r.removed and r.tile == tile and r.t >= gone for r in rows)
    assert [r.t for r in rows] == sorted(r.t for r in rows)


def test_manipulation_times_come_from_the_behaviour_transitions():
    kind, times = manipulation_times(EventLog(lab_events()))
    assert kind == "phases"
    # robot 1's steps take 1, 2, ... 7 s: travel = to_cache + backing_out + to_structure = 1 + 4 + 5
    r1 = times["1"]
    assert (r1["pick"].median_s, r1["place"].median_s, r1["pick"].n) == (3.0, 7.0, 2)
    assert r1["travel"].n == 6 and r1["align"].n == 4
    assert r1["travel"].min_s == 1.0 and r1["travel"].max_s == 5.0


def test_without_transitions_each_placement_is_timed(sim_events):
    structure, events, summary = sim_events
    kind, times = manipulation_times(events)
    assert kind == "placement"
    assert times["1"]["placement"].n + times["2"]["placement"].n == 12 + 5  # every tile, and the five again


def test_the_report_is_one_file_with_nothing_fetched(tmp_path, sim_events):
    structure, events, summary = sim_events
    page = render_report(EventLog([*events, *lab_events()]), title="t <&>", structure=structure, summary=summary)
    assert not re.search(r"""(src|href)=["'](?!data:|#)""", page), "the report must not load anything"
    assert "t &lt;&amp;&gt;" in page
    assert page.count("<svg") >= 2 and page.count("data:image/png;base64,") == 3


def test_write_report_keeps_an_existing_file_without_overwrite(tmp_path, sim_events):
    structure, events, summary = sim_events
    out = tmp_path / "report.html"
    out.write_text("mine")
    with pytest.raises(ConfigError, match="--report .*exists"):
        write_report(out, events, title="x", structure=structure)
    assert out.read_text() == "mine"


def artifacts_dir(default: Path) -> Path:
    """Where a test keeps what it shows: $M3LAB_ARTIFACTS if set (CI collects it), else beside
    its output in pytest's temporary directory (kept for the last three runs)."""
    where = os.environ.get("M3LAB_ARTIFACTS")
    if not where:
        return default
    Path(where).mkdir(parents=True, exist_ok=True)
    return Path(where)


@pytest.fixture(scope="module")
def browser():
    if not Path(BROWSER).exists():
        pytest.skip(f"{BROWSER} is absent: `make test` installs Debian's chromium-headless-shell "
                    "(apt-get install -y chromium-headless-shell, as root)")
    playwright = pytest.importorskip("playwright.sync_api", reason="pip install playwright (the test extra)")
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=BROWSER)
        yield b
        b.close()


def test_the_report_shows_in_a_browser_without_a_console_error(tmp_path_factory, sim_events, browser):
    structure, events, summary = sim_events
    out = tmp_path_factory.mktemp("report") / "report.html"
    write_report(out, EventLog([*events, *lab_events()]), title="testbed, Table 3 run", structure=structure,
                 summary=summary)
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(out.as_uri())
    for selector in ("#timeline svg", "#floor svg", "table#allocation", "table#allocation-update",
                     "table#manipulation", "table#criteria", "#frames img"):
        assert page.locator(selector).first.is_visible(), selector
    assert page.locator("table#allocation tbody tr").count() == 6
    assert page.locator("table#allocation-update tr.removed").count() == 5
    assert page.locator("#frames img").evaluate_all("imgs => imgs.every(i => i.complete && i.naturalWidth > 0)")
    shot = artifacts_dir(out.parent) / "report.png"
    page.screenshot(path=str(shot), full_page=True)
    page.close()
    assert shot.stat().st_size > 10_000
    assert errors == []


def test_a_run_with_no_events_still_reports_what_it_lacks():
    page = render_report(EventLog(), title="nothing happened")
    for said in ("No allocation in this run's events", "No placements in this run's events",
                 "No camera frames in this run's events", "no robot poses in this run"):
        assert said in page


def test_a_long_run_shows_the_inspections_views_and_each_fixed_cameras_last_picture():
    import numpy as np

    from m3lab.viz.events import EventLog, Image
    from m3lab.viz.report import MAX_IMAGES, _frames

    log = EventLog()
    for k in range(100):
        log.emit(Image(float(k), "north" if k % 2 else "south", np.zeros((4, 4), np.uint8)))
        if k % 5 == 0:
            log.emit(Image(k + 0.5, "kinect", np.zeros((4, 4), np.uint16), "scanner"))
    shown = _frames(log)
    assert len(shown) == MAX_IMAGES and [f.t for f in shown] == sorted(f.t for f in shown)
    assert {f.t for f in shown if f.robot is None} == {98.0, 99.0}          # each fixed camera's last
    assert sum(f.camera == "kinect" for f in shown) == MAX_IMAGES - 2 and shown[0].t == 0.5
