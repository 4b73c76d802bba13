"""Tag detection on a hard rendered set (issue 15): m3lab's TagDetector beside AprilTag 3 itself.

    .venv/bin/python bench/bench_tags_hard.py [--frames N] [--quick] [--json]

Each frame (generated here, nothing is stored): the figures' camera (1280x720, fx = fy =
1000 px, k1 = -0.1) 2.5 m up, tilted 20-40 degrees about a random horizontal axis (strong
perspective toward the image's corners), 12 tags of random ids (0-586) each 10 to 25 px across,
placed anywhere in the image with their corners and a margin inside it, at random yaw; then
one or more of: Gaussian blur (sigma 0.8-1.6 px), defocus (a disc of radius 1-2.5 px), JPEG
(quality 25-70), uneven light (a gain falling 0.35-1.0 across the frame), glare (a saturated
bright blob), low contrast (the grey range squeezed to 25-50 %), and noise (sigma 2-5).

Scored against the rendered truth: recall (tags found with the right id), wrong ids (an id not
in the frame, or one reported more than 3 px from its tag), and the corner error of the found
tags (px, p50 / p95 / max). Detectors: m3lab's TagDetector with each backend, and the
reference, pupil-apriltags with quad_decimate = 1 (its corners moved by -0.5 px to OpenCV's
pixel convention).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from m3lab.drivers.overhead_cams.pose import rays_in_camera  # noqa: E402
from m3lab.drivers.overhead_cams.tags import TagDetector, official_tag_image  # noqa: E402
from m3lab.perception.render_overhead import floor_pose, overhead_camera, render, tag_patch, true_tag_corners  # noqa: E402

K = np.array([[1000.0, 0, 640], [0, 1000, 360], [0, 0, 1]])
DIST = np.array([-0.1, 0, 0, 0, 0.0])
SIZE = (1280, 720)
TAGS_PER_FRAME = 12
DEGRADATIONS = ("blur", "defocus", "jpeg", "uneven", "glare", "contrast", "noise")


def floor_point(camera, pixel: np.ndarray) -> np.ndarray:
    """Where a pixel's ray meets the floor (z = 0)."""
    ray = rays_in_camera(np.asarray(pixel, float).reshape(1, 2), camera)[0]
    T = camera.require_pose()
    direction = T[:3, :3] @ ray
    s = -T[2, 3] / direction[2]
    return T[:3, 3] + s * direction


def degrade(image: np.ndarray, kinds: list[str], rng: np.random.Generator) -> np.ndarray:
    out = image.astype(np.float32)
    h, w = out.shape
    if "contrast" in kinds:
        out = out.mean() + (out - out.mean()) * rng.uniform(0.25, 0.5)
    if "uneven" in kinds:
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        a = rng.uniform(0, 2 * np.pi)
        t = ((xx - w / 2) * np.cos(a) + (yy - h / 2) * np.sin(a)) / (0.5 * np.hypot(w, h))
        low = rng.uniform(0.35, 0.7)
        out *= low + (1 - low) * (t + 1) / 2
    if "glare" in kinds:
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        cx, cy, r = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(40, 160)
        out += rng.uniform(150, 400) * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * r * r))
    if "defocus" in kinds:
        radius = rng.uniform(1.0, 2.5)
        size = int(np.ceil(radius)) * 2 + 1
        yy, xx = np.mgrid[:size, :size] - size // 2
        disc = (xx**2 + yy**2 <= radius**2).astype(np.float32)
        out = cv2.filter2D(out, -1, disc / disc.sum())
    if "noise" in kinds:
        out += rng.normal(0, rng.uniform(2, 5), out.shape).astype(np.float32)
    out = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    if "jpeg" in kinds:
        ok, data = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(25, 71))])
        out = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)
    return out


