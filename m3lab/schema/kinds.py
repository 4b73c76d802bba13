"""Every config kind, by the name its docs/config/ page has."""

from __future__ import annotations

from m3lab.schema.arm import ArmFile
from m3lab.schema.camera import CameraCalibrationFile
from m3lab.schema.kinect import KinectCalibrationFile, KinectFloorFile
from m3lab.schema.lab import LabFile
from m3lab.schema.runlog import (HeadLine, LabSettings, MessageLine, PlacementLine, ScanLine, SimSettings, TeamSettings,
                                 ZoneLine)
from m3lab.schema.structure import StructureFile
from m3lab.schema.survey import SurveyFile
from m3lab.schema.views import ViewsFile

#: page name -> (title, what reads it, the declarations shown on the page)
KINDS: dict[str, tuple[str, str, tuple]] = {
    "structure": ("Structure file", "`--structure FILE.yaml` of plan, sim, team, experiments, behave, inspect",
                  (StructureFile,)),
    "lab": ("Lab file", "`--lab FILE` (m3lab.labconfig)", (LabFile,)),
    "camera_calibration": ("Camera calibration file", "`localize`, `calibrate` (m3lab.drivers.overhead_cams)",
                           (CameraCalibrationFile,)),
    "survey": ("Tag survey", "`calibrate extrinsics --survey FILE`", (SurveyFile,)),
    "arm": ("Arm config", "`arm --config FILE` (m3lab.drivers.crustcrawler)", (ArmFile,)),
    "kinect": ("Kinect calibration files", "`kinect`, `inspect`, `behave scan` (m3lab.drivers.kinect_freenect)",
               (KinectCalibrationFile, KinectFloorFile)),
    "views": ("views.json of a patrol directory", "`inspect views DIR`", (ViewsFile,)),
    "runlog": ("Run log (JSON lines)", "`replay FILE` (written by `sim --log`, `team --log`, `run --log`)",
               (HeadLine, SimSettings, TeamSettings, LabSettings, MessageLine, PlacementLine, ZoneLine, ScanLine)),
}
