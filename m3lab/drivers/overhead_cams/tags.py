"""tag36h11 markers in the official convention, whichever detector finds them.

The official AprilTag images (AprilRobotics/apriltag-imgs, 10×10 px: a white ring around an
8×8-cell black square) set the convention: corner 0 is the image's top-left, then top-right,
bottom-right, bottom-left, and the tag's x axis runs from top-left to top-right. The tag's own
frame has its origin at the centre, x to the right, y up and z out of the printed face, so a tag
lying face up on the floor has z up like the floor frame. Its size is the black square's edge.

OpenCV 5.1's `DICT_APRILTAG_36h11` holds every tag rotated by 180°: it decodes the right id but
its corner 0 is the official image's bottom-right. `OPENCV_TO_OFFICIAL` undoes that, and a test
on the official images pins it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration
from m3lab.drivers.overhead_cams.edges import refine_corners

#: Official corner k is OpenCV's corner OPENCV_TO_OFFICIAL[k] (a 180° turn: two steps round).
OPENCV_TO_OFFICIAL = (2, 3, 0, 1)
#: Cells across an official image: 6 data + 2 black border + 2 white ring.
TAG_CELLS = 10
#: Cells across the black square whose edge is the tag size.
BLACK_CELLS = 8


def dictionary() -> cv2.aruco.Dictionary:
    return cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)


def official_tag_image(tag_id: int) -> np.ndarray:
    """The official 10×10 uint8 image of a tag, built from OpenCV's dictionary turned by 180°."""
    black_square = cv2.aruco.generateImageMarker(dictionary(), tag_id, BLACK_CELLS, borderBits=1)
    return cv2.copyMakeBorder(np.rot90(black_square, 2), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=255)


def tag_corners_local(size: float) -> np.ndarray:
    """The black square's corners in the tag frame, official order TL, TR, BR, BL (4×3).

    This is also the order `SOLVEPNP_IPPE_SQUARE` asks for.
    """
    h = size / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass(frozen=True)
class TagDetection:
    """One tag found in one image: its id and its corners (pixels, official order TL, TR, BR, BL)."""

    tag_id: int
    corners: np.ndarray  # 4×2 float64, distorted pixel coordinates


#: Corner refinements: "edges" (OpenCV's contour corners, then straight-edge line fits), or OpenCV's own.
REFINEMENTS = {
    "edges": cv2.aruco.CORNER_REFINE_NONE,
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}


class TagDetector:
    """OpenCV's ArucoDetector on tag36h11, corners refined by fitting the tag's straight edges.

    Chosen over pupil-apriltags because it is about three times faster here at 1280×720, within
    the frame budget, and with the edge refinement as accurate (see `bench/bench_overhead.py`).
    """

    def __init__(self, refine: str = "edges") -> None:
        params = cv2.aruco.DetectorParameters()
        self._edges = refine == "edges"
        # Two adaptive-threshold windows (13 and 23 px) instead of OpenCV's default three (3, 13,
        # 23): the 3 px window only adds noise candidates and took two thirds of the time here.
        params.adaptiveThreshWinSizeMin = 13
        params.adaptiveThreshWinSizeMax = 23
        params.adaptiveThreshWinSizeStep = 10
        if refine not in REFINEMENTS:
            raise ValueError(f"unknown corner refinement {refine!r}; expected one of {sorted(REFINEMENTS)}")
        params.cornerRefinementMethod = REFINEMENTS[refine]
        self._detector = cv2.aruco.ArucoDetector(dictionary(), params)

    def detect(self, image: np.ndarray, camera: CameraCalibration | None = None) -> list[TagDetection]:
        """The tags in an image, corners in the official order; give the camera to fit its edges undistorted."""
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _rejected = self._detector.detectMarkers(gray)
        if ids is None or len(ids) == 0:  # OpenCV 5 gives an empty array, not None, on some images without tags
            return []
        official = np.array([c.reshape(4, 2)[list(OPENCV_TO_OFFICIAL)] for c in corners], np.float64)
        if self._edges:
            lens = (camera.camera_matrix, camera.dist_coeffs) if camera is not None else None
            official = refine_corners(gray, official, lens)
        found = [TagDetection(int(i), c) for c, i in zip(official, ids.ravel())]
        return sorted(found, key=lambda d: d.tag_id)
