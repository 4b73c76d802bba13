"""`m3lab check`: open every device of the lab, read it once, move nothing.

Each probe opens one device with its ordinary driver, makes only read-only calls (the Create's
sensors, the URG's VV/PP and one GD scan, the arm's ping and present values, one Kinect frame,
one camera frame and its tags) and closes it. A device that does not answer is a failed probe
naming it and why, never an exception: the report lists every device. The probes run side by
side (each waits on its own port), so a lab's check takes about as long as its slowest device.
Nothing here needs motion permission: the Create is opened in passive mode and only stopped
(Drive Direct 0, 0) on close, the arm's torque is never written.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from m3lab.errors import ConfigError, DeviceError, M3labError
from m3lab.labconfig import CameraConfig, LabConfig, RobotConfig

if TYPE_CHECKING:
    from m3lab.drivers.crustcrawler.config import ArmConfig
    from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration

log = logging.getLogger(__name__)

#: how long a probe waits for a device that went away to come back: not long, it is a check
RECONNECT_S = 0.5

#: a servo's status packet is due within 34 ms: on a loaded host one may be late, so ask again
ARM_RETRIES = 3

#: the Create's charging state (OI packet 21)
CHARGING_STATES = {0: "not charging", 1: "reconditioning", 2: "full charging", 3: "trickle charging",
                   4: "waiting", 5: "charging fault"}


@dataclass
class DeviceReport:
    """One device's answer (`ok`), what it said (`details`, SI keys) or why it did not answer."""

    device: str        # "m3-1.create", "camera.north": what the report and exit 1 name
    kind: str          # create | urg | arm | kinect | camera
    url: str
    robot: str | None  # None for a camera
    ok: bool = False
    details: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    elapsed_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {"device": self.device, "kind": self.kind, "robot": self.robot, "url": self.url, "ok": self.ok,
                **self.details, "error": self.error, "elapsed_s": round(self.elapsed_s, 4)}

    def summary(self) -> str:
        """The table's one-line reading of the device."""
        if not self.ok:
            return f"NOT ANSWERING: {self.error}"
        return SUMMARIES[self.kind](self.details)


#: exceptions that mean "this device did not answer" (a port missing or busy, silence, garbage)
DEVICE_FAILURES: tuple[type[BaseException], ...] = (M3labError, OSError, TimeoutError, EOFError)


# -- the probes ---------------------------------------------------------------------------------

def probe_create(url: str, model: str) -> dict[str, Any]:
    from m3lab.drivers.create_oi.device import Create

    with Create(url, model, watchdog_s=None, reconnect_s=RECONNECT_S) as create:
        values = dict(create.read_all())
        mode = create.mode
    capacity = values.get("battery_capacity_mah") or 0
    charge_pct = 100.0 * values.get("battery_charge_mah", 0) / capacity if capacity else None
    return {"model": model, "oi_mode": mode, "battery_v": values.get("voltage_mv", 0) / 1000.0,
            "battery_charge_pct": None if charge_pct is None else round(charge_pct, 1),
            "charging_state": CHARGING_STATES.get(values.get("charging_state", -1), "unknown")}


def probe_urg(url: str, model: str) -> dict[str, Any]:
    from m3lab.drivers.urg_lrf.device import Urg

    with Urg(url, sync_clock=False, reconnect_s=RECONNECT_S, max_reconnects=1) as urg:
        info = urg.info
        scan = urg.scan()
    assert info is not None  # Urg() reads VV and PP before it returns
    product = info.product
    return {"model": product, "model_expected": model, "model_matches": model.lower() in product.lower(),
            "firmware": info.firmware, "serial": info.serial,
            "scan_points": int(np.isfinite(scan.ranges).sum()), "scan_steps": int(scan.ranges_mm.size)}


