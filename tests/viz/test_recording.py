"""The MCAP recording: everything the live view carries plus every message and transition,
read back with the `mcap` reader, counted per channel and decoded by its schema."""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

import pytest

from m3lab.errors import ConfigError
from m3lab.viz.foxglove_sink import FoxgloveOutputs
from tests.viz.conftest import lab_events

from mcap.reader import make_reader


def record(path, structure, events) -> None:
    with FoxgloveOutputs(structure, record=path) as out:
        for e in events:
            out.emit(e)


def read_counts(path) -> tuple[dict[str, int], dict[str, str]]:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    counts = {c.topic: summary.statistics.channel_message_counts.get(i, 0) for i, c in summary.channels.items()}
    schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values() if c.schema_id}
    return counts, schemas


def test_every_event_is_recorded_on_its_channel(tmp_path, sim_events):
    structure, events, _ = sim_events
    extra = lab_events()
    path = tmp_path / "run.mcap"
    record(path, structure, [*events, *extra])
    counts, schemas = read_counts(path)
    kinds = Counter(type(e).__name__ for e in [*events, *extra])
    assert counts["/messages"] == kinds["RunMessage"] > 100
    assert counts["/tiles"] == kinds["TileChange"]
    assert counts["/allocation"] == kinds["Allocation"] == 2 + 5  # the preplan's two robots, five awards
    assert counts["/robots/1/pose/true"] == counts["/robots/1/pose/estimated"] == 20
    assert counts["/robots/1/scan"] == counts["/robots/2/scan"] == 20
    assert counts["/robots/1/behaviour"] == counts["/robots/2/behaviour"] == 2 * 8
    assert sum(counts[f"/robots/{r}/state"] for r in ("1", "2")) == kinds["RobotState"]
    assert counts["/cameras/overhead-1/image"] == counts["/cameras/kinect/image"] == 1
    assert counts["/tf"] == 2 * 20 + 1  # each true pose, and the structure placed in the world once
    assert schemas["/tiles"] == "foxglove.SceneUpdate"
    assert schemas["/robots/1/pose/true"] == "foxglove.PoseInFrame"
    assert schemas["/tf"] == "foxglove.FrameTransform"
    assert schemas["/robots/2/scan"] == "foxglove.LaserScan"
    assert schemas["/cameras/kinect/image"] == "foxglove.RawImage"


def test_the_recording_decodes_by_its_own_schemas(tmp_path, sim_events):
    from mcap_protobuf.decoder import DecoderFactory

    structure, events, _ = sim_events
    path = tmp_path / "run.mcap"
    record(path, structure, [*events, *lab_events()])
    seen: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        topics = ["/tiles", "/robots/2/pose/true", "/cameras/kinect/image"]
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=topics):
            seen.setdefault(channel.topic, []).append((message.log_time, decoded))
    last_scene = seen["/tiles"][-1][1]
    states = {e.id: e.texts[0].text.split()[1] for e in last_scene.entities}
    assert set(states) == {f"tile/{t}" for t in structure.tiles}
    assert set(states.values()) == {"standing"}  # the run ends with every tile in place
    t, pose = seen["/robots/2/pose/true"][3]
    assert t == 1_500_000_000 and pose.frame_id == "world"
    kinect = seen["/cameras/kinect/image"][0][1]
    assert (kinect.width, kinect.height, kinect.encoding) == (64, 48, "32FC1")
    with open(path, "rb") as f:
        lines = [json.loads(m.data) for _, ch, m in make_reader(f).iter_messages(topics=["/messages"])]
    assert {line["kind"] for line in lines} == {"message", "placement"}
    assert sum(1 for line in lines if line["kind"] == "placement" and line.get("left_no_tile")) == 5


def test_an_existing_recording_is_refused_without_overwrite(tmp_path, sim_events):
    structure, events, _ = sim_events
    path = tmp_path / "run.mcap"
    path.write_bytes(b"keep me")
    with pytest.raises(ConfigError, match="exists"):
        FoxgloveOutputs(structure, record=path)
    assert path.read_bytes() == b"keep me"
    record_again = FoxgloveOutputs(structure, record=path, overwrite=True)
    record_again.emit(events.events[0])
    record_again.close()
    assert read_counts(path)[0] == {"/tf": 1, "/tiles": 1}


def test_a_tile_the_structure_lacks_is_refused_by_name(tmp_path, sim_events):
    from m3lab.viz.events import TileChange

    structure, _, _ = sim_events
    with FoxgloveOutputs(structure, record=tmp_path / "r.mcap") as out, pytest.raises(ConfigError, match="tile 99"):
        out.emit(TileChange(1.0, 99, "standing"))


KILLED_WRITER = """
import sys, time
from m3lab.viz.events import RobotState
from m3lab.viz.foxglove_sink import FoxgloveOutputs
out = FoxgloveOutputs(None, record=sys.argv[1])
i = 0
while True:
    out.emit(RobotState(i * 0.01, "1", "idle", i))
    i += 1
    if i % 50 == 0:
        print(i, flush=True)
    time.sleep(0.002)
"""


def test_a_recording_killed_mid_run_keeps_what_was_flushed(tmp_path):
    """SIGKILL, no close: the file has no summary and a torn last chunk, yet every message
    emitted more than FLUSH_S before the kill reads back."""
    import os
    import signal
    import subprocess
    import time

    from m3lab.viz.foxglove_sink import FLUSH_S
    from m3lab.viz.recording import count_messages

    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[2]),
                                                        os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path)], stdout=subprocess.PIPE, text=True,
                            env=env)
    emitted = []
    t0 = time.monotonic()
    for line in proc.stdout:
        emitted.append((time.monotonic(), int(line)))
        if time.monotonic() - t0 > 3 * FLUSH_S + 1.5:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = time.monotonic()
    got = count_messages(path)
    assert not got.complete
    safe = max(n for t, n in emitted if t < killed_at - 2 * FLUSH_S)
    assert got.counts["/robots/1/state"] >= safe > 0


def test_a_closed_recording_reads_complete(tmp_path, sim_events):
    from m3lab.viz.recording import count_messages

    structure, events, _ = sim_events
    path = tmp_path / "run.mcap"
    record(path, structure, events)
    got = count_messages(path)
    assert got.complete and got.counts == read_counts(path)[0]
