"""`m3lab sim|replay|team --record/--report` (and team's --live-view): thin commands over m3lab.viz,
outputs checked before the run by the one overwrite policy, bad input in one line."""

from __future__ import annotations

import json
import sys

import pytest

from m3lab.cli.main import main
from m3lab.viz.events import EventLog
from m3lab.viz.from_runlog import RunLogEvents, feed_run_log, replan
from m3lab.viz.tables import allocation_updates
from tests.viz.conftest import SIM_ARGV


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


def counts(path) -> dict[str, int]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    return {c.topic: s.statistics.channel_message_counts.get(i, 0) for i, c in s.channels.items()}


def test_sim_writes_the_recording_and_the_report(tmp_path, capsys):
    mcap, html = tmp_path / "run.mcap", tmp_path / "report.html"
    assert main([*SIM_ARGV, "--record", str(mcap), "--report", str(html), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["recording"], out["report"]) == (str(mcap), str(html))
    c = counts(mcap)
    assert c["/messages"] > 100 and c["/tiles"] > 12 and c["/robots/1/state"] > 0
    assert "Removed tile 13" in html.read_text()


def test_an_existing_output_is_refused_before_the_run(tmp_path, capsys):
    html = tmp_path / "report.html"
    html.write_text("mine")
    mcap = tmp_path / "run.mcap"
    assert main([*SIM_ARGV, "--record", str(mcap), "--report", str(html)]) == 2
    assert one_line(capsys) == f"m3lab sim: error: --report {html}: the file exists (use --overwrite to replace it)"
    assert html.read_text() == "mine" and not mcap.exists()
    assert main([*SIM_ARGV, "--report", str(html), "--overwrite"]) == 0
    assert "Removed tile" in html.read_text()


@pytest.mark.parametrize("flag, name", [("--record", "run.json"), ("--report", "report.png")])
def test_a_wrong_suffix_is_one_line(tmp_path, capsys, flag, name):
    assert main([*SIM_ARGV, flag, str(tmp_path / name)]) == 2
    assert "name it FILE" in one_line(capsys)


def test_without_the_viz_extra_the_recording_names_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "foxglove", None)
    assert main([*SIM_ARGV, "--record", str(tmp_path / "run.mcap")]) == 2
    assert one_line(capsys) == "m3lab sim: error: foxglove is not installed: pip install 'm3lab[viz]'"


def test_replay_reports_the_same_table_3_as_the_run(tmp_path, capsys, sim_events):
    from m3lab.sim.runlog import read_run_log

    structure, sim, _ = sim_events
    log = tmp_path / "run.jsonl"
    assert main([*SIM_ARGV, "--log", str(log)]) == 0
    capsys.readouterr()
    html = tmp_path / "replayed.html"
    assert main(["replay", str(log), "--report", str(html), "--record", str(tmp_path / "r.mcap"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["report"] == str(html)
    replayed = EventLog()
    run_log = read_run_log(log)
    feed_run_log(RunLogEvents(replayed, run_log.ids, structure), run_log, replan(run_log, structure))
    assert allocation_updates(replayed, structure) == allocation_updates(sim, structure)


def test_team_records_and_serves_its_run(tmp_path, capsys):
    """A client connected while the team builds sees the tiles and the robots' states live."""
    import asyncio
    import socket
    import struct
    import threading

    import websockets

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    mcap, html = tmp_path / "team.mcap", tmp_path / "team.html"
    codes: list[int] = []
    team = threading.Thread(target=lambda: codes.append(main(
        ["team", "--structure", "cube:2", "--robots", "2", "--speedup", "20", "--record", str(mcap),
         "--report", str(html), "--live-view", str(port), "--json"])))

    async def watch() -> dict[str, int]:
        for _ in range(100):  # the server comes up once the team's setup is done
            try:
                ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])
                break
            except OSError:
                await asyncio.sleep(0.1)
        seen: dict[int, str] = {}
        live: dict[str, int] = {}
        async with ws:
            while team.is_alive():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.5)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    break
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        new = [c for c in msg["channels"] if c["topic"] in ("/tiles", "/robots/1/state")]
                        for c in new:
                            seen[len(seen) + 1] = c["topic"]
                            await ws.send(json.dumps({"op": "subscribe",
                                                      "subscriptions": [{"id": len(seen), "channelId": c["id"]}]}))
                else:
                    _, sub = struct.unpack_from("<BI", frame)
                    live[seen[sub]] = live.get(seen[sub], 0) + 1
        return live

    team.start()
    live = asyncio.run(watch())
    team.join(120)
    assert codes == [0]
    captured = capsys.readouterr()
    assert f"live view on ws://127.0.0.1:{port}" in captured.err
    assert json.loads(captured.out)["recording"] == str(mcap)
    assert live.get("/tiles", 0) > 0 and live.get("/robots/1/state", 0) > 0, live
    c = counts(mcap)
    assert c["/allocation"] == 2 and c["/tiles"] >= 2 * 8 and c["/messages"] > 8
    assert "table" in html.read_text()


def test_team_with_its_live_view_port_taken_leaves_no_log(tmp_path, capsys):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        log = tmp_path / "team.jsonl"
        assert main(["team", "--structure", "cube:2", "--robots", "2", "--live-view", str(port),
                     "--log", str(log)]) == 2
        assert f"--live-view {port}: cannot listen" in one_line(capsys)
        assert not log.exists()
