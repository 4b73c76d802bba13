"""A simulated Hokuyo URG-04LX speaking SCIP 2.0 on a pty (`m3lab fake urg`).

It answers VV, PP, II, BM, QT, RS, TM, SCIP2.0, GD/GS and MD/MS (streamed at 600 rpm, 10 Hz),
can boot in SCIP 1.1 as some 04LX do, and measures its ranges by casting rays against a 2D scene:
the arena walls, the parts caches and the structure's footprint, or a scene from YAML.
Frame faults (exactly one dropped or corrupted byte in a chosen share of frames) come on top of
PtyDevice's per-byte fault switches, so that the driver's recovery can be measured frame by frame.
"""

from __future__ import annotations

import argparse
import random
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from m3lab.cli.argtypes import bounded, nonnegative_float, probability
from m3lab.config import load_yaml, number_list, require
from m3lab.drivers.urg_lrf import scip
from m3lab.errors import ConfigError

WRAP_MS = 1 << 24
NO_ECHO_CODE = 1  # "reflected light has low intensity": nothing within reach
OUT_OF_FIELD_CODE = 19  # "non-measurable step": outside AMIN..AMAX

URG_04LX_VV = {
    "VEND": "Hokuyo Automatic Co.,Ltd.",
    "PROD": "SOKUIKI Sensor URG-04LX (m3lab simulator)",
    "FIRM": "3.4.03(m3lab fake)",
    "PROT": "SCIP 2.0",
    "SERI": "SIM00001",
}
URG_04LX_PP = {
    "MODL": "URG-04LX(Hokuyo Automatic Co.,Ltd.)",
    "DMIN": "20", "DMAX": "5600", "ARES": "1024", "AMIN": "44", "AMAX": "725", "AFRT": "384", "SCAN": "600",
}
MAX_STEP = 768  # the 04LX's last step; steps outside AMIN..AMAX are not measurable


