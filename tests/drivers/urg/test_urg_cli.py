"""`m3lab urg info|scan`: against the simulator, and replaying the transcripts in tests/data/."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from m3lab.cli.main import main
from m3lab.drivers.urg_lrf import Urg, scip
from m3lab.mocks.fake_urg import URG_04LX_PP, URG_04LX_VV, FakeUrg, load_scene
from m3lab.mocks.pty_device import PtyDevice
from m3lab.mocks.transcript import read_transcript

DATA = Path(__file__).resolve().parents[2] / "data"
INFO_KEYS = ["vendor", "product", "firmware", "protocol", "serial", "dmin_mm", "dmax_mm", "ares", "amin", "amax", "afrt", "scan_rpm"]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def sim() -> Iterator[str]:
    with PtyDevice(FakeUrg()) as device:
        yield device.path


def recorded_replies(name: str) -> list[scip.Reply]:
    rx = b"".join(c.data for c in read_transcript(DATA / name) if c.dir == "rx")
    return [scip.parse_reply(lines) for lines in scip.ReplyFramer().feed(rx)]


def test_info_json_has_the_vv_and_pp_values(capsys: pytest.CaptureFixture[str], sim: str) -> None:
    code, out, _ = run(capsys, "urg", "info", "--port", sim, "--json")
    assert code == 0
    info = json.loads(out)
    assert list(info) == INFO_KEYS
    assert info["vendor"] == URG_04LX_VV["VEND"] and info["serial"] == URG_04LX_VV["SERI"]
    for key in ("dmin", "dmax", "ares", "amin", "amax", "afrt"):
        assert info[f"{key}_mm" if key in ("dmin", "dmax") else key] == int(URG_04LX_PP[key.upper()])
    assert info["scan_rpm"] == int(URG_04LX_PP["SCAN"])


def test_scan_json_keeps_error_codes(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    scene_file = tmp_path / "wall.yaml"
    scene_file.write_text("sensor: {x: 0, y: 0, yaw: 0}\nsegments:\n  - [1.0, -1.0, 1.0, 1.0]\n")
    scene = load_scene(scene_file)
    with PtyDevice(FakeUrg(scene)) as device:
        code, out, _ = run(capsys, "urg", "scan", "--port", device.path, "--json")
    assert code == 0
    scan = json.loads(out)
    assert isinstance(scan["timestamp_ms"], int)
    ranges, angles = np.array(scan["ranges_mm"]), np.array(scan["angles_rad"])
    assert ranges.size == angles.size == 682
    assert np.allclose(angles, (np.arange(44, 726) - 384) * 2 * math.pi / 1024)
    facing = np.abs(angles) < math.pi / 4 - 0.01  # the wall 1 m ahead spans ±45°
    assert np.allclose(ranges[facing], np.round(1000 / np.cos(angles[facing])), atol=1)
    assert set(ranges[np.abs(angles) > math.pi / 4 + 0.01].tolist()) == {1}  # no echo: code 1 stays


def test_scan_table_for_a_person(capsys: pytest.CaptureFixture[str], sim: str) -> None:
    code, out, err = run(capsys, "urg", "scan", "--port", sim)
    assert code == 0
    assert out.splitlines()[0].split() == ["step", "angle_deg", "range_mm"]
    assert len(out.splitlines()) == 2 + 682
    assert "682 steps" in err


def test_dead_port_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run(capsys, "urg", "info", "--port", str(tmp_path / "ttyUSB9"))
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "cannot open port" in err


def test_wrong_device_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    class Chatter:
        """Not a URG: answers every line with a line of its own."""

        def feed(self, data: bytes, now: float) -> bytes:
            return b"ERR?\r\n" * data.count(b"\n")

        def tick(self, now: float) -> bytes:
            return b""

    with PtyDevice(Chatter()) as device:
        code, out, err = run(capsys, "urg", "info", "--port", device.path)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "no SCIP reply" in err


def test_replayed_info(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "urg", "info", "--port", f"replay://{DATA / 'urg_info.jsonl'}", "--json")
    assert code == 0
    pp = scip.parse_info(next(r for r in recorded_replies("urg_info.jsonl") if r.command == "PP"))
    info = json.loads(out)
    assert info["amin"] == int(pp["AMIN"]) and info["afrt"] == int(pp["AFRT"]) and info["dmax_mm"] == int(pp["DMAX"])


def test_replayed_scip11_boot(capsys: pytest.CaptureFixture[str]) -> None:
    replies = recorded_replies("urg_scip11_boot_info.jsonl")
    assert (replies[0].command, replies[0].status) == ("SCIP2.0", "0")  # switched from SCIP 1.1
    code, out, _ = run(capsys, "urg", "info", "--port", f"replay://{DATA / 'urg_scip11_boot_info.jsonl'}", "--json")
    assert code == 0 and json.loads(out)["protocol"] == "SCIP 2.0"


def test_replayed_scan_matches_the_recorded_bytes(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(DATA.parent.parent)  # a relative replay path, from the repository root
    code, out, _ = run(capsys, "urg", "scan", "--port", "replay://tests/data/urg_gd_scan.jsonl", "--json")
    assert code == 0
    gd = next(r for r in recorded_replies("urg_gd_scan.jsonl") if r.command == "GD")
    scan = json.loads(out)
    assert scan["ranges_mm"] == scip.decode_data_lines_pure(gd.lines[1:], 3)
    assert scan["timestamp_ms"] == scip.decode_value(gd.lines[0][:-1])


def test_replayed_checksum_error_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "urg", "scan", "--port", f"replay://{DATA / 'urg_gd_scan_bad_checksum.jsonl'}", "--json")
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "bad sum on data line 5" in err


def test_replay_of_a_different_session_is_a_mismatch(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "urg", "scan", "--port", f"replay://{DATA / 'urg_info.jsonl'}")
    assert code == 2 and "expected" in err and "got b'BM\\n'" in err


def test_replayed_stream_gives_the_simulated_scene() -> None:
    with Urg(f"replay://{DATA / 'urg_md_stream_3_scans.jsonl'}") as urg:
        scans = list(urg.stream(scans=3))
    truth = FakeUrg().readings(scip.parse_scan_request("MD", "0044072501003"))
    assert len(scans) == 3
    for scan in scans:
        assert np.array_equal(scan.ranges_mm, truth)
    assert np.all(np.diff([s.timestamp_ms for s in scans]) == 100)


def test_help_for_every_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    for sub in ("info", "scan"):
        assert main(["urg", sub, "--help"]) == 0
        assert "--port" in capsys.readouterr().out


@pytest.mark.slow  # the subprocess imports every CLI command: about 10 s on a loaded machine
def test_fake_urg_program_prints_its_pty_and_serves_the_cli(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """`m3lab fake urg` is a real program: start it, read the pty path it prints, talk to it."""
    import subprocess
    import sys

    scene = tmp_path / "scene.yaml"
    scene.write_text("segments:\n  - [0.8, -2.0, 0.8, 2.0]\n")
    proc = subprocess.Popen([sys.executable, "-m", "m3lab.cli.main", "fake", "urg", "--scene", str(scene), "--boot-scip11"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/")
        code, out, _ = run(capsys, "urg", "scan", "--port", path, "--json")
        assert code == 0
        scan = json.loads(out)
        ahead = int(np.argmin(np.abs(np.array(scan["angles_rad"]))))
        assert abs(scan["ranges_mm"][ahead] - 800) <= 3  # the wall of the scene file, 0.8 m ahead
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert proc.returncode == 0
