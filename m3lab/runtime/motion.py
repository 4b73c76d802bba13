"""Permission to move, and the limits every motion is held to.

Nothing moves a device unless the lab says it may: `allow_motion: true` in the lab file, or
`M3LAB_ALLOW_MOTION=1` in the environment (the tests set it for the simulated devices of
`m3lab fake`). The speed and acceleration limits come from the lab file's `motion_limits`
section, or the defaults below; the drivers enforce them (`Create(max_speed_m_s=...,
max_accel_m_s2=...)`, `Arm(max_speed_rad_s=...)`).

```yaml
allow_motion: true
motion_limits:
  wheel_speed_mps: 0.3      # each wheel, m/s (the Create's own top speed is 0.5)
  wheel_accel_mps2: 0.5     # how fast a command may raise a wheel's speed, m/s²
  arm_speed_radps: 1.5      # every servo's moving speed, rad/s
```
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from m3lab.errors import ConfigError

ALLOW_ENV = "M3LAB_ALLOW_MOTION"
LIMIT_KEYS = ("wheel_speed_mps", "wheel_accel_mps2", "arm_speed_radps")


class MotionNotAllowed(ConfigError):
    """A command would move a device and the lab has not allowed motion."""


@dataclass(frozen=True)
class MotionLimits:
    wheel_speed_mps: float = 0.5          # the Create's top speed: no tighter limit unless the lab sets one
    wheel_accel_mps2: float | None = None  # None: the Create's own ramp
    arm_speed_radps: float | None = None   # None: the AX servo's top speed

    def create_kwargs(self) -> dict[str, float | None]:
        return {"max_speed_m_s": self.wheel_speed_mps, "max_accel_m_s2": self.wheel_accel_mps2}

    def arm_kwargs(self) -> dict[str, float | None]:
        return {"max_speed_rad_s": self.arm_speed_radps}


@dataclass(frozen=True)
class MotionSettings:
    allowed: bool
    why: str  # where the permission (or its absence) came from
    limits: MotionLimits


def motion_settings(lab: str | Path | None = None, environ: dict[str, str] | None = None) -> MotionSettings:
    """Permission and limits from the lab file (if any) and the environment."""
    environ = os.environ if environ is None else environ
    section: dict[str, Any] = {}
    allowed_by_lab = False
    if lab is not None:
        from m3lab.labconfig import load_lab_config

        config = load_lab_config(lab)
        allowed_by_lab = _flag(config.allow_motion, f"{lab}.allow_motion")
        section = config.motion_limits
        if not isinstance(section, dict):
            raise ConfigError(f"{lab}.motion_limits: expected a mapping of {', '.join(LIMIT_KEYS)}")
    limits = _limits(section, f"{lab}.motion_limits")
    env = environ.get(ALLOW_ENV, "")
    if env not in ("", "0", "1"):
        raise ConfigError(f"{ALLOW_ENV}={env!r}: expected 1 (allow motion) or 0")
    if env == "1":
        return MotionSettings(True, f"{ALLOW_ENV}=1", limits)
    if allowed_by_lab:
        return MotionSettings(True, f"{lab}: allow_motion: true", limits)
    return MotionSettings(False, "neither allow_motion: true in a lab file (--lab) nor M3LAB_ALLOW_MOTION=1", limits)


def require_motion(what: str, lab: str | Path | None = None) -> MotionLimits:
    """The limits to move under, or MotionNotAllowed (one line, exit 2) before anything moves."""
    settings = motion_settings(lab)
    if not settings.allowed:
        raise MotionNotAllowed(f"{what} moves the device and motion is not allowed: {settings.why} "
                               f"(set one of them at the testbed)")
    return settings.limits


def _flag(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{where}: expected true or false, got {value!r}")
    return value


def _limits(section: dict[str, Any], where: str) -> MotionLimits:
    unknown = sorted(set(section) - set(LIMIT_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown}; known: {', '.join(LIMIT_KEYS)}")
    values: dict[str, float] = {}
    for key in LIMIT_KEYS:
        if key in section:
            v = section[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ConfigError(f"{where}.{key}: expected a positive finite number, got {v!r}")
            values[key] = float(v)
    if values.get("wheel_speed_mps", 0.0) > 0.5:
        raise ConfigError(f"{where}.wheel_speed_mps: {values['wheel_speed_mps']} m/s is above the Create's 0.5 m/s")
    return MotionLimits(**values)
