"""Overhead cameras benchmark: the figures of issue 4 on rendered frames.

    .venv/bin/python bench/bench_overhead.py [--quick] [--frames N] [--seeds N]

Frames are rendered from the official tag36h11 images (../shared/tags; the same images are
rebuilt from OpenCV's dictionary when that folder is absent) with the issue's camera: 1280×720,
fx = fy = 1000 px, principal point at the centre, k1 = −0.1 (known from the calibration),
2.5 m above the floor, tilted 0–10° about a random horizontal axis; tags of 10 cm edge (≈40 px)
placed uniformly over the view with uniform yaw; Gaussian blur σ = 0.8 px, noise σ = 2 grey levels.

Prints:
1. localization error of plane intersection and of free PnP (IPPE_SQUARE): p50, p95, max;
2. corner accuracy and time of OpenCV's ArucoDetector (each refinement) and pupil-apriltags;
3. the time of detection + pose (+ the size check) for every tag in a frame (median), against 33 ms / 3;
4. intrinsic calibration on 20 rendered ChArUco views (coverage ≥ 60 %): fx, fy, cx, cy errors.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from m3lab.calibration.boards import parse_board  # noqa: E402
from m3lab.calibration.intrinsics import calibrate_intrinsics, coverage  # noqa: E402
from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration  # noqa: E402
from m3lab.drivers.overhead_cams.pose import intersect_floor_plane, tag_floor_pose, wrap_angle  # noqa: E402
from m3lab.drivers.overhead_cams.robots import TagSpec, observe  # noqa: E402
from m3lab.drivers.overhead_cams.tags import OPENCV_TO_OFFICIAL, TagDetector, dictionary, official_tag_image  # noqa: E402
from m3lab.perception.render_overhead import (  # noqa: E402
    board_patch, board_view_poses, floor_pose, overhead_camera, render, tag_patch, true_tag_corners,
)

K = np.array([[1000.0, 0, 640], [0, 1000, 360], [0, 0, 1]])
DIST = np.array([-0.1, 0, 0, 0, 0.0])
SIZE = (1280, 720)
TAG = 0.10
TAGS_PER_FRAME = 12
BUDGET_MS = 33.0 / 3


def official_images() -> tuple[dict[int, np.ndarray], str]:
    folder = REPO.parent / "shared" / "tags"
    images = {int(p.stem.split("_")[-1]): cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(folder.glob("tag36_11_*.png"))}
    if images:
        return images, f"official images from {folder}"
    return {i: official_tag_image(i) for i in range(16)}, "images rebuilt from OpenCV's dictionary (../shared/tags absent)"


def scene(rng: np.random.Generator, images: dict[int, np.ndarray], tag: float = TAG, count: int = TAGS_PER_FRAME):
    camera = overhead_camera(K, DIST, SIZE, (0.0, 0.0, 2.5), np.radians(rng.uniform(0, 10)), rng.uniform(0, 2 * np.pi))
    poses: dict[int, np.ndarray] = {}
    ids = iter(rng.permutation(sorted(images)))
    while len(poses) < count:
        px = rng.uniform([400 * tag, 400 * tag], [SIZE[0] - 400 * tag, SIZE[1] - 400 * tag])
        x, y, _ = intersect_floor_plane(px[None], camera, 0.0)[0]
        if all(np.hypot(x - T[0, 3], y - T[1, 3]) > 2.2 * tag for T in poses.values()):
            poses[int(next(ids))] = floor_pose(x, y, rng.uniform(-np.pi, np.pi))
    image = render(camera, [tag_patch(images[i], tag, T) for i, T in poses.items()], rng=rng)
    return camera, poses, image


def pct(values, q) -> float:
    return float(np.percentile(values, q)) if len(values) else float("nan")


def median_ms(fn, repeats: int = 5, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        t = clock()
        fn()
        times.append(clock() - t)
    return float(np.median(times) * 1000)


class OpenCVRaw:
    """OpenCV's detector with one of its own refinements, corners put in the official order."""

    def __init__(self, refine: int) -> None:
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = refine
        params.adaptiveThreshWinSizeMin, params.adaptiveThreshWinSizeMax, params.adaptiveThreshWinSizeStep = 13, 23, 10
        self.detector = cv2.aruco.ArucoDetector(dictionary(), params)

    def __call__(self, image, camera=None):
        corners, ids, _ = self.detector.detectMarkers(image)
        if ids is None:
            return {}
        return {int(i): c.reshape(4, 2)[list(OPENCV_TO_OFFICIAL)].astype(float) for c, i in zip(corners, ids.ravel())}