# --- the scene ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scene:
    """Segments (N×4: x1, y1, x2, y2 in metres) and the sensor pose (x, y, yaw) in the same frame."""

    segments: np.ndarray
    sensor: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def cast(self, angles: np.ndarray) -> np.ndarray:
        """Distance in metres along each ray (angles in the sensor frame); inf where nothing is hit."""
        x, y, yaw = self.sensor
        theta = np.asarray(angles, dtype=float) + yaw
        d = np.stack([np.cos(theta), np.sin(theta)], axis=1)[:, None, :]  # M×1×2
        p = self.segments[None, :, 0:2] - np.array([x, y])  # 1×N×2, relative to the sensor
        s = self.segments[None, :, 2:4] - self.segments[None, :, 0:2]
        denom = d[..., 0] * s[..., 1] - d[..., 1] * s[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (p[..., 0] * s[..., 1] - p[..., 1] * s[..., 0]) / denom
            u = (p[..., 0] * d[..., 1] - p[..., 1] * d[..., 0]) / denom
        hit = (np.abs(denom) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        return np.where(hit, t, np.inf).min(axis=1, initial=np.inf)


def polygon_segments(points: list[list[float]]) -> list[list[float]]:
    """The edges of a closed polygon."""
    return [[*points[i], *points[(i + 1) % len(points)]] for i in range(len(points))]


def box(cx: float, cy: float, width: float, depth: float) -> list[list[float]]:
    """An axis-aligned rectangle's corners, counter-clockwise."""
    hx, hy = width / 2, depth / 2
    return [[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]]


def default_scene() -> Scene:
    """The arena walls (4 × 3 m, the sensor 1 m from the back wall), two 0.3 m parts caches
    at x 1.5 m, y ±0.8 m, and a 0.6 m structure footprint centred 2.2 m ahead."""
    shapes = [box(1.0, 0.0, 4.0, 3.0), box(1.5, 0.8, 0.3, 0.3), box(1.5, -0.8, 0.3, 0.3), box(2.2, 0.0, 0.6, 0.6)]
    return Scene(np.array([seg for shape in shapes for seg in polygon_segments(shape)], dtype=float))


def load_scene(path: str | Path) -> Scene:
    """A scene from YAML: `sensor: {x, y, yaw}`, `polygons: [{points: [[x, y], ...]}]`, `segments: [[x1, y1, x2, y2]]`."""
    doc = load_yaml(path, "URG scene")
    where = str(path)
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: expected a mapping with sensor, polygons and segments")
    unknown = set(doc) - {"sensor", "polygons", "segments"}
    if unknown:
        raise ConfigError(f"{where}: unknown key '{sorted(unknown)[0]}' (expected sensor, polygons, segments)")
    sensor = (0.0, 0.0, 0.0)
    if "sensor" in doc:
        pose = require(doc, "sensor", dict, where)
        x, y, yaw = (float(require(pose, k, (int, float), f"{where}.sensor")) for k in ("x", "y", "yaw"))
        sensor = (x, y, yaw)
    segments: list[list[float]] = []
    for i, poly in enumerate(doc.get("polygons") or []):
        at = f"{where}.polygons[{i}]"
        points = require(poly, "points", list, at)
        if len(points) < 3:
            raise ConfigError(f"{at}.points: a polygon needs at least 3 points, got {len(points)}")
        segments += polygon_segments([number_list(p, 2, f"{at}.points[{j}]") for j, p in enumerate(points)])
    for i, seg in enumerate(doc.get("segments") or []):
        segments.append(number_list(seg, 4, f"{where}.segments[{i}]"))
    if not segments:
        raise ConfigError(f"{where}: the scene has no polygons or segments")
    return Scene(np.array(segments, dtype=float), sensor)


# --- the sensor -----------------------------------------------------------------------------
@dataclass
class Stream:
    """An MD/MS request being served."""

    request: scip.ScanRequest
    tag: str
    remaining: int  # 0 = forever
    next_due: float
    skipped: int = 0


@dataclass
class FrameFaults:
    """Exactly one bad byte (dropped or corrupted) in a share of streamed frames, and their record."""

    rate: float = 0.0
    kinds: tuple[str, ...] = ("drop", "corrupt")
    seed: int = 0
    damaged: list[int] = field(default_factory=list)  # time stamps of the frames damaged
    _rng: random.Random = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    def apply(self, frame: bytes, timestamp: int) -> bytes:
        if not self.rate or self._rng.random() >= self.rate:
            return frame
        self.damaged.append(timestamp)
        i = self._rng.randrange(len(frame))
        if self._rng.choice(self.kinds) == "drop":
            return frame[:i] + frame[i + 1:]
        return frame[:i] + bytes([frame[i] ^ (1 << self._rng.randrange(8))]) + frame[i + 1:]


class FakeUrg:
    """The device model: `feed(host bytes, now) -> reply bytes`, `tick(now) -> streamed frames`."""

    def __init__(
        self,
        scene: Scene | None = None,
        *,
        boot_scip11: bool = False,
        noise_mm: float = 0.0,
        unthrottled: bool = False,
        clock_start_ms: int = 0,
        frame_faults: FrameFaults | None = None,
        seed: int = 0,
        speedup: float = 1.0,
    ) -> None:
        """`speedup`: the sensor's mirror turns this many times faster than real time (a simulated
        lab whose wheels run K times faster: each scan then sees the robot moved as far as at 1x).
        Its PP still says 600 rpm and its clock keeps real milliseconds, so the driver is unchanged."""
        self.speedup = speedup
        self.scene = scene or default_scene()
        self.version = dict(URG_04LX_VV)
        self.params = dict(URG_04LX_PP)
        self.amin, self.amax = int(self.params["AMIN"]), int(self.params["AMAX"])
        self.ares, self.afrt = int(self.params["ARES"]), int(self.params["AFRT"])
        self.dmin, self.dmax = int(self.params["DMIN"]), int(self.params["DMAX"])
        self.scip2 = not boot_scip11
        self.noise_mm = noise_mm
        self.unthrottled = unthrottled
        self.clock_start_ms = clock_start_ms
        self.frame_faults = frame_faults or FrameFaults()
        self._rng = np.random.default_rng(seed)
        self.laser = False
        self.adjust_mode = False
        self.stream: Stream | None = None
        self.frames_sent = 0
        self._scan_index = 0  # virtual scans, for unthrottled streaming
        self._input = bytearray()
        steps = np.arange(MAX_STEP + 1)
        self._truth_mm = self._measure(steps)
        #: where the sensor is now, asked once per scan; None: it stays where the scene puts it
        self.sensor_pose: Callable[[], tuple[float, float, float]] | None = None

    # --- measuring ---
    def place_sensor(self, pose: tuple[float, float, float]) -> None:
        """Move the sensor to (x, y, yaw) in the scene's frame: the scans from now on see the
        scene from there (a simulated robot moves its laser this way)."""
        if pose != self.scene.sensor:
            self.scene = replace(self.scene, sensor=pose)
            self._truth_mm = self._measure(np.arange(MAX_STEP + 1))

    def set_segments(self, segments: np.ndarray, sensor: tuple[float, float, float] | None = None) -> None:
        """Replace what the scene holds (a simulated world whose bodies moved), and where the sensor
        is if given: the scans from now on see it."""
        self.scene = Scene(np.asarray(segments, dtype=float), self.scene.sensor if sensor is None else sensor)
        self._truth_mm = self._measure(np.arange(MAX_STEP + 1))

    def _measure(self, steps: np.ndarray) -> np.ndarray:
        """Noise-free readings of every step in mm, with the error codes a 04LX gives."""
        metres = self.scene.cast((steps - self.afrt) * (2 * np.pi / self.ares))
        mm = np.round(metres * 1000.0)
        reading = np.where((mm >= self.dmin) & (mm <= self.dmax), mm, NO_ECHO_CODE)
        reading[(steps < self.amin) | (steps > self.amax)] = OUT_OF_FIELD_CODE
        return reading.astype(np.int64)

    def readings(self, request: scip.ScanRequest) -> np.ndarray:
        """One scan's values for a request: noise added to distances, clusters reduced to their minimum."""
        if self.sensor_pose is not None:
            self.place_sensor(self.sensor_pose())
        mm = self._truth_mm[request.start:request.end + 1].copy()
        if self.noise_mm:
            is_range = mm >= 20  # error codes stay as they are
            noisy = mm + np.round(self._rng.normal(0.0, self.noise_mm, mm.size))
            mm = np.where(is_range, np.clip(noisy, self.dmin, self.dmax), mm).astype(np.int64)
        starts = np.arange(0, mm.size, max(1, request.cluster))
        no_range = np.iinfo(np.int64).max
        nearest = np.minimum.reduceat(np.where(mm >= 20, mm, no_range), starts)
        values = np.where(nearest == no_range, mm[starts], nearest)  # all errors: the first code
        limit = (1 << (6 * request.width)) - 1
        return np.minimum(values, limit)

    @property
    def period_s(self) -> float:
        """Real seconds between two scans: the PP's rpm, K times faster."""
        return 60.0 / int(self.params["SCAN"]) / self.speedup

    def clock_ms(self, now: float) -> int:
        return int(self.clock_start_ms + now * 1000.0) % WRAP_MS

    # --- the DeviceModel interface ---
    def replugged(self, now: float) -> None:
        """Plugged back in: a URG-04LX is powered by its USB cable, so it has booted again, its
        laser off and no stream running (PtyDevice calls this)."""
        self.laser = False
        self.adjust_mode = False
        self.stream = None
        self._input.clear()

    def feed(self, data: bytes, now: float) -> bytes:
        self._input += data
        out = b""
        while True:
            end = min((i for i in (self._input.find(b"\n"), self._input.find(b"\r")) if i >= 0), default=-1)
            if end < 0:
                break
            line = bytes(self._input[:end])
            del self._input[:end + 1]
            if line:
                out += self.handle(line, now)
        return out

    def tick(self, now: float) -> bytes:
        s = self.stream
        if s is None or (not self.unthrottled and now < s.next_due):
            return b""
        if self.unthrottled:
            self._scan_index += 1
            stamp = (self.clock_start_ms + int(self._scan_index * self.period_s * 1000)) % WRAP_MS
        else:
            stamp = self.clock_ms(s.next_due - self.period_s)  # the time stamp is taken at step 0
            s.next_due += self.period_s
            if now > s.next_due + self.period_s:  # fell behind (a stalled host): skip ahead
                s.next_due = now + self.period_s
        interval = s.request.interval
        if s.skipped < interval:
            s.skipped += 1
            return b""
        s.skipped = 0
        if s.remaining:
            s.remaining -= 1
        remaining = s.remaining
        frame = self._scan_reply(s.request, s.tag, "99", stamp, remaining)
        if s.remaining == 0 and s.request.scans:
            self.stream = None
            self.laser = False  # the laser goes off after the last requested scan
        self.frames_sent += 1
        return self.frame_faults.apply(frame, stamp)

    # --- commands ---
    def handle(self, line: bytes, now: float) -> bytes:
        text = line.decode("ascii", "replace")
        body, _, tag = text.partition(";")
        if not self.scip2:
            if body == "SCIP2.0":
                self.scip2 = True
                return line + b"\n0\n\n"
            return line + b"\nE\n\n"  # SCIP 1.1 rejects the 2.0 commands
        if len(tag) > scip.MAX_TAG:
            return scip.build_reply(line, "0G")
        if tag and not all(0x21 <= ord(c) <= 0x7E for c in tag):
            return scip.build_reply(line, "0H")
        if body == "SCIP2.0":
            return scip.build_reply(line, "0E")
        command, params = body[:2], body[2:]
        handler = getattr(self, f"_cmd_{command}", None)
        if handler is None:
            return scip.build_reply(line, "0E")
        return handler(line, params, tag, now)

    def _cmd_VV(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        return scip.build_reply(echo, "00", scip.info_lines(self.version))

    def _cmd_PP(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        return scip.build_reply(echo, "00", scip.info_lines(self.params))

    def _cmd_II(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        stamp = scip.encode_value(self.clock_ms(now), 4).decode("ascii")
        values = {
            "MODL": self.params["MODL"],
            "LASR": "ON" if self.laser else "OFF",
            "SCSP": f"Initial({self.params['SCAN']}[rpm])",
            "MESM": "Measuring by Normal Mode",
            "SBPS": "19200[bps]",
            "TIME": stamp,
            "STAT": "Sensor works well.",
        }
        return scip.build_reply(echo, "00", scip.info_lines(values))

    def _cmd_BM(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        if self.laser:
            return scip.build_reply(echo, "02")
        self.laser = True
        return scip.build_reply(echo, "00")

    def _cmd_QT(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        self.laser = False
        self.stream = None
        return scip.build_reply(echo, "00")

    def _cmd_RS(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        self.laser = False
        self.stream = None
        self.adjust_mode = False
        return scip.build_reply(echo, "00")

    def _cmd_TM(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        if params == "0":
            if self.adjust_mode:
                return scip.build_reply(echo, "02")
            self.adjust_mode = True
            self.laser = False
            self.stream = None
            return scip.build_reply(echo, "00")
        if params == "1":
            if not self.adjust_mode:
                return scip.build_reply(echo, "04")
            return scip.build_reply(echo, "00", [scip.timestamp_line(self.clock_ms(now))])
        if params == "2":
            if not self.adjust_mode:
                return scip.build_reply(echo, "03")
            self.adjust_mode = False
            return scip.build_reply(echo, "00")
        return scip.build_reply(echo, "01")

    def _scan_params(self, command: str, params: str) -> scip.ScanRequest | str:
        """The request, or the status code that rejects it."""
        fields = [(0, 4, "01"), (4, 8, "02"), (8, 10, "03")]
        if command[0] == "M":
            fields += [(10, 11, "06"), (11, 13, "07")]
        for begin, end, code in fields:
            value = params[begin:end]
            if len(value) != end - begin or not value.isdigit():
                return code
        if len(params) != fields[-1][1]:
            return fields[-1][2]  # trailing characters make the last field non-numeric
        start, end = int(params[0:4]), int(params[4:8])
        if end > MAX_STEP:
            return "04"
        if end < start:
            return "05"
        return scip.parse_scan_request(command, params)

    def _cmd_scan(self, echo: bytes, params: str, tag: str, now: float, command: str) -> bytes:
        request = self._scan_params(command, params)
        if isinstance(request, str):
            return scip.build_reply(echo, request)
        if command[0] == "G":
            if not self.laser:
                return scip.build_reply(echo, "10")
            last_scan_start = (int(now / self.period_s) - 1) * self.period_s
            return self._scan_reply(request, tag, "00", self.clock_ms(max(0.0, last_scan_start)), None)
        self.laser = True
        first_due = (int(now / self.period_s) + 2) * self.period_s  # data measured after the command
        self.stream = Stream(request, tag, request.scans, first_due)
        return scip.build_reply(echo, "00")

    def _cmd_GD(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        return self._cmd_scan(echo, params, tag, now, "GD")

    def _cmd_GS(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        return self._cmd_scan(echo, params, tag, now, "GS")

    def _cmd_MD(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        return self._cmd_scan(echo, params, tag, now, "MD")

    def _cmd_MS(self, echo: bytes, params: str, tag: str, now: float) -> bytes:
        return self._cmd_scan(echo, params, tag, now, "MS")

    def _scan_reply(self, request: scip.ScanRequest, tag: str, status: str, stamp: int, remaining: int | None) -> bytes:
        body = request.echo_prefix.decode("ascii")
        if remaining is not None:  # a streamed frame's echo counts the scans remaining
            body += f"{remaining:02d}"
        echo = (body + (f";{tag}" if tag else "")).encode("ascii")
        lines = [scip.timestamp_line(stamp)] + scip.data_lines(self.readings(request), request.width)
        return scip.build_reply(echo, status, lines)


# --- `m3lab fake urg` -------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", help="YAML scene (sensor pose, polygons, segments); default: arena, caches, structure")
    parser.add_argument("--boot-scip11", action="store_true", help="boot in SCIP 1.1, as some URG-04LX do")
    parser.add_argument("--noise-mm", type=nonnegative_float, default=0.0, help="standard deviation of range noise, mm")
    parser.add_argument("--unthrottled", action="store_true", help="stream frames as fast as the host reads them")
    parser.add_argument("--clock-start-ms", type=bounded(int, lo=0, hi=2**24 - 1), default=0, help="the sensor clock at start (24-bit, to test the wrap)")
    parser.add_argument("--frame-fault-rate", type=probability, default=0.0, help="share of streamed frames with exactly one bad byte")


def build_model(args: argparse.Namespace) -> FakeUrg:
    scene = load_scene(args.scene) if args.scene else default_scene()
    return FakeUrg(
        scene,
        boot_scip11=args.boot_scip11,
        noise_mm=args.noise_mm,
        unthrottled=args.unthrottled,
        clock_start_ms=args.clock_start_ms,
        frame_faults=FrameFaults(rate=args.frame_fault_rate, seed=args.seed),
        seed=args.seed,
    )
