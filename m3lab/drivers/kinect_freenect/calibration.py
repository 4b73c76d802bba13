"""The Kinect's calibration file: the raw-disparity-to-metres model and each mode's intrinsics.

Defaults are the widely used public Kinect v1 values, so an uncalibrated Kinect still gives
sensible point clouds:

- depth camera (11-bit raw and DEPTH_MM frames): Nicolas Burrus's calibration,
  fx 594.21, fy 591.04, cx 339.31, cy 242.74;
- RGB camera: Burrus's RGB calibration, fx 529.22, fy 525.56, cx 328.94, cy 267.48;
- registered depth (DEPTH_REGISTERED, aligned to the RGB image by libfreenect): libfreenect's
  own `freenect_camera_to_world` model, f = reference_distance / (2 * reference_pixel_size)
  = 120 mm / (2 * 0.1042 mm) = 575.82 px with the principal point at the image centre;
- raw -> metres: Burrus's fit z = 1 / (raw * -0.0030711016 + 3.3309495161).

The YAML layout (every key optional; missing ones keep the defaults)::

    depth_model: {a: -0.0030711016, b: 3.3309495161, max_depth_m: 10.0}   # z = 1 / (a * raw + b); raw beyond max_depth_m reads nothing
    intrinsics:
      depth:      {image_size: [640, 480], fx: ..., fy: ..., cx: ..., cy: ...}
      rgb:        {...}
      registered: {...}
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from m3lab.config import Document, load_document, validate
from m3lab.errors import ConfigError
from m3lab.schema.kinect import IntrinsicsSpec, KinectCalibrationFile

WIDTH, HEIGHT = 640, 480
RAW_NO_DATA = 2047  # DEPTH_11BIT's "no reading"
MM_NO_DATA = 0  # DEPTH_MM / DEPTH_REGISTERED's "no reading"
MODES = ("depth", "rgb", "registered")


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera (no distortion: the Kinect's lenses are close to ideal at 640x480)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int = WIDTH
    height: int = HEIGHT

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict[str, Any]:
        return {"image_size": [self.width, self.height], "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}

    @classmethod
    def from_spec(cls, spec: IntrinsicsSpec) -> Intrinsics:
        return cls(fx=spec.fx, fy=spec.fy, cx=spec.cx, cy=spec.cy, width=spec.image_size[0], height=spec.image_size[1])


@dataclass(frozen=True)
class DepthModel:
    """Raw 11-bit disparity <-> metres: z = 1 / (a * raw + b) (Burrus's inverse-linear fit).

    The model's valid range is raw 0 up to the last value whose depth is within `max_depth_m`
    (with the defaults raw 0..1052, 0.30 m to 9.99 m). Beyond it the fit heads for its
    asymptote (raw 1084.6): raw 1070 would read 22 m and 1084 533 m, where a step of one raw
    unit is metres. So a raw value outside the range gives no reading, as libfreenect's own
    DEPTH_MM conversion gives none beyond 10 m (DEPTH_MAX_METRIC_VALUE).
    """

    a: float = -0.0030711016
    b: float = 3.3309495161
    max_depth_m: float = 10.0

    @property
    def max_raw(self) -> float:
        """The raw value at which the model's depth goes to infinity."""
        return -self.b / self.a

    @property
    def max_valid_raw(self) -> int:
        """The largest raw value that gives a reading (its depth is within max_depth_m)."""
        raw = int(np.floor((1.0 / self.max_depth_m - self.b) / self.a))
        return min(raw, RAW_NO_DATA - 1)

    def raw_to_metres(self, raw: np.ndarray) -> np.ndarray:
        """Depth in metres, NaN where the Kinect gave no reading or the raw value is outside the model's range."""
        raw = np.asarray(raw)
        inv = self.a * raw.astype(np.float64) + self.b
        valid = (raw >= 0) & (raw <= self.max_valid_raw) & (inv > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(valid, 1.0 / inv, np.nan)

    def metres_to_raw(self, z: np.ndarray) -> np.ndarray:
        """The nearest integer raw disparity for each depth; RAW_NO_DATA where z is not finite or out of range."""
        z = np.asarray(z, dtype=np.float64)
        ok = np.isfinite(z) & (z > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            raw = np.rint((1.0 / np.where(ok, z, 1.0) - self.b) / self.a)
        raw = np.where(ok & (raw >= 0) & (raw <= self.max_valid_raw), raw, RAW_NO_DATA)
        return raw.astype(np.uint16)


BURRUS_DEPTH = Intrinsics(fx=594.21434211923247, fy=591.04053696870778, cx=339.30780975300314, cy=242.73913761751615)
BURRUS_RGB = Intrinsics(fx=529.21508098293293, fy=525.56393630057437, cx=328.94272028759258, cy=267.48068171871557)
LIBFREENECT_REGISTERED = Intrinsics(fx=120.0 / (2 * 0.1042), fy=120.0 / (2 * 0.1042), cx=WIDTH / 2, cy=HEIGHT / 2)


@dataclass(frozen=True)
class KinectCalibration:
    """Everything needed to turn a Kinect frame into metric points."""

    depth_model: DepthModel = field(default_factory=DepthModel)
    depth: Intrinsics = BURRUS_DEPTH
    rgb: Intrinsics = BURRUS_RGB
    registered: Intrinsics = LIBFREENECT_REGISTERED
    source: str = "defaults (Burrus depth/RGB, libfreenect registered)"

    def intrinsics(self, mode: str) -> Intrinsics:
        if mode not in MODES:
            raise ConfigError(f"unknown Kinect mode '{mode}': expected one of {', '.join(MODES)}")
        return getattr(self, mode)

    def to_dict(self) -> dict[str, Any]:
        return {
            "depth_model": asdict(self.depth_model),
            "intrinsics": {mode: self.intrinsics(mode).to_dict() for mode in MODES},
        }

    def save(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def from_dict(cls, data: Any, where: str, doc: Document | None = None) -> KinectCalibration:
        """Keys, types and signs are the schema's (m3lab/schema/kinect.py); what follows checks
        only what a schema cannot say: that max_depth_m lies beyond the model's nearest depth."""
        spec: KinectCalibrationFile = validate({} if data is None else data, KinectCalibrationFile, where, doc)
        model = DepthModel()
        if spec.depth_model is not None:
            m = spec.depth_model
            max_depth = DepthModel.max_depth_m if m.max_depth_m is None else m.max_depth_m
            model = DepthModel(a=m.a, b=m.b, max_depth_m=max_depth)
            if not 1.0 / model.b < model.max_depth_m:
                raise ConfigError(f"{where}.depth_model.max_depth_m: expected a number of metres beyond the model's "
                                  f"nearest depth {1.0 / model.b:.3f} m, got {m.max_depth_m!r}")
        modes = {mode: Intrinsics.from_spec(given) for mode in MODES
                 if spec.intrinsics is not None and (given := getattr(spec.intrinsics, mode)) is not None}
        return cls(depth_model=model, source=where, **modes)

    @classmethod
    def load(cls, path: str | Path | None) -> KinectCalibration:
        """Read a calibration file; None gives the defaults."""
        if path is None:
            return cls()
        doc = load_document(path, "Kinect calibration")
        return cls.from_dict(doc.data, str(path), doc)