def probe_arm(url: str, config: ArmConfig, latency_timer_ms: float | None = None) -> dict[str, Any]:
    """`latency_timer_ms`: the bus adapter's, from the lab file, as `m3lab robot` opens the arm (a
    status packet is waited for 2 x latency + 2 ms; the simulated lab's arms answer within 202 ms)."""
    from m3lab.drivers.crustcrawler import control_table as ct
    from m3lab.drivers.crustcrawler.arm import Arm

    servos = []
    timer = {} if latency_timer_ms is None else {"latency_timer_ms": latency_timer_ms}
    with Arm(url, config, retries=ARM_RETRIES, reconnect_s=RECONNECT_S, **timer) as arm:
        models = arm.check_servos()
        for joint in (*config.joints, config.gripper):
            fields = arm.read_state_raw(joint.servo_id)
            servos.append({"joint": joint.name, "id": joint.servo_id,
                           "model": ct.MODEL_NAMES.get(models[joint.servo_id], str(models[joint.servo_id])),
                           "voltage_v": fields["present_voltage"] / 10.0,
                           "temperature_c": fields["present_temperature"]})
    return {"servos": servos}


def probe_kinect(url: str) -> dict[str, Any]:
    from m3lab.drivers.kinect_freenect.source import open_kinect

    kinect = open_kinect(url)
    try:
        frame = kinect.grab()
    finally:
        kinect.close()
    if frame.depth is None:
        raise DeviceError(f"{url}: a frame without depth")
    from m3lab.drivers.kinect_freenect.calibration import RAW_NO_DATA

    depth = frame.depth
    valid = int((depth < RAW_NO_DATA).sum()) if frame.depth_format == "11bit" else int((depth > 0).sum())
    return {"frame_px": [int(depth.shape[1]), int(depth.shape[0])], "depth_format": frame.depth_format,
            "valid_depth_px": valid, "rgb": frame.rgb is not None}


def probe_camera(camera: CameraConfig, calibration: CameraCalibration, tags: dict[int, str]) -> dict[str, Any]:
    import cv2

    from m3lab.drivers.overhead_cams.capture import Camera
    from m3lab.drivers.overhead_cams.tags import TagDetector

    with Camera(camera.name, camera.device, calibration.image_size, camera.focus, camera.exposure) as cam:
        frame = cam.read()
    image = frame.image if frame.image.ndim == 2 else cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
    seen = sorted({d.tag_id for d in TagDetector().detect(image, calibration)})
    return {"frame_px": [int(image.shape[1]), int(image.shape[0])], "tag_ids": seen,
            "robot_ids": [tags[t] for t in seen if t in tags]}


# -- the plan and the run ---------------------------------------------------------------------------

@dataclass
class Probe:
    report: DeviceReport
    read: Callable[[], dict[str, Any]]


def probes(lab: LabConfig, robot_id: str | None = None) -> list[Probe]:
    """What to open: every device of every robot (or of `robot_id`), and the cameras for the whole lab.

    The files the lab names (arm configs, camera calibrations) are read here, before any device
    is opened: a bad one is bad input (ConfigError, exit 2), not a device that does not answer."""
    from m3lab.drivers.crustcrawler.config import default_config, load_config
    from m3lab.drivers.overhead_cams.calibration_file import load_calibration

    robots: Sequence[RobotConfig] = [lab.robot(robot_id)] if robot_id is not None else lab.robots
    found: list[Probe] = []
    for robot in robots:
        d = robot.devices
        if d.create is not None:
            found.append(_probe(robot, "create", d.create.url, lambda u=d.create.url, m=d.create.model: probe_create(u, m)))
        if d.urg is not None:
            found.append(_probe(robot, "urg", d.urg.url, lambda u=d.urg.url, m=d.urg.model: probe_urg(u, m)))
        if d.arm is not None:
            config = load_config(robot.arm_config) if robot.arm_config else default_config()
            found.append(_probe(robot, "arm", d.arm.url,
                                lambda u=d.arm.url, c=config, t=d.arm.latency_timer_ms: probe_arm(u, c, t)))
        if d.kinect is not None:
            found.append(_probe(robot, "kinect", d.kinect.url, lambda u=d.kinect.url: probe_kinect(u)))
    if robot_id is None:
        tags = {r.tag_id: r.id for r in lab.robots}
        for camera in lab.cameras:
            calibration = load_calibration(camera.calibration)
            report = DeviceReport(f"camera.{camera.name}", "camera", str(camera.device), None)
            found.append(Probe(report, lambda c=camera, k=calibration: probe_camera(c, k, tags)))
    if not found:
        which = f"robot {robot_id}" if robot_id is not None else "the lab"
        raise ConfigError(f"{lab.path}: {which} names no device (robots[].devices) to check")
    return found


