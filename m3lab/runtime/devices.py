"""Opening a robot's devices for motion: held to the lab's limits and made safe by the process's
Safeguard on every exit it can catch (one place for `m3lab behave` and `m3lab robot`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from m3lab.runtime.motion import MotionLimits
from m3lab.runtime.safety import Safeguard

if TYPE_CHECKING:
    from m3lab.drivers.create_oi.device import Create
    from m3lab.drivers.crustcrawler.arm import Arm
    from m3lab.drivers.urg_lrf.device import Urg


#: the Create driver's watchdog: the wheels stop when no motion command came for this long (the robots' time)
CREATE_WATCHDOG_S = 0.5


def open_create(guard: Safeguard, url: str, model: str, limits: MotionLimits, time_dilation: float = 1.0) -> Create:
    """`time_dilation`: a simulated lab's (the lab file's): the watchdog runs in the host's time,
    so it is that many times shorter, and a stalled process's last command turns a robot of
    dilated time no farther than at 1x (at W = 4 a stall of 0.5 s had turned one 1.6 rad past its heading)."""
    from m3lab.drivers.create_oi.device import Create

    return guard.watch(Create(url, model, watchdog_s=CREATE_WATCHDOG_S / time_dilation, **limits.create_kwargs()))


def open_arm(guard: Safeguard, url: str, config, limits: MotionLimits,  # type: ignore[no-untyped-def]
             retries: int = 1, latency_timer_ms: float | None = None) -> Arm:
    """`retries`: how many times a transaction whose status packet did not come is tried again;
    `latency_timer_ms`: the bus adapter's (the lab file's `devices.arm.latency_timer_ms`)."""
    from m3lab.drivers.crustcrawler.arm import Arm

    timer = {} if latency_timer_ms is None else {"latency_timer_ms": latency_timer_ms}
    return guard.watch(Arm(url, config, retries=retries, **timer, **limits.arm_kwargs()))


def open_urg(url: str) -> Urg:
    from m3lab.drivers.urg_lrf.device import Urg

    return Urg(url, sync_clock=False)


def arm_config(path: str | Path | None):  # type: ignore[no-untyped-def]
    """The arm config file's geometry, or the public Smart Arm's."""
    from m3lab.drivers.crustcrawler.config import default_config, load_config

    return load_config(path) if path else default_config()
