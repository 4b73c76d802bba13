"""What every behaviour machine shares, as mixins beside python-statemachine's StateMachine."""

from __future__ import annotations

from m3lab.drivers.crustcrawler.kinematics import ToolPose


class Behaviour:
    """The machine's one active state by name: what the runners log and the outcomes report."""

    @property
    def state(self) -> str:
        return next(iter(self.configuration)).id  # type: ignore[attr-defined]


class ArmMotion(Behaviour):
    """An arm behaviour about one point (`self.point`, arm frame): tool poses above it, and an
    abort that ends the machine with its reason (`fail` must lead every state to `failed`)."""

    def _tool(self, dz: float) -> ToolPose:
        x, y, z = self.point  # type: ignore[attr-defined]
        return ToolPose(float(x), float(y), float(z + dz), self.settings.pitch_rad)  # type: ignore[attr-defined]

    def abort(self, reason: str) -> None:
        self.reason = reason
        self.send("fail")  # type: ignore[attr-defined]