class Pupil:
    """pupil-apriltags (AprilTag 3): corners BL, BR, TR, TL, with the first pixel's centre at (0.5, 0.5)."""

    def __init__(self) -> None:
        import pupil_apriltags

        from m3lab.drivers.overhead_cams.tags import kept_apriltag_detector

        self.detector = kept_apriltag_detector(pupil_apriltags, families="tag36h11")

    def __call__(self, image, camera=None):
        return {int(d.tag_id): d.corners[[3, 2, 1, 0]] - 0.5 for d in self.detector.detect(image)}


def detector_stats(detect, compared) -> tuple[int, int, float, float, float, float]:
    """(found, tags, RMS corner error px, mean radial error px, p95 px, median CPU ms per frame)."""
    errs, radial, found = [], [], 0
    for camera, image, truths in compared:
        got = detect(image, camera)
        for tag_id, truth in truths.items():
            if tag_id not in got:
                continue
            found += 1
            e = got[tag_id] - truth
            out = (truth - truth.mean(axis=0)) / np.linalg.norm(truth - truth.mean(axis=0), axis=1, keepdims=True)
            errs += list(np.linalg.norm(e, axis=1))
            radial += list(np.sum(e * out, axis=1))
    ms = float(np.median([median_ms(lambda: detect(im, cam), 3, time.process_time) for cam, im, _ in compared]))
    n_tags = sum(len(t) for _, _, t in compared)
    return found, n_tags, float(np.sqrt(np.mean(np.square(errs)))), float(np.mean(radial)), pct(errs, 95), ms


def print_detector_row(name: str, stats: tuple) -> None:
    found, n_tags, rms, bias, p95, ms = stats
    print(f"   {name:<30} {found:>3}/{n_tags:<3} {rms:8.3f} {bias:15.3f} {p95:8.3f} {ms:10.2f}")


def _pupil_child(conn, compared) -> None:
    conn.send(detector_stats(Pupil(), compared))
    conn.close()


