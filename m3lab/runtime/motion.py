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

import os
from dataclasses import dataclass
from pathlib import Path
from m3lab.errors import ConfigError
from m3lab.schema.lab import MotionLimitsSpec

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
    allowed_by_lab = False
    limits = MotionLimits()
    if lab is not None:
        from m3lab.labconfig import load_lab_config

        config = load_lab_config(lab)  # the schema checks allow_motion and motion_limits
        allowed_by_lab = config.allow_motion
        limits = _limits(config.motion_limits)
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


def _limits(spec: MotionLimitsSpec) -> MotionLimits:
    """The lab file's limits; a limit it leaves out is the device's own (MotionLimits' default)."""
    given = {key: getattr(spec, key) for key in LIMIT_KEYS if getattr(spec, key) is not None}
    return MotionLimits(**given)
