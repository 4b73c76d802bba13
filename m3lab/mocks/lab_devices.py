"""The devices of a simulated lab, for `m3lab check` and its benchmark: every robot's devices on ptys.

Two assembly robots (a Create, a URG and the arm's bus each) and the scanning robot (a Create
and a Kinect), each serial device its own pty simulator (the models `m3lab fake create|urg|arm`
run), the Kinect a fakenect recording, and one overhead camera an image of the robots' tags on
the floor. `SimulatedLab.write(path)` writes the lab file that names them all; the drivers under
test open them as they open the real ones. The devices sit still: a check moves nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from m3lab.mocks.fake_arm import AxBus, AxServo
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.fake_urg import FakeUrg
from m3lab.mocks.pty_device import PtyDevice

ASSEMBLY_IDS = ("m3-1", "m3-2")
SCANNER_ID = "scanner"
TAG_SIZE_M = 0.10
TAG_HEIGHT_M = 0.42
#: where the robots stand under the camera (x, y, yaw), and their tags (official tag36h11 0, 1, 2)
STANDING = {"m3-1": (-0.4, 0.2, 0.0), "m3-2": (0.0, -0.2, 1.0), SCANNER_ID: (0.4, 0.2, 2.0)}
TAGS = {"m3-1": 0, "m3-2": 1, SCANNER_ID: 2}


@dataclass
class SimulatedLab:
    """Start with `with SimulatedLab(folder, tag_images) as lab:`; `lab.devices["m3-1.urg"]` is one pty."""

    folder: Path
    tag_images: dict[int, np.ndarray] | None = None  # official tag images by id; None: no camera
    devices: dict[str, PtyDevice] = field(default_factory=dict)

    def __enter__(self) -> SimulatedLab:
        self.folder.mkdir(parents=True, exist_ok=True)
        for robot in ASSEMBLY_IDS:
            self._serve(f"{robot}.create", FakeCreate())
            self._serve(f"{robot}.urg", FakeUrg())
            self._serve(f"{robot}.arm", AxBus([AxServo(i) for i in range(1, 7)]))
        self._serve(f"{SCANNER_ID}.create", FakeCreate())
        return self

    def _serve(self, name: str, model: object) -> None:
        """Each pty behind a stable link (as udev names the real ones): a stopped simulator's link goes
        with it, so its name never reaches another process's pty that reuses the number."""
        (self.folder / "dev").mkdir(exist_ok=True)
        self.devices[name] = PtyDevice(model, link=self.folder / "dev" / name).start()  # type: ignore[arg-type]

    def __exit__(self, *exc: object) -> None:
        for device in self.devices.values():
            device.stop()

    def stop(self, device: str) -> None:
        """Stop one simulator: its pty goes away, as a device unplugged."""
        self.devices[device].stop()

    def write(self, path: Path | None = None) -> Path:
        """The lab file naming every simulated device (and the camera, with tag images)."""
        path = path or self.folder / "lab.yaml"
        kinect = self._kinect_recording()
        robots: list[dict[str, Any]] = []
        for robot in (*ASSEMBLY_IDS, SCANNER_ID):
            devices: dict[str, Any] = {"create": {"url": self.devices[f"{robot}.create"].path}}
            if robot != SCANNER_ID:
                devices["urg"] = {"url": self.devices[f"{robot}.urg"].path, "model": "URG-04LX"}
                devices["arm"] = {"url": self.devices[f"{robot}.arm"].path}
            else:
                devices["kinect"] = {"url": str(kinect)}
            robots.append({"id": robot, "role": "scanning" if robot == SCANNER_ID else "assembly",
                           "devices": devices, "tag_id": TAGS[robot], "tag_size": TAG_SIZE_M,
                           "tag_height": TAG_HEIGHT_M, "T_base_tag": np.eye(4).tolist(),
                           "start_pose": list(STANDING[robot])})
        for r in robots:
            r["T_base_tag"][2][3] = TAG_HEIGHT_M
        lab = {"cameras": [self._camera()], "robots": robots, "allow_motion": False}
        path.write_text(yaml.safe_dump(lab, sort_keys=False))
        return path

    def _kinect_recording(self) -> Path:
        """A fakenect recording of one frame: a wall 1.2 m ahead."""
        from m3lab.drivers.kinect_freenect.fakenect import FakenectWriter
        from m3lab.drivers.kinect_freenect.frame import KinectFrame, TiltState

        directory = self.folder / "kinect"
        if not directory.exists():
            raw = np.full((480, 640), 850, np.uint16)  # raw disparity of about 1.2 m
            FakenectWriter(directory).write_frame(KinectFrame(raw, "11bit", timestamp=0, time=1.0,
                                                              tilt=TiltState.from_degrees(0.0)))
        return directory

    def _camera(self) -> dict[str, Any]:
        """One overhead camera 2.5 m up: its calibration and a one-frame image sequence of the tags."""
        import cv2

        from m3lab.drivers.overhead_cams.calibration_file import save_calibration
        from m3lab.perception.render_overhead import floor_pose, overhead_camera, render, tag_patch

        K = np.array([[1000.0, 0, 640], [0, 1000, 360], [0, 0, 1]])
        camera = overhead_camera(K, np.zeros(5), (1280, 720), (0.0, 0.0, 2.5))
        calibration = self.folder / "overhead.yaml"
        frames = self.folder / "overhead"
        if not calibration.exists():
            save_calibration(calibration, camera)
        if not frames.exists():
            frames.mkdir()
            patches = [tag_patch(self.tag_images[TAGS[r]], TAG_SIZE_M, floor_pose(*STANDING[r], z=TAG_HEIGHT_M))
                       for r in STANDING] if self.tag_images else []
            cv2.imwrite(str(frames / "000.png"), render(camera, patches, rng=np.random.default_rng(0)))
        return {"name": "overhead", "device": str(frames / "%03d.png"), "calibration": str(calibration)}
