"""`m3lab check --lab LAB [--robot ID] [--json]`: does every device of the lab answer?

Opens every device of every robot (or of one) and each overhead camera, reads it once and moves
nothing (m3lab.runtime.check). Exit 0 when all answer, 1 naming each device that does not, 2 for
a bad lab file.
"""

from __future__ import annotations

import argparse
import sys

from m3lab.cli.output import print_json, print_table


def register(sub: argparse._SubParsersAction) -> None:
    text = ("open every device of the lab (or of one robot), read it once without moving anything, and say "
            "which answer: Create battery, URG model and one scan, the arm's servos, one Kinect frame, each "
            "camera's frame and tags")
    p = sub.add_parser("check", help="does every device of the lab answer? (moves nothing)", description=text)
    p.add_argument("--lab", metavar="FILE", required=True, help="the lab file")
    p.add_argument("--robot", metavar="ID", help="check only this robot's devices (not the cameras)")
    p.add_argument("--json", action="store_true", help="print every device's report as JSON on stdout")
    p.set_defaults(func=cmd_check)


def cmd_check(args: argparse.Namespace) -> int:
    from m3lab.labconfig import load_lab_config
    from m3lab.runtime.check import check_lab, not_answering

    lab = load_lab_config(args.lab)
    reports = check_lab(lab, args.robot)
    silent = not_answering(reports)
    if args.json:
        print_json({"lab": str(lab.path), "devices": [r.to_json() for r in reports],
                    "not_answering_ids": [r.device for r in silent]})
    else:
        print_table(["device", "url", "ok", "reading"],
                    [(r.device, r.url, "yes" if r.ok else "NO", r.summary()) for r in reports])
    for r in silent:
        print(f"m3lab check: {r.device} ({r.url}) does not answer: {r.error}", file=sys.stderr)
    return 1 if silent else 0