def pupil_stats(compared) -> tuple | str | None:
    """pupil-apriltags measured in a fresh child process, since it crashed this one (a segfault
    in its destructor, at random) when run in it; returns None when it is not installed."""
    try:
        import pupil_apriltags  # noqa: F401
    except ImportError:
        return None
    ctx = multiprocessing.get_context("spawn")
    parent, child = ctx.Pipe()
    process = ctx.Process(target=_pupil_child, args=(child, compared))
    process.start()
    child.close()  # so that a crash of the child ends recv() instead of blocking it
    try:
        stats = parent.recv()
    except EOFError:
        stats = f"crashed (exit code {process.exitcode})"
    process.join()
    return stats


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames and seeds (about a minute)")
    parser.add_argument("--frames", type=int, help="localization frames (default 40, quick 10)")
    parser.add_argument("--seeds", type=int, help="intrinsic calibration seeds (default 5, quick 2)")
    args = parser.parse_args()
    n_frames = args.frames or (10 if args.quick else 40)
    n_seeds = args.seeds or (2 if args.quick else 5)
    images, source = official_images()
    print(f"tags: {source}; OpenCV {cv2.__version__}")

    rng = np.random.default_rng(2026)
    frames = [scene(rng, images) for _ in range(n_frames)]
    detector = TagDetector()  # the default: AprilTag 3 (pupil-apriltags), edges refined
    opencv_detector = TagDetector(backend="opencv")

    # 1. localization error
    errors = {"plane": ([], []), "pnp": ([], [])}
    seen = total = 0
    for camera, poses, image in frames:
        found = {d.tag_id: d for d in detector.detect(image, camera)}
        total += len(poses)
        seen += len(set(found) & set(poses))
        for tag_id, T in poses.items():
            if tag_id not in found:
                continue
            for method, (pos, yaw) in errors.items():
                p = tag_floor_pose(found[tag_id], camera, TAG, 0.0, method)
                pos.append(np.hypot(p.x - T[0, 3], p.y - T[1, 3]) * 1000)
                yaw.append(abs(np.degrees(wrap_angle(p.yaw - np.arctan2(T[1, 0], T[0, 0])))))
    print(f"\n1. localization over {n_frames} frames, {total} tags, {seen} detected ({seen / total:.1%})")
    print(f"   {'method':<8} {'pos p50 mm':>10} {'pos p95 mm':>10} {'pos max mm':>10} {'yaw p50 °':>10} {'yaw p95 °':>10} {'yaw max °':>10}")
    for method, (pos, yaw) in errors.items():
        print(f"   {method:<8} {pct(pos, 50):10.3f} {pct(pos, 95):10.3f} {max(pos):10.3f} {pct(yaw, 50):10.4f} {pct(yaw, 95):10.4f} {max(yaw):10.4f}")
    print("   figure: p95 <= 5 mm and <= 0.5°")

    # 2. detectors: corner accuracy and time
    candidates = {
        "opencv none": OpenCVRaw(cv2.aruco.CORNER_REFINE_NONE),
        "opencv subpix": OpenCVRaw(cv2.aruco.CORNER_REFINE_SUBPIX),
        "opencv contour": OpenCVRaw(cv2.aruco.CORNER_REFINE_CONTOUR),
        "opencv apriltag": OpenCVRaw(cv2.aruco.CORNER_REFINE_APRILTAG),
        "m3lab opencv: + edge fit": lambda im, cam: {d.tag_id: d.corners for d in opencv_detector.detect(im)},
        "m3lab opencv: + undist. edge fit": lambda im, cam: {d.tag_id: d.corners for d in opencv_detector.detect(im, cam)},
        "m3lab apriltag: + edge fit": lambda im, cam: {d.tag_id: d.corners for d in detector.detect(im)},
        "m3lab apriltag: + undist. edge fit": lambda im, cam: {d.tag_id: d.corners for d in detector.detect(im, cam)},
    }
    compared = [
        (camera, image, {i: true_tag_corners(camera, T, TAG) for i, T in poses.items()})
        for camera, poses, image in frames[: max(3, n_frames // 4)]
    ]
    print(f"\n2. detectors on {len(compared)} frames: corner error against the rendered truth, time per frame")
    print(f"   {'detector':<30} {'found':>6} {'RMS px':>8} {'radial bias px':>15} {'p95 px':>8} {'CPU ms':>10}")
    for name, detect in candidates.items():
        print_detector_row(name, detector_stats(detect, compared))
    pupil = pupil_stats(compared)
    if pupil is None:
        print("   (pupil-apriltags not installed: pip install '.[bench]')")
    elif isinstance(pupil, str):
        print(f"   {'pupil-apriltags':<30} {pupil}")
    else:
        print_detector_row("pupil-apriltags", pupil)

    # 3. time of detection + pose for every tag in a frame
    def frame_work(camera, image):
        observe([image], [camera], TagSpec(TAG, 0.0), detector, "plane")  # what localize runs per frame

    load = os.getloadavg()[0]
    wall = [median_ms(lambda: frame_work(c, im), 5) for c, _, im in frames]
    cpu = [median_ms(lambda: frame_work(c, im), 5, time.process_time) for c, _, im in frames]
    print(f"\n3. detection + plane pose of all {TAGS_PER_FRAME} tags per 1280x720 frame, over {len(frames)} frames "
          f"(budget {BUDGET_MS:.1f} ms; load average {load:.1f} on {os.cpu_count()} CPUs):")
    for name, times in (("wall clock", wall), ("CPU time (all threads)", cpu)):
        verdict = "met" if np.median(times) <= BUDGET_MS else "NOT met"
        print(f"   {name:<24} median {np.median(times):6.2f} ms (min {min(times):.2f}, max {max(times):.2f}) -> {verdict}")
    if load > (os.cpu_count() or 1):
        print("   (the machine is busier than its CPU count: wall-clock times are inflated; the CPU time is the cost)")

    # 4. intrinsic calibration on 20 board views
    spec = "charuco:7x5:0.04:0.03"
    board = parse_board(spec)
    texture = board.image(120, 0.5)
    width, height = texture.shape[1] / 120 * board.square, texture.shape[0] / 120 * board.square
    camera = CameraCalibration(SIZE, K, DIST, np.eye(4))
    rel = []
    covers = []
    rms = []
    for seed in range(n_seeds):
        for attempt in range(20):  # redraw the 20 views until they cover at least 60 % of the image
            vrng = np.random.default_rng([seed, attempt])
            poses = board_view_poses(camera, width, height, 20, vrng)
            views = [(f"v{k}", render(camera, [board_patch(texture, width, height, T)], rng=vrng)) for k, T in enumerate(poses)]
            detections = [d for d in (board.detect(im) for _, im in views) if d is not None]
            if coverage(detections, SIZE) >= 0.6:
                break
        result = calibrate_intrinsics(views, board)
        Kc = result.calibration.camera_matrix
        rel.append([abs(Kc[0, 0] / K[0, 0] - 1), abs(Kc[1, 1] / K[1, 1] - 1), abs(Kc[0, 2] / K[0, 2] - 1), abs(Kc[1, 2] / K[1, 2] - 1)])
        covers.append(result.coverage)
        rms.append(result.rms_px)
    rel = np.array(rel) * 100
    print(f"\n4. intrinsic calibration, {spec}, 20 views, {n_seeds} seeds (coverage {min(covers):.0%}-{max(covers):.0%}, "
          f"RMS {np.mean(rms):.3f} px): relative error %, mean [min, max]")
    for k, name in enumerate(["fx", "fy", "cx", "cy"]):
        print(f"   {name}: {rel[:, k].mean():.3f} [{rel[:, k].min():.3f}, {rel[:, k].max():.3f}]")
    print("   figure: within 0.5 %")

    # 5. other tag sizes, same camera model (not a figure of the issue: where the method holds)
    print(f"\n5. plane intersection for other tag sizes ({max(2, n_frames // 10)} frames each; 12 tags a frame, 5 for the big ones)")
    print(f"   {'tag':>6} {'≈px':>5} {'detected':>9} {'pos p95 mm':>10} {'yaw p95 °':>10}")
    for size in (0.05, 0.075, 0.1, 0.2, 0.3):
        srng = np.random.default_rng(7)
        pos, yaw, seen, total = [], [], 0, 0
        for _ in range(max(2, n_frames // 10)):
            camera, poses, image = scene(srng, images, size, TAGS_PER_FRAME if size <= 0.1 else 5)
            found = {d.tag_id: d for d in detector.detect(image, camera)}
            total += len(poses)
            for tag_id, T in poses.items():
                if tag_id in found:
                    seen += 1
                    p = tag_floor_pose(found[tag_id], camera, size, 0.0)
                    pos.append(np.hypot(p.x - T[0, 3], p.y - T[1, 3]) * 1000)
                    yaw.append(abs(np.degrees(wrap_angle(p.yaw - np.arctan2(T[1, 0], T[0, 0])))))
        print(f"   {size:5.3f}m {size * 400:5.0f} {seen:>4}/{total:<4} {pct(pos, 95):10.3f} {pct(yaw, 95):10.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