def hard_frame(seed: int) -> tuple[np.ndarray, dict[int, np.ndarray], list[str]]:
    """One frame of the hard set: (image, {tag id: true corners TL, TR, BR, BL in px}, degradations)."""
    rng = np.random.default_rng(seed)
    camera = overhead_camera(K, DIST, SIZE, (0.0, 0.0, 2.5), np.radians(rng.uniform(20, 40)), rng.uniform(0, 2 * np.pi))
    ids = rng.choice(587, TAGS_PER_FRAME, replace=False)
    patches, truths, centres = [], {}, []
    for tag_id in ids:
        for _ in range(200):
            pixel = rng.uniform((40, 40), (SIZE[0] - 40, SIZE[1] - 40))
            if all(np.hypot(*(pixel - c)) > 70 for c in centres):
                break
        centres.append(pixel)
        where = floor_point(camera, pixel)
        T = floor_pose(where[0], where[1], rng.uniform(-np.pi, np.pi))
        unit = true_tag_corners(camera, T, 1.0)  # px per metre of tag here
        across = np.mean(np.linalg.norm(unit - np.roll(unit, -1, axis=0), axis=1))
        size = rng.uniform(10, 25) / across
        patches.append(tag_patch(official_tag_image(int(tag_id)), size, T))
        truths[int(tag_id)] = true_tag_corners(camera, T, size)
    kinds = [k for k in DEGRADATIONS if rng.random() < 0.45] or [str(rng.choice(DEGRADATIONS))]
    blur = rng.uniform(0.8, 1.6) if "blur" in kinds else 0.5
    image = render(camera, patches, blur_sigma=blur, noise_sigma=1.0, rng=rng)
    return degrade(image, kinds, rng), truths, kinds


class Reference:
    """pupil-apriltags as a user runs it (quad_decimate = 1), in OpenCV's pixel convention."""

    def __init__(self) -> None:
        import pupil_apriltags

        from m3lab.drivers.overhead_cams.tags import kept_apriltag_detector

        self.detector = kept_apriltag_detector(pupil_apriltags, families="tag36h11", quad_decimate=1.0)

    def __call__(self, image: np.ndarray) -> dict[int, np.ndarray]:
        return {int(d.tag_id): d.corners[[3, 2, 1, 0]] - 0.5 for d in self.detector.detect(image)}


def m3lab_detector(backend: str, refine: str = "edges"):
    detector = TagDetector(refine=refine, backend=backend)
    return lambda image: {d.tag_id: d.corners for d in detector.detect(image)}


def score(detect, frames) -> dict:
    found = wrong = total = 0
    errors, times = [], []
    for image, truths, _ in frames:
        t0 = time.process_time()
        got = detect(image)
        times.append(time.process_time() - t0)
        total += len(truths)
        for tag_id, corners in got.items():
            truth = truths.get(tag_id)
            if truth is None or np.linalg.norm(corners.mean(axis=0) - truth.mean(axis=0)) > 3.0:
                wrong += 1
                continue
            found += 1
            errors += list(np.linalg.norm(corners - truth, axis=1))
    pct = (lambda q: float(np.percentile(errors, q)) if errors else float("nan"))
    return {"tags": total, "found": found, "recall": found / max(total, 1), "wrong_ids": wrong,
            "corner_error_px": {"p50": pct(50), "p95": pct(95), "max": max(errors, default=float("nan"))},
            "cpu_ms_per_frame_median": float(np.median(times)) * 1000}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--quick", action="store_true", help="15 frames")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    count = 15 if args.quick else args.frames
    frames = [hard_frame(seed) for seed in range(count)]
    detectors = {"pupil-apriltags (reference, quad_decimate=1)": Reference(),
                 "m3lab TagDetector(backend='apriltag')": m3lab_detector("apriltag"),
                 "m3lab TagDetector(backend='both')": m3lab_detector("both"),
                 "m3lab TagDetector(backend='opencv')": m3lab_detector("opencv")}
    results = {name: score(detect, frames) for name, detect in detectors.items()}
    by_kind = {}
    for kind in DEGRADATIONS:
        subset = [f for f in frames if kind in f[2]]
        if subset:
            by_kind[kind] = {name: score(detect, subset)["recall"] for name, detect in detectors.items()}
    if args.json:
        print(json.dumps({"frames": count, "detectors": results, "recall_by_degradation": by_kind}, indent=2))
        return 0
    print(f"Hard tag set: {count} frames x {TAGS_PER_FRAME} tags of 10-25 px (load average {os.getloadavg()[0]:.1f})")
    print(f"{'detector':48s} {'found':>11s} {'recall':>7s} {'wrong ids':>9s} {'corner err p50/p95/max px':>27s} {'CPU ms/frame':>13s}")
    for name, r in results.items():
        e = r["corner_error_px"]
        print(f"{name:48s} {r['found']:>5d}/{r['tags']:<5d} {r['recall']:>7.3f} {r['wrong_ids']:>9d}"
              f" {e['p50']:>9.3f} {e['p95']:>7.3f} {e['max']:>8.3f} {r['cpu_ms_per_frame_median']:>13.1f}")
    print("recall by degradation (frames with it):")
    for kind, row in by_kind.items():
        print(f"  {kind:9s} " + "  ".join(f"{v:.3f}" for v in row.values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
