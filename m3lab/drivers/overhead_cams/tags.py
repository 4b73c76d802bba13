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

import functools
import threading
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


#: AprilTag 3's corners are refined by the edge fit only on tags at least this many px across.
EDGE_FIT_MIN_PX = 24.0
#: Detectors: OpenCV's ArucoDetector, AprilTag 3 itself (pupil-apriltags, quad_decimate = 1), or both.
BACKENDS = ("opencv", "apriltag", "both")


class TagDetector:
    """tag36h11 corners in the official order and OpenCV's pixel convention (pixel centres at
    integers), refined by fitting the tag's straight edges.

    `backend`: "opencv" (OpenCV's ArucoDetector: fast, misses small and degraded tags),
    "apriltag" (the reference AprilTag 3 library through pupil-apriltags, full resolution) or
    "both" (AprilTag 3's tags, then OpenCV's for any id it did not report). The figures of
    `bench/bench_tags_hard.py` chose the default.

    `refine`: "edges" (the default: line fits to the black square's outer edges), "none", or
    OpenCV's own "subpix", "contour" or "apriltag" (opencv backend only). AprilTag's corners
    (pupil-apriltags', and OpenCV's with CORNER_REFINE_APRILTAG) put the first pixel's centre at
    (0.5, 0.5); they are moved by -0.5 px so that every refinement agrees.
    """

    def __init__(self, refine: str = "edges", backend: str = "apriltag") -> None:
        if refine not in REFINEMENTS:
            raise ValueError(f"unknown corner refinement {refine!r}; expected one of {sorted(REFINEMENTS)}")
        if backend not in BACKENDS:
            raise ValueError(f"unknown tag detector {backend!r}; expected one of {', '.join(BACKENDS)}")
        if backend != "opencv" and refine not in ("edges", "none"):
            raise ValueError(f"corner refinement {refine!r} is OpenCV's own: use backend='opencv'")
        self._edges = refine == "edges"
        self._half_pixel = 0.5 if refine == "apriltag" else 0.0
        self._opencv = self._apriltag = None
        if backend in ("opencv", "both"):
            params = cv2.aruco.DetectorParameters()
            # Adaptive-threshold windows of 7, 15 and 23 px instead of OpenCV's default 3, 13 and 23:
            # the 3 px window only adds noise candidates and took two thirds of the time here; 13 and
            # 23 alone lost a 20 px tag near an overhead camera's edge for minutes (a demo robot's
            # deadman stopped it at its far cache). Hard set, 15 frames: 50 of 180 found against 43,
            # corner error p95 0.66 px against 1.37, 0 wrong ids, the same 6.6 ms a frame.
            params.adaptiveThreshWinSizeMin = 7
            params.adaptiveThreshWinSizeMax = 23
            params.adaptiveThreshWinSizeStep = 8
            params.cornerRefinementMethod = REFINEMENTS[refine]
            self._opencv = cv2.aruco.ArucoDetector(dictionary(), params)
        if backend in ("apriltag", "both"):
            self._apriltag = _apriltag_detector()

    def detect(self, image: np.ndarray, camera: CameraCalibration | None = None,
               near: dict[int, tuple[float, float]] | None = None) -> list[TagDetection]:
        """The tags in an image, corners in the official order; give the camera to fit its edges undistorted.

        `near`: tag id -> the pixel where that tag is expected (where it was last seen). A tag this
        pass did not find is looked for again with AprilTag 3 in a box about that pixel
        (NEAR_BOX_PX): the reference detector's recall on small tags for a few milliseconds, where
        the whole frame would take a hundred."""
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        gray = np.ascontiguousarray(gray, dtype=np.uint8)
        found: dict[int, np.ndarray] = {}
        opencv_ids: set[int] = set()
        if self._apriltag is not None:
            with _APRILTAG_LOCK:  # one detector per process (see _apriltag_detector)
                reference = self._apriltag.detect(gray)
            for d in reference:
                found.setdefault(int(d.tag_id), _official_corners(d))
        if self._opencv is not None:
            corners, ids, _rejected = self._opencv.detectMarkers(gray)
            if ids is not None:  # OpenCV 5 gives an empty array, not None, on some images without tags
                for c, i in zip(corners, ids.ravel()):
                    if int(i) not in found:
                        found[int(i)] = c.reshape(4, 2)[list(OPENCV_TO_OFFICIAL)].astype(np.float64) - self._half_pixel
                        opencv_ids.add(int(i))
        for tag_id, (u, v) in (near or {}).items():
            if tag_id not in found:
                corners = _apriltag_near(gray, tag_id, u, v)
                if corners is not None:
                    found[tag_id] = corners
        if not found:
            return []
        ids = sorted(found)
        official = np.array([found[i] for i in ids])
        if self._edges:
            side = np.linalg.norm(official - np.roll(official, -1, axis=1), axis=2).mean(axis=1)
            # AprilTag's own quad fit is the better one on small tags (hard set: corner error p95
            # 0.53 px against 0.60 px refined); OpenCV's corners always need the fit
            fit = np.array([i in opencv_ids or side[k] >= EDGE_FIT_MIN_PX for k, i in enumerate(ids)])
            if fit.any():
                lens = (camera.camera_matrix, camera.dist_coeffs) if camera is not None else None
                official[fit] = refine_corners(gray, official[fit], lens)
        return [TagDetection(i, c) for i, c in zip(ids, official)]


