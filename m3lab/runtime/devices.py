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


def open_create(guard: Safeguard, url: str, model: str, limits: MotionLimits) -> Create:
    from m3lab.drivers.create_oi.device import Create

    return guard.watch(Create(url, model, **limits.create_kwargs()))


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
