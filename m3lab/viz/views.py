"""Everything a run shows, opened once: the live view, the recording and the report.

A runner (the simulator's command, `m3lab team`, a lab run, the demo) makes one `RunViews`
before its run starts (which checks every output path then, by the overwrite policy), hands
it every event (`emit`, or `runlog` as its run-log sink), and calls `finish` with the run's
summary at the end: the MCAP file is closed and the report written.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from pathlib import Path

from m3lab.cli.paths import prepare_output
from m3lab.ids import RobotIds
from m3lab.structure.model import Structure
from m3lab.viz.events import Event, EventLog, Pose2D
from m3lab.viz.from_runlog import RunLogEvents


class RunViews:
    """The views of one run. `record` (an .mcap path), `report` (an .html path) and `live_port`
    (a TCP port, 0 for any free one) are each optional."""

    def __init__(self, structure: Structure, ids: RobotIds, *, record: str | Path | None = None,
                 report: str | Path | None = None, live_port: int | None = None, overwrite: bool = False,
                 title: str = "", structure_pose: Pose2D = Pose2D(0.0, 0.0, 0.0),
                 tiles_from_log: bool = True) -> None:
        """`tiles_from_log` False: the tiles' states come from a simulated lab's truth
        (m3lab.viz.from_world.WorldEvents on this RunViews), not from the run log."""
        self.structure = structure
        self.ids = ids
        self.title = title or f"{structure.name}, {len(ids.assembly)} robots"
        self.overwrite = overwrite
        self.structure_pose = structure_pose
        self.report_path = None if report is None else prepare_output(report, overwrite=overwrite, flag="--report")
        self.events = EventLog()
        self._lock = threading.Lock()  # a team's robots emit from their own threads
        self.foxglove = None
        if record is not None or live_port is not None:
            from m3lab.viz.foxglove_sink import FoxgloveOutputs

            self.foxglove = FoxgloveOutputs(structure, record=record, live_port=live_port, overwrite=overwrite,
                                            structure_pose=structure_pose)
        self.runlog = RunLogEvents(self, ids, structure, tiles_from_log)

    @property
    def recording_path(self) -> Path | None:
        return None if self.foxglove is None else self.foxglove.path

    @property
    def live_port(self) -> int | None:
        return None if self.foxglove is None else self.foxglove.live_port

    def emit(self, event: Event) -> None:
        with self._lock:
            self.events.emit(event)
            if self.foxglove is not None:
                self.foxglove.emit(event)

    def finish(self, summary: Mapping | None = None) -> dict[str, str]:
        """Close the recording and write the report; what was written, by name ("recording",
        "report"), as paths."""
        written = {}
        self.close()
        if self.recording_path is not None:
            written["recording"] = str(self.recording_path)
        if self.report_path is not None:
            from m3lab.viz.report import write_report

            write_report(self.report_path, self.events, overwrite=True, title=self.title, structure=self.structure,
                         summary=summary, robots=[*self.ids.assembly, self.ids.scanner],
                         structure_pose=self.structure_pose)
            written["report"] = str(self.report_path)
        return written

    def close(self) -> None:
        """Stop the live view and finish the recording (kept: what was recorded is not lost)."""
        if self.foxglove is not None:
            self.foxglove.close()

    def __enter__(self) -> RunViews:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