#: the box (px, each way from the expected pixel) a missed tag is looked for in again
NEAR_BOX_PX = 48


def _apriltag_near(gray: np.ndarray, tag_id: int, u: float, v: float) -> np.ndarray | None:
    """Tag `tag_id`'s corners (official order, OpenCV's pixel convention) if AprilTag 3 finds it in
    the box about (u, v); None when the box is off the image or the tag is not in it."""
    h, w = gray.shape
    x0, y0 = max(0, int(u) - NEAR_BOX_PX), max(0, int(v) - NEAR_BOX_PX)
    x1, y1 = min(w, int(u) + NEAR_BOX_PX), min(h, int(v) + NEAR_BOX_PX)
    if x1 - x0 < 16 or y1 - y0 < 16:
        return None
    crop = np.ascontiguousarray(gray[y0:y1, x0:x1])
    with _APRILTAG_LOCK:
        found = _apriltag_detector().detect(crop)
    for d in found:
        if int(d.tag_id) == tag_id:
            return _official_corners(d) + np.array([x0, y0])
    return None


def _official_corners(detection) -> np.ndarray:  # type: ignore[no-untyped-def]  # a pupil_apriltags Detection
    """AprilTag 3's corners (BL, BR, TR, TL, pixel centres at 0.5) in the official order and
    OpenCV's pixel convention."""
    return np.asarray(detection.corners, np.float64)[[3, 2, 1, 0]] - 0.5


@functools.cache
def _apriltag_detector():
    """AprilTag 3's detector at full resolution (quad_decimate = 1: small tags are the hard ones).

    One per process, never destroyed: pupil-apriltags' `Detector.__del__` crashed the test
    process with a segmentation fault (in `apriltag_detector_destroy`) when detectors were made
    and collected one after another. Its memory goes back to the system at exit. A detector is
    not shared between threads at once (`detect` holds `_APRILTAG_LOCK`).
    """
    try:
        import pupil_apriltags
    except ImportError:
        from m3lab.errors import ConfigError

        raise ConfigError("the AprilTag 3 detector needs pupil-apriltags: pip install m3lab "
                          "(or use TagDetector(backend='opencv'))") from None

    return kept_apriltag_detector(pupil_apriltags, families="tag36h11", quad_decimate=1.0, refine_edges=True,
                                  decode_sharpening=0.25)


def kept_apriltag_detector(pupil_apriltags, **options):  # type: ignore[no-untyped-def]
    """A pupil-apriltags Detector that is never destroyed (its `__del__` can segfault the process,
    see _apriltag_detector): for every other user of the library in this project (benches, tests)."""

    class KeptDetector(pupil_apriltags.Detector):
        def __del__(self) -> None:  # never destroyed
            pass

    return KeptDetector(**options)


_APRILTAG_LOCK = threading.Lock()
