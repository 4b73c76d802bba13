"""A simulated Kinect riding on a simulated robot: the ray-cast scene seen from the robot's true pose.

The scanning robot's Kinect is mounted on its Create; in simulation the frames must come from
where the simulated Create really is, not from where the robot believes it is. This source
reads the simulator's truth (`body_pose`, as the simulated URG does) and hands the code under
test nothing but frames, like the real device.
"""

from __future__ import annotations

from collections.abc import Callable

from m3lab.drivers.kinect_freenect.frame import KinectFrame, TiltState
from m3lab.perception.inspection.views import KinectMount
from m3lab.perception.kinect_render import VirtualKinect


class MountedVirtualKinect:
    """`VirtualKinect` whose mount follows `body_pose()` (base_link in the world: x, y, yaw)."""

    def __init__(self, kinect: VirtualKinect, body_pose: Callable[[], tuple[float, float, float]],
                 mount: KinectMount | None = None) -> None:
        self.kinect = kinect
        self.body_pose = body_pose
        self.mount = mount or KinectMount()

    def grab(self) -> KinectFrame:
        self.kinect.T_world_mount = self.mount.T_world_camera(self.body_pose())
        return self.kinect.grab()

    def tilt(self) -> TiltState:
        return self.kinect.tilt()

    def set_tilt(self, degrees: float) -> None:
        self.kinect.set_tilt(degrees)

    def close(self) -> None:
        self.kinect.close()
