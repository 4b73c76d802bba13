"""The scanning robot's "scan these tiles" carried out: the patrol, then section 3.4's inspection.

`WallClockRunner(inspector, None, clock, scanner=PatrolScanner(...))` hands the inspector's Scan
actions to this scanner: it drives the patrol around the structure with the Create, takes a
Kinect view at each viewpoint, inspects the views against the tiles believed built, and calls
`done(q^s)` with 1 (present), -1 (missing) or 0 (undetermined) for each tile it was asked
about, so the inspector goes on exactly as it does in the simulator.

What it believes built (S_a) is the structure's base, every tile it has seen in place before,
and the tiles it is asked about: a tile reported placed is believed built until a view says
otherwise. Between scans the robot's world frame is carried on odometry, as the placer does.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from m3lab.behaviours.cycle import Frames
from m3lab.behaviours.patrol import PatrolPlan
from m3lab.behaviours.runner import run_patrol, world_frames
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.errors import M3labError
from m3lab.perception.inspection.classify import TileState, merge_states, sensing_vector
from m3lab.perception.inspection.pipeline import InspectionError, InspectionSettings, ViewInspection, inspect_view
from m3lab.perception.inspection.views import KinectMount
from m3lab.perception.inspection.virtual import VirtualStructure
from m3lab.structure.model import Structure


class ScanFailed(M3labError):
    """The patrol did not reach its viewpoints, so nothing was inspected."""


@dataclass
class PatrolScanner:
    create: object                  # m3lab.drivers.create_oi.device.Create, in safe mode
    kinect: object                  # any KinectSource
    structure: Structure            # in the world frame
    plan: PatrolPlan
    world_start: tuple[float, float, float]
    mount: KinectMount = field(default_factory=KinectMount)
    calibration: KinectCalibration = field(default_factory=KinectCalibration)
    settings: InspectionSettings = field(default_factory=InspectionSettings)
    on_scan: Callable[[dict[int, int]], None] | None = None
    seen_present: set[int] = field(default_factory=set)
    skipped: list[str] = field(default_factory=list)   # why views of the last scan were left out
    error: BaseException | None = None
    in_child: bool = False          # inspect the views in a child process (a robot process with live devices)
    _frames: Frames | None = None
    _pool: object = None            # that child, kept from one scan to the next (its start costs seconds)
    patrols: int = 0                # patrols driven: every other one goes back the way the last came

    def __post_init__(self) -> None:
        self.seen_present |= set(self.structure.prebuilt)

    def __call__(self, tiles: tuple[int, ...], done: Callable[[tuple[tuple[int, int], ...]], None]) -> None:
        threading.Thread(target=self._run, args=(tiles, done), name="scan", daemon=True).start()

    def _run(self, tiles: tuple[int, ...], done: Callable[[tuple[tuple[int, int], ...]], None]) -> None:
        try:
            sensed = self.scan(tiles)
            done(tuple(sorted(sensed.items())))
        except BaseException as exc:  # the host loop sees it and stops the robot
            self.error = exc

    def _inspect_all(self, views: list[tuple[np.ndarray, np.ndarray]], believed: list[int] | list[list[int]]) -> list:
        """Each view's inspection against the tiles believed built (one list for every view, or one
        list per view), or its InspectionError; in a child process when `in_child`: the inspection
        holds Python's lock for seconds at a time, and in the robot's own process the Create's
        stream reader then missed its 1 s deadline (the demo's scanning robot failed on "no stream
        frame in 1.0 s" right after a patrol, load 10)."""
        per_view = believed if believed and isinstance(believed[0], list) else [believed] * len(views)
        job = (self.structure, [(d, T, sorted(b)) for (d, T), b in zip(views, per_view)], self.calibration, self.settings)
        if not self.in_child:
            return _inspect_views(job)
        import concurrent.futures
        import multiprocessing

        if self._pool is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
        try:
            return self._pool.submit(_inspect_views, job).result()  # type: ignore[attr-defined]
        except concurrent.futures.process.BrokenProcessPool:
            self.close()  # the child died (killed, out of memory): the next scan starts another
            raise

    def close(self) -> None:
        """The inspection's child process, if one was started, is stopped."""
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)  # type: ignore[attr-defined]

    def scan(self, tiles: Iterable[int],
             before_leg: Callable[[tuple[float, float, float], tuple[float, float, float]], None] | None = None,
             reported: Callable[[], set[int]] | None = None,
             views_taken: Callable[[], None] | None = None) -> dict[int, int]:
        """Patrol, inspect, and return q^s for `tiles`. A view the inspection cannot use (too few
        readings near the structure, no floor) is left out, as one that does not line up is:
        with no usable view every tile is undetermined (0), and the inspector scans again.
        `before_leg` is run_patrol's hook. `reported()`, asked at each view, is the tiles reported
        placed by then: the assembly robots place while the patrol is on the structure's other
        sides, and a view inspected without a tile that stood when it was taken calls the tiles
        about it wrong (the demo's tile 7 missing under an unbelieved tile 5). A tile reported
        during the patrol and seen in place by the views since is said present (1) too.
        `views_taken()` is called once the patrol has its views, before they are inspected."""
        asked = sorted(set(tiles))
        if self._frames is None:
            self._frames = world_frames(self.create, self.world_start)
        views: list[tuple[np.ndarray, np.ndarray]] = []
        believed: list[list[int]] = []

        def capture(index: int, pose: tuple[float, float, float]) -> None:
            views.append((self.kinect.grab().depth_metres(self.calibration), self.mount.T_world_camera(pose)))
            believed.append(sorted(self.seen_present | set(asked) | (reported() if reported is not None else set())))

        # back and forth: a patrol starts where the last one ended, not a leg away from it
        outcome = run_patrol(self.create, self.plan, self._frames, capture, before_leg=before_leg,
                             reverse=self.patrols % 2 == 1)
        self.patrols += 1
        if not outcome.done:
            raise ScanFailed(f"scan of tiles {asked}: the patrol ended without its views: {outcome.reason}")
        if views_taken is not None:
            views_taken()
        inspected: list[ViewInspection] = []
        self.skipped = []
        for k, result in enumerate(self._inspect_all(views, believed)):
            if isinstance(result, InspectionError):  # like a view that does not line up: it says nothing
                self.skipped.append(f"view {k}: {result}")
            else:
                inspected.append(result)
        merged = merge_states({t: (v.states[t], v.virtual[t]) for t in v.states} for v in inspected)
        q = sensing_vector({t: merged.get(t, TileState.OCCLUDED) for t in asked})
        # a tile reported while the patrol went is judged by the views taken since (only they
        # believe it) and said only when they see it in place: what stands on it need not wait
        # for the next patrol; a miss of it waits for a patrol that looks at it from every side
        late = set().union(*map(set, believed)) - set(asked) - self.seen_present
        q.update({t: 1 for t in sorted(late) if merged.get(t) is TileState.PRESENT})
        self.seen_present |= {t for t, v in q.items() if v == 1}
        self.seen_present -= {t for t, v in q.items() if v == -1}
        if self.on_scan is not None:
            self.on_scan(q)
        return q



def _inspect_views(job: tuple) -> list:  # type: ignore[type-arg]
    """Every view's inspection against its own tiles believed built, or the InspectionError that
    says a view is of no use (its own process may run it: the virtual structures, whose ray caster
    does not pickle, are made here, one for each set of tiles believed)."""
    structure, views, calibration, settings = job
    virtual: dict[tuple[int, ...], VirtualStructure] = {}
    out: list = []
    for depth, T_guess, believed in views:
        key = tuple(believed)
        if key not in virtual:
            virtual[key] = VirtualStructure(structure, list(key))
        try:
            out.append(inspect_view(depth, T_guess, virtual[key], calibration, settings))
        except InspectionError as exc:
            out.append(exc)
    return out
