"""`m3lab sim --log` then `m3lab replay`: a run log holds the whole run and runs again identically."""

from __future__ import annotations

import json
import subprocess
import sys

from m3lab.cli.main import main


def _log(tmp_path, *extra: str):
    path = tmp_path / "run.jsonl"
    assert main(["sim", "--structure", "cube:4", "--robots", "4", "--seed", "3", "--loss", "0.1",
                 "--log", str(path), "--json", *extra]) == 0
    return path


def test_replay_summarizes_the_log_and_verifies_it_by_running_it_again(tmp_path, capsys):
    path = _log(tmp_path)
    result = json.loads(capsys.readouterr().out)
    assert main(["replay", str(path), "--verify", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["verify"] == {"checked": "ran again", "ok": True, "identical": True, "difference": None}
    assert report["placements"] == 64
    assert report["makespan_s"] == result["makespan"]
    assert sum(r["placements"] for r in report["robots"]) == 64
    assert [r["placements"] for r in report["robots"]] == list(result["nodes_built"].values())
    assert report["log"]["loss"] == 0.1 and report["log"]["method"] == "m3lab"
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    moved = {p["tile"] for p in lines if p["kind"] == "placement" and p["robot"] != p["planned_owner"]}
    # a tile built away from its planned owner changed owner (some change back, so <=)
    assert 0 < len(moved) <= result["nodes_traded"]


def test_the_paper_method_log_replays_with_its_own_settings(tmp_path, capsys):
    path = _log(tmp_path, "--method", "paper")
    capsys.readouterr()
    assert main(["replay", str(path), "--verify"]) == 0
    out = capsys.readouterr().out
    assert "method paper" in out and "identical" in out


def test_a_changed_line_is_found_and_named(tmp_path, capsys):
    path = _log(tmp_path)
    lines = path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if json.loads(line)["kind"] == "placement")
    entry = json.loads(lines[k])
    entry["end"] += 1.0
    lines[k] = json.dumps(entry)
    path.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert main(["replay", str(path), "--verify", "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["verify"]["identical"] is False
    assert report["verify"]["difference"].startswith("placement ") and "differs" in report["verify"]["difference"]


def test_plot_writes_a_png_and_never_overwrites(tmp_path, capsys):
    path = _log(tmp_path)
    png = tmp_path / "timeline.png"
    assert main(["replay", str(path), "--plot", str(png)]) == 0
    assert png.read_bytes().startswith(b"\x89PNG")
    assert main(["replay", str(path), "--plot", str(png)]) == 2
    assert "exists" in capsys.readouterr().err


def test_a_corrupt_log_is_one_line_naming_the_line_and_exit_2(tmp_path):
    path = tmp_path / "bad.jsonl"
    path.write_text('{"kind": "run", "log_version": 1, "settings": {}}\n{not json\n')
    proc = subprocess.run([sys.executable, "-m", "m3lab.cli.main", "replay", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "line 1: settings: structure: missing key" in proc.stderr
    path.write_text(_log(tmp_path).read_text().splitlines()[0] + '\n{not json\n')
    proc = subprocess.run([sys.executable, "-m", "m3lab.cli.main", "replay", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "line 2" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    old = tmp_path / "old.jsonl"
    old.write_text('{"t": 0.1, "src": 0, "dst": 1, "type": 1, "seq": 1, "data": [3]}\n')
    proc = subprocess.run([sys.executable, "-m", "m3lab.cli.main", "replay", str(old)], capture_output=True, text=True)
    assert proc.returncode == 2 and "starts with its settings" in proc.stderr


def test_a_simulator_log_passes_the_placement_checks(tmp_path):
    from m3lab.sim.runlog import check_placements, read_run_log
    from m3lab.structure.cube import cube

    log = read_run_log(_log(tmp_path))
    assert check_placements(log, cube(4)) == []
    log.placements = [p for p in log.placements if p["tile"] != 1] + [dict(log.placements[-1])]
    problems = check_placements(log, cube(4))
    assert any("never placed: 1" in p for p in problems)
    assert any("more than once" in p for p in problems)
    assert any("before a support" in p and "17 before 1" in p for p in problems)  # 17 rests on 1


def test_a_team_log_over_zenoh_replays_and_its_placements_are_checked(tmp_path, capsys):
    path = tmp_path / "team.jsonl"
    assert main(["team", "--structure", "cube:3", "--robots", "3", "--seed", "2", "--speedup", "400",
                 "--log", str(path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert main(["replay", str(path), "--verify", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["log"]["runner"] == "team" and report["log"]["speedup"] == 400
    assert report["verify"] == {"checked": "placements", "ok": True, "problems": []}
    assert report["placements"] == result["placed"] == 27
    assert abs(report["makespan_s"] - result["makespan_wall_s"]) < 1e-9
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    times = [m["t"] for m in lines if m["kind"] == "message"]
    assert len(times) == report["deliveries"]  # written as they arrive, from the robots' threads
    assert {m["src"] for m in lines if m["kind"] == "message"} == {"1", "2", "3"}  # ids, as strings
    # a placement moved before its support's end is found and named, exit 1
    placements = [i for i, m in enumerate(lines) if m["kind"] == "placement"]
    top = next(i for i in placements if lines[i]["tile"] == 19)   # 19 rests on 10, which rests on 1
    lines[top]["start"] = 0.0
    path.write_text("".join(json.dumps(m) + "\n" for m in lines))
    assert main(["replay", str(path), "--verify"]) == 1
    assert "19 before 10" in capsys.readouterr().out


def test_a_log_cut_short_is_summarized_with_one_line_and_exit_1(tmp_path, capsys):
    path = _log(tmp_path)
    capsys.readouterr()
    text = path.read_text()
    cut = tmp_path / "cut.jsonl"
    cut.write_text(text[: len(text) // 2])  # a kill in the middle of a line
    assert main(["replay", str(cut), "--json"]) == 1
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert report["complete"] is False and report["placements"] > 0
    assert captured.err.count("\n") == 1 and "cut short at" in captured.err


def test_an_old_log_with_integer_robots_still_replays(tmp_path, capsys):
    path = _log(tmp_path)
    capsys.readouterr()
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    for line in lines:  # as m3lab wrote it before robot ids were strings: indices from 0
        for key in ("src", "dst", "robot", "planned_owner"):
            if isinstance(line.get(key), str):
                line[key] = {"broadcast_start": -1, "broadcast_end": -2}.get(line[key]) or int(line[key]) - 1
    old = tmp_path / "old.jsonl"
    old.write_text("".join(json.dumps(line) + "\n" for line in lines))
    assert main(["replay", str(old), "--verify", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["verify"]["identical"] is True


def test_a_log_is_never_overwritten_unless_asked(tmp_path, capsys):
    path = _log(tmp_path)
    before = path.read_text()
    assert main(["sim", "--structure", "cube:2", "--robots", "2", "--log", str(path)]) == 2
    assert "exists" in capsys.readouterr().err and path.read_text() == before
    assert main(["sim", "--structure", "cube:2", "--robots", "2", "--log", str(path), "--overwrite"]) == 0
    assert path.read_text() != before


def test_a_sim_killed_with_sigkill_leaves_a_valid_log_up_to_its_last_line(tmp_path):
    import signal
    import time

    path = tmp_path / "killed.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "m3lab.cli.main", "sim", "--structure", "cube:10", "--robots", "7",
                             "--loss", "0.2", "--log", str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and (
            not path.exists() or path.read_text().count("\n") < 200):
        time.sleep(0.02)  # written as it goes: lines appear while the run is on
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    text = path.read_text()
    complete = text.split("\n")[:-1]
    assert len(complete) >= 200
    assert all(json.loads(line)["kind"] in ("run", "message", "placement") for line in complete)
    replay = subprocess.run([sys.executable, "-m", "m3lab.cli.main", "replay", str(path)], capture_output=True, text=True)
    assert replay.returncode == 1 and "cut short at" in replay.stderr and "Traceback" not in replay.stderr
