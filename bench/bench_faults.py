"""Device faults survived (issue 13): each driver against its pty simulator.

For the URG, the Create and the arm:

1. **Unplug and replug.** The simulator closes its pty, makes a new one after `--outage-s`
   and repoints the stable symlink the driver opened; the time from the replug to the first
   good reading after it (median of `--replugs`) is the recovery time.
2. **1 % of bytes corrupted** (one random bit flipped, `pty_device.Faults`): readings refused
   by the driver's checks, and wrong readings that got past them, beside what the checksum
   alone predicts for exactly this fault model (the predictions of bench_urg, bench_create and
   bench_arm). The truth is known because the simulated robot stands still: every reading
   should equal the ones read before the corruption was switched on.
3. **One bad byte in `--one-bad-share` of frames** (URG, whose reading path changed here: a
   damaged data line now costs its readings, not the scan): wrong readings used.

    .venv/bin/python bench/bench_faults.py [--json]     # about 3 minutes
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_arm import predicted_wrong_rate  # noqa: E402  (the arm's checksum prediction, 2-byte reads)
from bench_create import predicted_undetected  # noqa: E402
from bench_urg import predicted_line_undetected  # noqa: E402

from m3lab.drivers.create_oi.codec import FrameLayout, encode_frame  # noqa: E402
from m3lab.drivers.create_oi.device import Create  # noqa: E402
from m3lab.drivers.crustcrawler.arm import Arm  # noqa: E402
from m3lab.drivers.urg_lrf import Urg  # noqa: E402
from m3lab.drivers.urg_lrf.device import REJECTED_CODE  # noqa: E402
from m3lab.drivers.urg_lrf.scip import DATA_LINE_CHARS  # noqa: E402
from m3lab.mocks.fake_arm import AxBus, AxServo  # noqa: E402
from m3lab.mocks.fake_create import FakeCreate  # noqa: E402
from m3lab.mocks.fake_urg import FakeUrg, FrameFaults  # noqa: E402
from m3lab.mocks.pty_device import Faults, PtyDevice  # noqa: E402

FULL_GROUP = 6  # the Create 1's every-sensor group: 56-byte frames


def _median_ms(values: list[float]) -> dict[str, float]:
    return {"median_ms": 1e3 * statistics.median(values), "min_ms": 1e3 * min(values), "max_ms": 1e3 * max(values),
            "replugs": len(values)}


def _recover(device: PtyDevice, replugs: int, outage_s: float, read: Callable[[], float]) -> list[float]:
    """Unplug `device` for `outage_s`, `replugs` times; `read()` returns when its reading was
    complete (monotonic); the time from each replug to the first reading after it."""
    times = []
    for _ in range(replugs):
        read()
        device.unplug_for(outage_s)
        while True:
            t = read()
            if device.replugged_at is not None and device.plugged and t > device.replugged_at:
                times.append(t - device.replugged_at)
                break
        device.replugged_at = None
    return times


# --- the URG ------------------------------------------------------------------------------------
def urg_recovery(replugs: int, outage_s: float, link: Path) -> dict[str, float]:
    with PtyDevice(FakeUrg(), link=link) as device, Urg(device.path, sync_clock=False) as urg:
        stream = urg.stream()
        times = _recover(device, replugs, outage_s, lambda: next(stream).received_at)
        stream.close()
    return _median_ms(times)


def _urg_counts(model: FakeUrg, scans: int, rate: float = 0.0) -> dict[str, float]:
    faults = Faults(seed=7)
    with PtyDevice(model, faults) as device, Urg(device.path, sync_clock=False) as urg:
        truth = model.readings(model._scan_params("MD", "0044072501000"))  # type: ignore[arg-type]
        faults.corrupt_byte_rate = rate  # once the sensor is set up
        used = rejected = wrong = wrong_lines = returned = 0
        stream = urg.stream()
        for scan in stream:
            ok = scan.codes != REJECTED_CODE
            bad = ok & (scan.ranges_mm != truth)
            used += int(ok.sum())
            rejected += int((~ok).sum())
            wrong += int(bad.sum())
            wrong_lines += len({(3 * int(i)) // DATA_LINE_CHARS for i in np.flatnonzero(bad)})
            returned += 1
            if returned == scans:
                break
        stream.close()
        frames = returned + urg.stats.bad_frames
    lines = frames * -(-682 * 3 // DATA_LINE_CHARS)
    return {"frames": frames, "scans_returned": returned, "frames_refused": urg.stats.bad_frames,
            "readings_used": used, "readings_rejected": rejected,
            "rejected_share_of_returned": rejected / max(1, used + rejected),
            "wrong_readings_used": wrong, "wrong_per_reading_used": wrong / max(1, used),
            "wrong_lines_per_line": wrong_lines / max(1, lines)}


def urg_corruption(scans: int, rate: float) -> dict[str, float]:
    out = _urg_counts(FakeUrg(unthrottled=True), scans, rate)
    p_any, p_sum = predicted_line_undetected(rate)
    out["predicted_lines_past_the_6bit_sum_per_line"] = p_sum
    out["corrupted_lines_per_line"] = p_any
    return out


def urg_one_bad_byte(scans: int, rate: float) -> dict[str, float]:
    model = FakeUrg(unthrottled=True, frame_faults=FrameFaults(rate=rate, seed=3))
    out = _urg_counts(model, scans)
    out["frames_damaged"] = len(model.frame_faults.damaged)
    return out


# --- the Create ---------------------------------------------------------------------------------
DRAINING = "battery_charge_mah"  # the one value of a standing simulated Create that changes: it drains


def _still_part(values: dict[str, int]) -> dict[str, int]:
    return {k: v for k, v in values.items() if k != DRAINING}


def _wrong(values: dict[str, int], truth: dict[str, int]) -> bool:
    """A reading differs from the standing robot's: any value but the charge, or a charge that
    rose or fell by more than a few minutes of idle current (180 mA) can drain."""
    return _still_part(values) != _still_part(truth) or not truth[DRAINING] - 5 <= values[DRAINING] <= truth[DRAINING]


def create_recovery(replugs: int, outage_s: float, link: Path) -> dict[str, float]:
    with PtyDevice(FakeCreate(), link=link) as device, Create(device.path) as create:
        create.stream()
        times = _recover(device, replugs, outage_s, lambda: create.next_reading(2.0).t)
    return _median_ms(times)


def create_corruption(frames: int, rate: float) -> dict[str, float]:
    faults = Faults(seed=11)
    with PtyDevice(FakeCreate(), faults) as device, Create(device.path, watchdog_s=None) as create:
        create.stream([FULL_GROUP])
        clean = [dict(create.next_reading(1.0).values) for _ in range(20)]
        if any(_still_part(c) != _still_part(clean[-1]) for c in clean[1:]):
            raise SystemExit("the standing Create's frames change on their own: no truth to compare with")
        truth = clean[-1]
        before = create.stream_stats.frames_ok + create.stream_stats.frames_bad
        faults.corrupt_byte_rate = rate
        got = wrong = 0
        start = time.monotonic()
        while got < frames:
            reading = create.next_reading(2.0)
            got += 1
            wrong += _wrong(dict(reading.values), truth)
        elapsed = time.monotonic() - start
        stats = create.stream_stats
        sent = round(elapsed / 0.015)  # one frame every 15 ms
        refused = stats.frames_ok + stats.frames_bad - before - got
        layout = create._parser.layout  # type: ignore[union-attr]
        range_errors = layout.range_errors
    frame = encode_frame(create.spec, [(FULL_GROUP, layout.layout.data.pack(*(truth[n] for n in layout.names)))])
    predicted = predicted_undetected(frame, FrameLayout(create.spec, [FULL_GROUP]), rate)
    return {"frames_used": got, "frames_refused": max(0, refused), "frames_sent_about": sent,
            "refused_share": max(0, refused) / max(1, got + refused), "refused_by_range_checks": range_errors,
            "wrong_frames_used": wrong, "wrong_per_frame_used": wrong / got,
            "predicted_past_the_8bit_sum_per_frame": predicted}


# --- the arm ------------------------------------------------------------------------------------
def _bus() -> AxBus:
    return AxBus([AxServo(i, 12) for i in range(1, 7)])


def arm_recovery(replugs: int, outage_s: float, link: Path) -> dict[str, float]:
    with PtyDevice(_bus(), link=link) as device, Arm(device.path) as arm:
        arm.check_servos()

        def poll() -> float:
            arm.poll()
            return time.monotonic()

        times = _recover(device, replugs, outage_s, poll)
    return _median_ms(times)


def arm_corruption(polls: int, rate: float) -> dict[str, float]:
    faults = Faults(seed=5)
    with PtyDevice(_bus(), faults) as device, Arm(device.path, retries=3) as arm:
        arm.check_servos()
        truth = arm.poll()
        faults.corrupt_byte_rate = rate
        wrong = failed = 0
        for _ in range(polls):
            try:
                wrong += int((arm.poll() != truth).sum())
            except Exception:  # noqa: BLE001 (a poll that failed after its retries: counted)
                failed += 1
        stats = arm.stats
    reads = polls * 6
    predicted, _ = predicted_wrong_rate(rate)
    return {"reads": reads, "packets_refused": stats.corrupt + stats.timeouts, "retries": stats.retries,
            "refused_share": (stats.corrupt + stats.timeouts) / max(1, stats.transactions),
            "polls_failed_after_retries": failed, "wrong_readings_used": wrong, "wrong_per_read": wrong / reads,
            "predicted_past_the_8bit_checksum_per_read": predicted}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--replugs", type=int, default=7)
    parser.add_argument("--outage-s", type=float, default=0.5)
    parser.add_argument("--urg-scans", type=int, default=600)
    parser.add_argument("--create-frames", type=int, default=4000)
    parser.add_argument("--arm-polls", type=int, default=1500)
    parser.add_argument("--rate", type=float, default=0.01)
    parser.add_argument("--one-bad-share", type=float, default=0.1)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    figures: dict[str, object] = {"load_1min": load}
    with tempfile.TemporaryDirectory(prefix="bench-faults-") as tmp:
        links = Path(tmp)
        figures["urg"] = {"recovery": urg_recovery(args.replugs, args.outage_s, links / "urg"),
                          "corrupt_1pct": urg_corruption(args.urg_scans, args.rate),
                          "one_bad_byte": urg_one_bad_byte(args.urg_scans, args.one_bad_share)}
        figures["create"] = {"recovery": create_recovery(args.replugs, args.outage_s, links / "create"),
                             "corrupt_1pct": create_corruption(args.create_frames, args.rate)}
        figures["arm"] = {"recovery": arm_recovery(args.replugs, args.outage_s, links / "arm"),
                          "corrupt_1pct": arm_corruption(args.arm_polls, args.rate)}
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f"device faults, load average {load:.1f} at the start; outages of {args.outage_s} s")
    for name in ("urg", "create", "arm"):
        r = figures[name]["recovery"]  # type: ignore[index]
        print(f"{name:6s} replug -> first good reading: median {r['median_ms']:.0f} ms "
              f"({r['min_ms']:.0f}-{r['max_ms']:.0f} ms, {r['replugs']} replugs)")
    u = figures["urg"]["corrupt_1pct"]  # type: ignore[index]
    print(f"URG, {args.rate:.0%} of bytes corrupted: {u['scans_returned']} scans returned, {u['frames_refused']} frames "
          f"refused whole; readings rejected {u['rejected_share_of_returned']:.1%} of those returned; wrong readings used "
          f"{u['wrong_readings_used']} = {u['wrong_per_reading_used']:.1e} per reading used, "
          f"{u['wrong_lines_per_line']:.1e} wrong lines per line vs {u['predicted_lines_past_the_6bit_sum_per_line']:.1e} "
          f"per line past the 6-bit sum alone (the character range and DMAX checks take the rest)")
    o = figures["urg"]["one_bad_byte"]  # type: ignore[index]
    print(f"URG, one bad byte in {args.one_bad_share:.0%} of frames: {o['frames_damaged']} damaged, {o['readings_rejected']} "
          f"readings rejected, wrong readings used {o['wrong_readings_used']}")
    c = figures["create"]["corrupt_1pct"]  # type: ignore[index]
    print(f"Create, {args.rate:.0%} of bytes corrupted: {c['frames_used']} frames used, {c['frames_refused']} refused "
          f"({c['refused_share']:.1%}; {c['refused_by_range_checks']} by the range checks); wrong frames used "
          f"{c['wrong_frames_used']} = {c['wrong_per_frame_used']:.1e} per frame vs "
          f"{c['predicted_past_the_8bit_sum_per_frame']:.1e} past the 8-bit sum alone")
    a = figures["arm"]["corrupt_1pct"]  # type: ignore[index]
    print(f"arm, {args.rate:.0%} of bytes corrupted: {a['reads']} reads, {a['packets_refused']} packets refused "
          f"({a['refused_share']:.1%}), {a['polls_failed_after_retries']} polls failed after 3 retries; wrong readings used "
          f"{a['wrong_readings_used']} = {a['wrong_per_read']:.1e} per read vs "
          f"{a['predicted_past_the_8bit_checksum_per_read']:.1e} past the checksum alone")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