def _probe(robot: RobotConfig, kind: str, url: str, read: Callable[[], dict[str, Any]]) -> Probe:
    return Probe(DeviceReport(f"{robot.id}.{kind}", kind, url, robot.id), read)


def run_probe(probe: Probe) -> DeviceReport:
    report = probe.report
    t0 = time.monotonic()
    try:
        report.details = probe.read()
        report.ok = True
    except DEVICE_FAILURES as exc:
        report.error = str(exc) or type(exc).__name__
    except Exception as exc:  # noqa: BLE001 - OpenCV's cv2.error, a driver's unexpected reply: still a device that failed
        log.debug("probe of %s failed", report.device, exc_info=True)
        report.error = f"{type(exc).__name__}: {exc}"
    report.elapsed_s = time.monotonic() - t0
    return report


#: the modules the probes use, imported before the probes' threads start: two threads importing one
#: module at once can see it half-initialised (seen: an IndexError in the first arm probe of a process)
DRIVER_MODULES = {"create": ("m3lab.drivers.create_oi.device",), "urg": ("m3lab.drivers.urg_lrf.device",),
                  "arm": ("m3lab.drivers.crustcrawler.arm", "m3lab.drivers.crustcrawler.control_table"),
                  "kinect": ("m3lab.drivers.kinect_freenect.source", "m3lab.drivers.kinect_freenect.calibration"),
                  "camera": ("cv2", "m3lab.drivers.overhead_cams.capture", "m3lab.drivers.overhead_cams.tags")}


def check_lab(lab: LabConfig, robot_id: str | None = None) -> list[DeviceReport]:
    """Every device's report, in the lab file's order; the probes run side by side."""
    import importlib

    planned = probes(lab, robot_id)
    for kind in {p.report.kind for p in planned}:
        for module in DRIVER_MODULES[kind]:
            importlib.import_module(module)
    with ThreadPoolExecutor(max_workers=len(planned), thread_name_prefix="check") as pool:
        return list(pool.map(run_probe, planned))


# -- how a report reads ---------------------------------------------------------------------------

def _create_text(d: dict[str, Any]) -> str:
    pct = "?" if d["battery_charge_pct"] is None else f"{d['battery_charge_pct']:.0f} %"
    return f"{d['model']}, {d['oi_mode']}, battery {d['battery_v']:.2f} V {pct}, {d['charging_state']}"


def _urg_text(d: dict[str, Any]) -> str:
    warn = "" if d["model_matches"] else f" (the lab file says {d['model_expected']})"
    return f"{d['model']}{warn}, firmware {d['firmware']}, one scan: {d['scan_points']} of {d['scan_steps']} points"


def _arm_text(d: dict[str, Any]) -> str:
    return "; ".join(f"{s['id']} {s['joint']} {s['voltage_v']:.1f} V {s['temperature_c']} °C" for s in d["servos"])


def _kinect_text(d: dict[str, Any]) -> str:
    w, h = d["frame_px"]
    return f"one frame {w}x{h} ({d['depth_format']}), {d['valid_depth_px']} px with depth"


def _camera_text(d: dict[str, Any]) -> str:
    w, h = d["frame_px"]
    tags = ", ".join(f"{t}" for t in d["tag_ids"]) or "none"
    robots = f" (robots {', '.join(d['robot_ids'])})" if d["robot_ids"] else ""
    return f"one frame {w}x{h}, tags {tags}{robots}"


SUMMARIES: dict[str, Callable[[dict[str, Any]], str]] = {
    "create": _create_text, "urg": _urg_text, "arm": _arm_text, "kinect": _kinect_text, "camera": _camera_text}


def not_answering(reports: Sequence[DeviceReport]) -> list[DeviceReport]:
    return [r for r in reports if not r.ok]
