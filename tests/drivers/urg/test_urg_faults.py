"""The URG driver against the simulator's faults: bad frames, silence, a SCIP 1.1 boot, the clock wrap."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from m3lab.drivers.urg_lrf import Urg
from m3lab.drivers.urg_lrf.device import REJECTED_CODE
from m3lab.drivers.urg_lrf.timesync import WRAP_MS
from m3lab.errors import DeviceError
from m3lab.mocks.fake_urg import FakeUrg, FrameFaults
from m3lab.mocks.pty_device import Faults, PtyDevice


def test_sensor_booted_in_scip11_is_switched_to_scip20() -> None:
    model = FakeUrg(boot_scip11=True)
    with PtyDevice(model) as device, Urg(device.path) as urg:
        assert model.scip2
        assert urg.scan().steps.size == 682


@pytest.mark.parametrize("fault", [{"unplugged": True}, {"no_reply": True}])
def test_a_silent_port_is_a_clear_device_error(fault: dict) -> None:
    with PtyDevice(FakeUrg(), Faults(**fault)) as device:
        with pytest.raises(DeviceError, match="no SCIP reply from .* at 19200 baud"):
            Urg(device.path, timeout=0.2).open()


def test_bad_frames_are_counted_and_no_wrong_reading_is_returned() -> None:
    model = FakeUrg(unthrottled=True, frame_faults=FrameFaults(rate=0.2, seed=5))
    with PtyDevice(model) as device, Urg(device.path) as urg:
        truth = model.readings(model._scan_params("MD", "0044072501000"))  # type: ignore[arg-type]
        scans = _take(urg.stream(), 60)
        damaged = set(model.frame_faults.damaged)
        for scan in scans:  # a damaged data line costs its readings, refused; no other reading is wrong
            used = scan.codes != REJECTED_CODE
            assert np.array_equal(scan.ranges_mm[used], truth[used])
            assert np.all(scan.ranges_mm[~used] == -1) and np.isnan(scan.ranges[~used]).all()
        returned = {s.timestamp_ms for s in scans}
        partial = {s.timestamp_ms for s in scans if s.rejected}
        assert damaged, "the fault switch damaged no frame"
        assert partial <= damaged and len(partial) == urg.stats.partial_scans
        lost = damaged - returned
        assert urg.stats.bad_frames >= len(lost)
        assert urg.stats.bad_frames + urg.stats.partial_scans <= len(damaged) + 1  # the last may be in flight


def _take(stream, n: int) -> list:
    out = []
    for scan in stream:
        out.append(scan)
        if len(out) == n:
            break
    stream.close()
    return out


def test_stall_is_survived_by_reconnecting() -> None:
    faults = Faults()
    with PtyDevice(FakeUrg(), faults) as device, Urg(device.path, timeout=0.2, reconnect_wait_s=0.1, max_reconnects=10) as urg:
        stream = urg.stream()
        next(stream)
        faults.no_reply = True
        restored = threading.Event()

        def plug_back_after_the_stall() -> None:  # silent until the driver has noticed, then back
            while not urg.stats.errors["stall"]:
                time.sleep(0.02)
            time.sleep(0.3)  # let the first reconnect attempt fail too
            faults.no_reply = False
            restored.set()

        threading.Thread(target=plug_back_after_the_stall, daemon=True).start()
        after = None
        for n, scan in enumerate(stream):
            if restored.is_set() and urg.stats.reconnects:
                after = scan
                break
            assert n < 100, "the stall was never detected"
        stream.close()
        assert urg.stats.errors["stall"] >= 1
        assert after is not None and after.steps.size == 682


def test_a_stall_that_lasts_ends_in_a_clear_error() -> None:
    faults = Faults()
    with PtyDevice(FakeUrg(), faults) as device, Urg(device.path, timeout=0.2, reconnect_wait_s=0.0, max_reconnects=1) as urg:
        stream = urg.stream()
        next(stream)
        faults.no_reply = True
        with pytest.raises(DeviceError, match="gave up after 1 reconnects"):
            for _ in stream:
                pass


def test_sensor_clock_wrap_keeps_scan_times_increasing() -> None:
    start = WRAP_MS - 250  # the 24-bit counter wraps a quarter of a second after boot
    with PtyDevice(FakeUrg(clock_start_ms=start)) as device, Urg(device.path) as urg:
        scans = _take(urg.stream(), 6)
    stamps = [s.timestamp_ms for s in scans]
    assert min(stamps) < 1000 and max(stamps) > WRAP_MS - 1000, stamps  # it did wrap
    times = np.array([s.time for s in scans])
    periods = np.diff(times) / 0.1  # whole scan periods (a loaded host may miss one), across the wrap
    assert np.all(periods >= 0.85) and np.allclose(periods, np.round(periods), atol=0.15)


def test_more_scans_than_md_can_ask_for() -> None:
    model = FakeUrg(unthrottled=True)
    with PtyDevice(model) as device, Urg(device.path) as urg:
        scans = list(urg.stream(scans=120))
        assert len(scans) == 120
        assert model.stream is None  # stopped with QT once the 120th arrived


@pytest.mark.parametrize("newest", [False, True])
def test_a_loop_that_fell_behind_gets_the_newest_scan_only_when_it_asks(newest: bool) -> None:
    """A reader stalled for five scan periods: by default it then reads the backlog scan by scan;
    with `newest` its next scan is the last one that arrived, and the ones passed over are counted."""
    with PtyDevice(FakeUrg()) as device, Urg(device.path) as urg:
        stream = urg.stream(newest=newest)
        first = next(stream)
        time.sleep(0.55)  # the scans of 0.5 s arrive meanwhile (one every 100 ms)
        after = next(stream)
        stream.close()
    gap_ms = (after.timestamp_ms - first.timestamp_ms) % WRAP_MS
    if newest:
        assert gap_ms >= 400 and urg.stats.stale_scans >= 3
    else:
        assert gap_ms <= 150 and urg.stats.stale_scans == 0
