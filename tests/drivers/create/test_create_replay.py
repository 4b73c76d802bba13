"""The Create driver on `replay://` transcripts recorded from the simulator (tests/data/create*_sensors*.jsonl).

`create1_sensors.jsonl` and `create2_sensors.jsonl` are `m3lab create sensors --json` sessions
recorded with `record://` against `m3lab fake create`; `create1_sensors_bad_checksum.jsonl` is
the first with the checksum byte of every stream frame flipped. Replaying them checks that the
driver writes the same bytes as when it was recorded (a ReplayMismatch otherwise) and reports
exactly the frame on the wire.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from m3lab.cli.main import main
from m3lab.drivers.create_oi import codec
from m3lab.drivers.create_oi.codec import FrameLayout
from m3lab.drivers.create_oi.models import model_spec

DATA = Path(__file__).resolve().parents[2] / "data"


def _first_frame(transcript: Path, model: str) -> dict[str, int]:
    """The first stream frame the host read in the transcript, decoded without the driver."""
    spec = model_spec(model)
    rx = bytearray()
    streaming = False
    for line in transcript.read_text().splitlines():
        entry = json.loads(line)
        data = bytes.fromhex(entry["data"])
        if entry["dir"] == "tx" and data[:1] == bytes([codec.Opcode.STREAM]):
            streaming = True
        elif entry["dir"] == "rx" and streaming:
            rx += data
    layout = FrameLayout(spec, [spec.full_group])
    return dict(layout.decode(rx[: layout.length]))


@pytest.mark.parametrize("model", ["create1", "create2"])
def test_replayed_sensors_session_reports_the_recorded_frame(model: str, capsys: pytest.CaptureFixture[str]) -> None:
    transcript = DATA / f"{model}_sensors.jsonl"
    assert main(["create", "sensors", "--model", model, "--port", f"replay://{transcript}", "--json"]) == 0
    values = json.loads(capsys.readouterr().out)
    assert values.pop("oi_mode_name") == "passive"
    assert values == _first_frame(transcript, model)


def test_replayed_bad_checksums_are_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    transcript = DATA / "create1_sensors_bad_checksum.jsonl"
    assert main(["create", "sensors", "--port", f"replay://{transcript}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "checksum error" in err[0]


def test_a_different_command_against_the_transcript_is_a_replay_mismatch(capsys: pytest.CaptureFixture[str]) -> None:
    transcript = DATA / "create1_sensors.jsonl"
    argv = ["create", "drive", "--port", f"replay://{transcript}", "--velocity", "100", "--radius", "straight",
            "--duration", "0.1"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "differs" in err and "Traceback" not in err


# these tests move simulated devices: motion is allowed for them (and their subprocesses)
pytestmark = pytest.mark.usefixtures("allow_motion")
