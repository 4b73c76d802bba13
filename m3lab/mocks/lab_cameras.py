"""The simulated lab's overhead cameras: each lab camera's calibration, or one made to see the lab.

A lab camera whose calibration file exists keeps it (the real lab's cameras, where they hang).
One whose file does not exist yet (examples/lab.yaml before anyone calibrated) gets a rendered
camera 2.5 m up, looking straight down: the cameras share the lab's longer side, each centred
on its part of the floor that the lab's robots, caches and structure span.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from m3lab.labconfig import LabConfig
from m3lab.world.snapshot import WorldSnapshot

HEIGHT_M = 2.5
IMAGE_SIZE = (1280, 720)
FOCAL_PX = 1000.0
MARGIN_M = 0.4


def floor_span(lab: LabConfig, snapshot: WorldSnapshot) -> tuple[float, float, float, float]:
    """x_min, y_min, x_max, y_max of everything on the lab's floor, with a margin."""
    points = [r.pose[:2] for r in snapshot.robots.values()] + [c.pose[:2] for c in snapshot.caches]
    points += [tuple(p[:2]) for p in lab.park_poses.values()] + [snapshot.structure_pose[:2]]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    return min(xs) - MARGIN_M, min(ys) - MARGIN_M, max(xs) + MARGIN_M, max(ys) + MARGIN_M


def lab_cameras(lab: LabConfig, snapshot: WorldSnapshot, folder: Path) -> dict[str, Path]:
    """Every lab camera's calibration file: its own if it exists, else one written to `folder`."""
    from m3lab.drivers.overhead_cams.calibration_file import save_calibration
    from m3lab.perception.render_overhead import overhead_camera

    missing = [c for c in lab.cameras if not c.calibration.is_file()]
    paths = {c.name: c.calibration for c in lab.cameras if c.calibration.is_file()}
    if not missing:
        return paths
    x0, y0, x1, y1 = floor_span(lab, snapshot)
    along_y = (y1 - y0) > (x1 - x0)
    w, h = IMAGE_SIZE
    K = np.array([[FOCAL_PX, 0, (w - 1) / 2], [0, FOCAL_PX, (h - 1) / 2], [0, 0, 1]])
    folder.mkdir(parents=True, exist_ok=True)
    n = len(missing)
    for k, camera in enumerate(missing):
        share = (k + 0.5) / n
        centre = ((x0 + x1) / 2, y0 + share * (y1 - y0)) if along_y else (x0 + share * (x1 - x0), (y0 + y1) / 2)
        calibration = overhead_camera(K, np.zeros(5), IMAGE_SIZE, (*centre, HEIGHT_M))
        path = folder / f"{camera.name}.yaml"
        save_calibration(path, calibration, f"camera {camera.name} of the simulated lab of {lab.path} (m3lab fake lab)")
        paths[camera.name] = path
    return paths
