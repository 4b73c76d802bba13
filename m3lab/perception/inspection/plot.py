"""A picture of an inspection: each view's depth image with S_a's tiles, as the virtual Kinect
sees them at the ICP pose, coloured by their state."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.perception.inspection.classify import TileState
from m3lab.perception.inspection.pipeline import ViewInspection
from m3lab.perception.inspection.virtual import VirtualStructure

COLOURS = {TileState.PRESENT: (60, 180, 60), TileState.MISSING: (40, 40, 230), TileState.OCCLUDED: (0, 200, 230)}  # BGR


def view_image(depth_m: np.ndarray, view: ViewInspection, virtual: VirtualStructure, calibration: KinectCalibration) -> np.ndarray:
    finite = np.isfinite(depth_m)
    lo, hi = (np.percentile(depth_m[finite], [2, 98]) if finite.any() else (0.0, 1.0))
    grey = np.clip((np.nan_to_num(depth_m, nan=hi) - lo) / max(hi - lo, 1e-6), 0, 1)
    image = cv2.cvtColor(((1 - grey) * 200 + 30).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    tiles = virtual.cast(view.T_icp, calibration.intrinsics("depth"))["tile_ids"]
    for tile, state in view.states.items():
        mask = tiles == tile
        if not mask.any():
            continue
        image[mask] = (0.45 * image[mask] + 0.55 * np.array(COLOURS[state])).astype(np.uint8)
        ys, xs = np.nonzero(mask)
        cv2.putText(image, str(tile), (int(xs.mean()) - 6, int(ys.mean()) + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
    return image


def save_inspection_plot(path: str | Path, depths: Sequence[np.ndarray], views: Sequence[ViewInspection],
                         virtual: VirtualStructure, calibration: KinectCalibration | None = None) -> None:
    cal = calibration or KinectCalibration()
    images = [view_image(d, v, virtual, cal) for d, v in zip(depths, views)]
    for k, image in enumerate(images):
        cv2.putText(image, f"view {k}", (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2)
    columns = min(3, len(images))
    while len(images) % columns:
        images.append(np.zeros_like(images[0]))
    rows = [np.hstack(images[i:i + columns]) for i in range(0, len(images), columns)]
    grid = np.vstack(rows)
    legend = np.full((36, grid.shape[1], 3), 255, np.uint8)
    x = 10
    for state, colour in COLOURS.items():
        cv2.rectangle(legend, (x, 8), (x + 20, 28), colour, -1)
        cv2.putText(legend, state.value, (x + 26, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1)
        x += 160
    if not cv2.imwrite(str(path), np.vstack([grid, legend])):
        from m3lab.errors import ConfigError

        raise ConfigError(f"--plot {path}: cannot write the image (does the folder exist, is it .png?)")
