"""`m3lab run`, `m3lab stop`, `m3lab estop`: the operator's side of a run on a lab.

A run: plan (m3lab.planning) the structure for the lab's assembly robots; wait until every robot
of the lab file holds its liveliness token (`m3lab robot` runs), naming the missing ones; hand
each its Assign and wait until it says "assigned"; send Start; then follow the robots' Status
(each one's state) and Event records (the run log's lines, written as they come) until every
robot is done, parked, estopped or failed. A completed run ends with Appendix A's quantities
(m3lab.runtime.summary) as the log's last line; a stopped one leaves the log without it, and
`--resume` goes on from it: what stands is read from the log (placements that stood, less the
tiles the scanning robot announced missing after them), the rest is planned anew, and the lines
of the resumed part are appended to the same log on the same clock.

Commands are resent, sealed anew, every RESEND_S until each robot confirms by its Status: a
robot that subscribes late, or a put that Zenoh drops, costs a second, never the run.
"""

from __future__ import annotations

import logging
import queue
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

from m3lab.errors import ConfigError, M3labError
from m3lab.labconfig import LabConfig
from m3lab.runtime.control import (ESTOP_SENDER, OPERATOR_SENDER, Assign, ControlKeys, Estop, Event, Start, Status,
                                   Stop, plan_to_json)
from m3lab.runtime.network import lab_key
from m3lab.runtime.tracker import FINAL, RunTracker, standing_tiles

log = logging.getLogger(__name__)

RESEND_S = 1.0          # a command not yet confirmed is sent again this often
LOST_AFTER_S = 10.0     # a robot whose liveliness token is gone this long has left the run
SETTLE_S = 1.0          # after the last robot ends, its last records still arrive for this long at least
STATS_WAIT_S = 3.0      # ... and for up to this long while a robot's counters (a stats Event) are missing


class RunFailed(M3labError):
    """The run could not go on (robots missing, not confirming): exit 1, naming who and why."""

    exit_code = 1


@dataclass
class RunRequest:
    lab: LabConfig
    structure: str | None = None      # None: the lab file's
    method: str = "m3lab"
    split: bool | None = None
    built_batch: int | None = None
    no_trading: bool = False
    log_path: str | None = None
    overwrite: bool = False
    timeout_s: float = 60.0           # waiting for robots, and for each confirmation
    resume: bool = False
    show: Callable[[str], None] = field(default=lambda line: None)
    #: the live view, recording and report (m3lab.viz.views.RunViews), made once the plan is known:
    #: views(structure, ids, plan) -> RunViews or None; fed the plan, every log line, the summary
    views: Callable | None = None
    #: a simulated lab's truth file (`m3lab fake lab --truth`): its true poses shown beside the estimated
    truth_file: Path | None = None


@dataclass
class RunOutcome:
    completed: bool
    result: dict
    run_id: str
    tracker: RunTracker


def lab_robots(lab: LabConfig) -> tuple[str, ...]:
    """The lab's robots in the internal order: the assembly robots as listed, then the scanning robot."""
    ids = lab.robot_ids()
    return ids.assembly + ((ids.scanner,) if any(r.role == "scanning" for r in lab.robots) else ())


def structure_spec(req: RunRequest) -> str:
    if req.structure:
        return req.structure
    if req.lab.structure is None:
        raise ConfigError(f"{req.lab.path}: no structure: give --structure or a `structure:` section")
    return req.lab.structure.file


def structure_text(spec: str) -> str:
    """The structure file's text for the robots (a built-in's file; '' for a generated `cube:N`)."""
    from m3lab.structure.loader import BUILTIN_DIR, BUILTIN_NAMES

    path = BUILTIN_DIR / f"{spec}.yaml" if spec in BUILTIN_NAMES else Path(spec)
    return path.read_text(encoding="utf-8") if path.is_file() else ""


def with_standing(structure, standing: Iterable[int]):  # type: ignore[no-untyped-def]
    """The structure with the tiles that stand already counted as placed beforehand."""
    built = frozenset(standing) | structure.prebuilt
    return replace(structure, prebuilt=built, root_candidates=[t for t in structure.root_candidates if t not in built])


def run_on_lab(req: RunRequest) -> RunOutcome:
    from m3lab.coordinator.auth import new_run_id
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.runtime.events import Rebase
    from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
    from m3lab.sim.runlog import RunLogWriter
    from m3lab.structure.loader import load_structure

    lab = req.lab
    key = lab_key(lab)
    ids = lab.robot_ids()
    robots = lab_robots(lab)
    run_id = new_run_id()
    writer, offset_s, standing = None, 0.0, set()
    if req.resume:
        writer, prior = _resumed(req)
        # the run goes on as it began: its structure and its method
        spec, s = prior.settings["structure"], prior.settings
        req = replace(req, method=s["method"], split=s.get("split"), built_batch=s.get("built_batch"),
                      no_trading=s.get("no_trading", False))
        standing, offset_s = standing_tiles(prior.placements, prior.messages), prior.last_time_s()
        prior_lines = (prior.placements, prior.messages)
    else:
        spec = structure_spec(req)
        prior_lines = ([], [])
    structure = load_structure(spec)
    ctx = PlanningContext.of(with_standing(structure, standing), expected_times(structure, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, len(ids.assembly)).plan
    if writer is None and req.log_path:
        settings = {"runner": "lab", "structure": str(Path(spec).resolve()) if Path(spec).is_file() else spec,
                    "robots": len(ids.assembly), "robot_ids": {"assembly": list(ids.assembly), "scanner": ids.scanner},
                    "method": req.method, "lab": str(lab.path.resolve()), "run_id": run_id,
                    "error_correction": ids.scanner in robots, "no_trading": req.no_trading,
                    "split": req.split, "built_batch": req.built_batch}
        writer = RunLogWriter(req.log_path, settings, overwrite=req.overwrite)
    assign = Assign(run_id=run_id, robots=list(robots), structure_name=spec,
                    structure=structure_text(spec), plan=plan_to_json(plan), method=req.method,
                    resume=req.resume, built=sorted(standing), split=req.split, built_batch=req.built_batch,
                    no_trading=req.no_trading)
    tracker = RunTracker(ids, robots, run_id, {t: ids.name(r) for t, r in plan.owner.items()},
                         standing_before=frozenset(standing))
    views = req.views(structure, ids, plan) if req.views is not None else None
    try:
        session, link = _open(lab, key, ids, OPERATOR_SENDER)
    except BaseException:
        if views is not None:
            views.close()
        raise
    tracker.views, tracker.writer = views, writer
    if views is not None:
        from m3lab.runtime.live import LiveFeed

        tracker.live = LiveFeed(views, lab, key, session, req.truth_file)
    try:
        wait_present(link, robots, req.timeout_s, req.show)
        req.show(f"run {run_id}: {len(ctx.to_build)} tiles of {structure.name} to build by {', '.join(robots)}")
        _until_confirmed(link, tracker, robots, assign, {"assigned"}, req.timeout_s, "its assignment")
        # each robot's clock starts when it accepts Start: the last Start sent to it before it said so
        t0 = time.monotonic()
        tracker.rebase = Rebase({r: offset_s for r in robots})
        if tracker.live is not None:
            tracker.live.start(lambda: offset_s + time.monotonic() - t0)

        def started(robot: str) -> None:
            tracker.rebase.offset_s[robot] = offset_s + time.monotonic() - t0
        _until_confirmed(link, tracker, robots, Start(run_id=run_id), {"running"} | FINAL, req.timeout_s, "the start",
                         started)
        _follow(link, tracker, len(structure.to_build()), req.show)
    except BaseException:
        if views is not None:
            views.close()
        if writer is not None:
            if not req.resume:
                writer.discard_if_unused()  # nothing happened: the same command again should not find it
            writer.close()
        raise
    finally:
        if tracker.live is not None:
            tracker.live.close()
        link.close()
        session.close()
    all_placements = sorted(prior_lines[0] + tracker.placements, key=lambda p: p["start"])
    all_messages = sorted(prior_lines[1] + tracker.messages, key=lambda m: m["t"])
    result = _result(structure, plan, ids, all_placements, all_messages, tracker)
    result.update(run_id=run_id, robot_states={r: tracker.state(r) for r in robots},
                  events_rejected=tracker.bad_events, records_rejected=link.rejected)
    completed = tracker.completed()
    if views is not None:
        result.update(views.finish(result))
    if writer is not None:
        if completed:
            writer.summary(result)
        writer.close()
    return RunOutcome(completed, result, run_id, tracker)


def _resumed(req: RunRequest):  # type: ignore[no-untyped-def]
    """The writer that appends to the log of the run to resume, and that log, checked to be this lab's."""
    from m3lab.sim.runlog import RunLogWriter

    if not req.log_path:
        raise ConfigError("--resume: give the --log of the run to go on with (what stands is read from it)")
    writer, prior = RunLogWriter.resume(req.log_path)
    where = f"--log {req.log_path}"
    problem = None
    if prior.settings.get("runner") != "lab" or prior.settings.get("lab") != str(req.lab.path.resolve()):
        problem = f"{where}: not a run of this lab ({req.lab.path})"
    elif req.structure and req.structure not in (prior.settings["structure"], Path(prior.settings["structure"]).name):
        problem = f"{where}: that run builds {prior.settings['structure']}, not --structure {req.structure}"
    if problem:
        writer.close()
        raise ConfigError(problem)
    return writer, prior


def _result(structure, plan, ids, placements, messages, tracker: RunTracker) -> dict:  # type: ignore[no-untyped-def]
    """Appendix A of the whole run (all its parts, when resumed), on the whole structure."""
    from m3lab.planning.context import PlanningContext
    from m3lab.runtime.events import LAB_CLOCK_TOLERANCE_S
    from m3lab.runtime.summary import appendix_a
    from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
    from m3lab.sim.runlog import RunLog, check_placements

    full = PlanningContext.of(structure, expected_times(structure, PAPER_DISTRIBUTION))
    problems = check_placements(RunLog({}, "", messages, placements), structure, LAB_CLOCK_TOLERANCE_S)
    return appendix_a(full, plan, ids, placements, messages, tracker.stats, problems)


def _open(lab: LabConfig, key: bytes, ids, sender: int, events: bool = True):  # type: ignore[no-untyped-def]
    from m3lab.runtime.link import ControlLink
    from m3lab.runtime.network import open_lab_session

    session = open_lab_session(lab.network)
    try:
        return session, ControlLink(session, ControlKeys(lab.network.prefix), key, ids, sender, events)
    except BaseException:
        session.close()
        raise


def wait_present(link, robots: tuple[str, ...], timeout_s: float, show: Callable[[str], None]) -> None:  # type: ignore[no-untyped-def]
    """Until every robot holds its liveliness token; RunFailed naming the missing after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    said: tuple[str, ...] | None = None
    while True:
        missing = tuple(r for r in robots if r not in link.present())
        if not missing:
            return
        if missing != said:
            show(f"waiting for {len(missing)} of {len(robots)} robots: {', '.join(missing)} "
                 "(start `m3lab robot --lab LAB --robot ID` on each)")
            said = missing
        if time.monotonic() > deadline:
            raise RunFailed(f"robots not present after {timeout_s:g} s: {', '.join(missing)} "
                            "(no liveliness token: is `m3lab robot` running there, on this lab's network?)")
        time.sleep(0.1)


def _drain(link, tracker: RunTracker, timeout_s: float = 0.1) -> bool:  # type: ignore[no-untyped-def]
    """Take what arrived, each log line written (and shown) at once; True when a robot's state changed."""
    changed = False
    try:
        record = link.inbox.get(timeout=timeout_s)
        while True:
            if isinstance(record, Status):
                changed |= tracker.on_status(record)
            elif isinstance(record, Event):
                line = tracker.on_event(record)
                if line is None and tracker.live is not None:
                    _to_live(tracker, record)
                if line is not None:
                    changed |= line["kind"] == "placement"
                    if tracker.writer is not None:
                        tracker.writer.line(line)
                    if tracker.views is not None:
                        tracker.views.runlog.line(line)
            record = link.inbox.get_nowait()
    except queue.Empty:
        return changed


#: the robots' Event records for the views alone (m3lab.runtime.live.LiveFeed.robot_event)
LIVE_KINDS = ("transition", "laser_scan", "kinect_view")


def _to_live(tracker: RunTracker, event) -> None:  # type: ignore[no-untyped-def]
    record = event.record
    if event.run_id != tracker.run_id or record.get("kind") not in LIVE_KINDS:
        return
    try:
        t = tracker.rebase(event.robot, float(record["t"]))
    except (KeyError, TypeError, ValueError):
        return
    tracker.live.robot_event(event.robot, record, t)  # type: ignore[attr-defined]


def _until_confirmed(link, tracker: RunTracker, robots: tuple[str, ...], command, states: set[str],  # type: ignore[no-untyped-def]
                     timeout_s: float, what: str, sent: Callable[[str], None] = lambda robot: None) -> None:
    """Send `command` to every robot not yet in `states`, again every RESEND_S (`sent(robot)`
    just before each send), until all are; RunFailed naming the others after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while True:
        waiting = [r for r in robots if not tracker.in_run(r, states)]
        if not waiting:
            return
        if time.monotonic() > deadline:
            raise RunFailed(f"robots did not confirm {what} within {timeout_s:g} s: "
                            + ", ".join(f"{r} ({tracker.state(r)})" for r in waiting))
        for r in waiting:
            sent(r)
            link.send(r, command)
        resend = time.monotonic() + RESEND_S
        while time.monotonic() < resend and any(not tracker.in_run(r, states) for r in robots):
            _drain(link, tracker)


def _follow(link, tracker: RunTracker, to_build: int, show: Callable[[str], None]) -> None:  # type: ignore[no-untyped-def]
    """Until every robot is in a final state or gone; each change shown, each line written."""
    absent_since: dict[str, float] = {}
    shown = ""
    lost: set[str] = set()
    while not tracker.over():
        _drain(link, tracker, 0.2)
        _stop_the_rest_if_one_is_lost(link, tracker, lost, show)
        present, now = link.present(), time.monotonic()
        for r in tracker.robots:
            if r in present:
                absent_since.pop(r, None)
                if r in tracker.gone:
                    tracker.gone.discard(r)
                    show(f"robot {r} is back")
            elif r not in tracker.gone and not tracker.in_run(r, FINAL):
                if now - absent_since.setdefault(r, now) > LOST_AFTER_S:
                    tracker.gone.add(r)
                    show(f"robot {r} is gone (no liveliness for {LOST_AFTER_S:g} s)")
        line = tracker.progress(to_build)
        if line != shown:
            show(line)
            shown = line
    # a robot's last records may trail its final Status (another key: Zenoh orders per key only)
    ended = [r for r in tracker.robots if tracker.in_run(r, {"done", "parked"})]
    start = time.monotonic()
    while time.monotonic() - start < SETTLE_S or (time.monotonic() - start < STATS_WAIT_S
                                                   and not all(r in tracker.stats for r in ended)):
        _drain(link, tracker, 0.1)
    line = tracker.progress(to_build)
    if line != shown:
        show(line)


def _stop_the_rest_if_one_is_lost(link, tracker: RunTracker, lost: set[str],  # type: ignore[no-untyped-def]
                                  show: Callable[[str], None]) -> None:
    """A robot that failed, is gone or was estopped cannot finish its share, and the others' agents
    would wait for it: say why, and stop the others (each finishes its placement and parks), so the
    run ends and `--resume` can go on once the robot is back. (An estopped robot waits for a person;
    the others waited with it for ever: a demo's m3-2, stopped by its pose deadman at a cache,
    kept the scanning robot patrolling for half an hour.) Stop is resent with every new loss and
    while a robot is still running."""
    newly = {r for r in tracker.robots
             if r not in lost and (r in tracker.gone or tracker.in_run(r, {"failed", "estopped"}))}
    for r in sorted(newly):
        status = tracker.status.get(r)
        said = "is gone" if r in tracker.gone else "was estopped" if status and status.state == "estopped" else "failed"
        why = status.error if status else ""
        show(f"robot {r} {said}{': ' + why if why else ''}; "
             "the run cannot complete without it: stopping the others (they finish their placement and park)")
    lost |= newly
    if not lost:
        return
    now = time.monotonic()
    if now - getattr(link, "_stops_sent_at", 0.0) < RESEND_S:
        return
    link._stops_sent_at = now  # type: ignore[attr-defined]
    for r in tracker.robots:
        if r not in lost and tracker.in_run(r, {"running", "assigned"}):
            link.send(r, Stop(run_id=tracker.run_id))


# -- stop and estop ------------------------------------------------------------------------------

def _follow_states(link, robots: tuple[str, ...], want: set[str],  # type: ignore[no-untyped-def]
                   resend: Callable[[list[str], dict[str, Status]], None], timeout_s: float,
                   period_s: float) -> dict[str, str]:
    """Resend every `period_s` until every robot's Status is in `want`, or `timeout_s`: the last
    state of each ("no status" for one that never said)."""
    seen: dict[str, Status] = {}
    deadline = time.monotonic() + timeout_s
    while True:
        waiting = [r for r in robots if r not in seen or seen[r].state not in want]
        if not waiting or time.monotonic() > deadline:
            return {r: seen[r].state if r in seen else "no status" for r in robots}
        resend(waiting, seen)
        until = time.monotonic() + period_s
        while time.monotonic() < until:
            try:
                record = link.inbox.get(timeout=max(0.0, until - time.monotonic()))
            except queue.Empty:
                break
            if isinstance(record, Status):
                seen[record.robot] = record


def _present(link, lab: LabConfig) -> tuple[tuple[str, ...], dict[str, str]]:  # type: ignore[no-untyped-def]
    """The lab's robots present now, and the others marked "not present"."""
    robots = lab_robots(lab)
    here = link.present()
    return tuple(r for r in robots if r in here), {r: "not present" for r in robots if r not in here}


#: states in which a robot is at rest: nothing for `m3lab stop` to do
AT_REST = frozenset({"parked", "idle", "done", "failed", "estopped"})


def stop_robots(lab: LabConfig, timeout_s: float) -> dict[str, str]:
    """Every present robot in a run finishes the placement in hand and drives to its park pose:
    each robot's last state ("parked" when it did; a robot at rest already is left as it is)."""
    session, link = _open(lab, lab_key(lab), lab.robot_ids(), OPERATOR_SENDER, events=False)
    try:
        time.sleep(0.3)  # the liveliness tokens' history arrives
        robots, absent = _present(link, lab)

        def resend(waiting: list[str], seen: dict[str, Status]) -> None:
            for r in waiting:
                if r in seen and seen[r].state in ("running", "assigned"):   # a Stop names the robot's run
                    link.send(r, Stop(run_id=seen[r].run_id))

        return {**absent, **_follow_states(link, robots, set(AT_REST), resend, timeout_s, RESEND_S)}
    finally:
        link.close()
        session.close()


ESTOP_PERIOD_S = 0.1    # `m3lab estop` publishes its Estop this often until every robot confirms


def estop_robots(lab: LabConfig, timeout_s: float, reason: str = "m3lab estop") -> dict[str, str]:
    """Estop, published at once and every ESTOP_PERIOD_S until every present robot says
    "estopped": each robot's last state."""
    session, link = _open(lab, lab_key(lab), lab.robot_ids(), ESTOP_SENDER, events=False)
    try:
        link.estop(Estop(reason=reason))  # before knowing who is there: every robot listens
        time.sleep(0.2)
        robots, absent = _present(link, lab)
        return {**absent, **_follow_states(link, robots, {"estopped"}, lambda *_: link.estop(Estop(reason=reason)),
                                           timeout_s, ESTOP_PERIOD_S)}
    finally:
        link.close()
        session.close()
