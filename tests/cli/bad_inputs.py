"""The bad inputs tried, one row each: a name, the input, and what it must get (docs/bad_inputs.md).

Every row is bad input: it must be refused with one line naming what and where, exit 2, no
traceback, within the time guard. Rows are argv lists for `m3lab.cli.main.main`; `{dir}` is a
scratch directory that the files below are written into first.
"""

from __future__ import annotations

from pathlib import Path

DEMO_LAB = str(Path(__file__).parents[2] / "examples" / "demo-lab.yaml")
#: the demo's lab with a key of its own beside it, motion still not allowed (allow_motion: false)
STILL_LAB = Path(DEMO_LAB).read_text().replace("/etc/m3lab/lab.key", "lab_still.key").encode()

BOMB = "name: bomb\n" + "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{n}: &{n} [" + ", ".join([f"*{p}"] * 9) + "]\n" for p, n in zip("abcdefgh", "bcdefghi"))
TILES = "tiles:\n  - {id: 1, type: square, position: [0, 0, 0]}\n"
FILES: dict[str, bytes] = {
    "bomb_notes.yaml": (BOMB + "notes: *i\n" + TILES).encode(),
    "bomb_constraints.yaml": (BOMB + "constraints: *i\n" + TILES).encode(),
    "latin1.yaml": b"name: caf\xe9\n" + TILES.encode(),
    "inf_footprint.yaml": (TILES + "tile_types:\n  t: {footprint: [[0, 0], [.inf, 0], [0, 1]], height: 0.02}\n").encode(),
    "nan_footprint.yaml": (TILES + "tile_types:\n  t: {footprint: [[0, 0], [.nan, 0], [0, 1]], height: 0.02}\n").encode(),
    "nan_position.yaml": b"tiles:\n  - {id: 1, type: square, position: [0, .nan, 0]}\n",
    "unknown_key.yaml": b"tiles:\n  - {id: 1, type: square, position: [0, 0, 0], colour: red}\n",
    "huge_build_time.yaml": b"tiles:\n  - {id: 1, type: square, position: [0, 0, 0], build_time: 1.0e+308}\n",
    "views/views.json": b'{"captured": [{"index": 0, "believed_pose": [0, 0, 0], "depth": "d\xe9.npy"}]}\n',
    "nanviews/views.json": b'{"captured": [{"index": 0, "believed_pose": [0, NaN, 0], "depth": "d.npy"}]}\n',
    "log_nan.jsonl": b"",          # filled from a real log by the test
    "log_string_time.jsonl": b"",
    "log_robots_two.jsonl": b"",
    "log_latin1.jsonl": b'{"kind": "run", "settings": {"structure": "caf\xe9"}}\n',
    "log_not_json.jsonl": b"{not json\n",
    "lab_no_robots.yaml": b"robots: []\n",
    "lab_still.yaml": STILL_LAB,
    "lab_still.key": b"ab" * 32,
}
S = ["--structure", "cube:2", "--robots", "2"]

CASES: list[tuple[str, list[str]]] = [
    # sim: every numeric flag
    ("sim --build-time fixed:inf", ["sim", *S, "--build-time", "fixed:inf"]),
    ("sim --build-time fixed:1e308", ["sim", *S, "--build-time", "fixed:1e308"]),
    ("sim --build-time fixed:nan", ["sim", *S, "--build-time", "fixed:nan"]),
    ("sim --build-time tnormal:-100,1", ["sim", *S, "--build-time", "tnormal:-100,1"]),
    ("sim --build-time weibull:1", ["sim", *S, "--build-time", "weibull:1"]),
    ("sim --latency nan", ["sim", *S, "--latency", "nan"]),
    ("sim --latency -1", ["sim", *S, "--latency", "-1"]),
    ("sim --jitter -5", ["sim", *S, "--jitter", "-5"]),
    ("sim --rto nan", ["sim", *S, "--rto", "nan"]),
    ("sim --rto-max -1", ["sim", *S, "--rto-max", "-1"]),
    ("sim --rto 4 --rto-max 1", ["sim", *S, "--rto", "4", "--rto-max", "1"]),
    ("sim --trigger-factor -1", ["sim", *S, "--trigger-factor", "-1"]),
    ("sim --seed -5", ["sim", *S, "--seed", "-5"]),
    ("sim --seed 2**40", ["sim", *S, "--seed", str(2**40)]),
    ("sim --loss 1.5", ["sim", *S, "--loss", "1.5"]),
    ("sim --duplication nan", ["sim", *S, "--duplication", "nan"]),
    ("sim --missed-placements -0.1", ["sim", *S, "--missed-placements", "-0.1"]),
    ("sim --scan-s 0", ["sim", *S, "--scan-s", "0"]),
    ("sim --built-batch x", ["sim", *S, "--built-batch", "x"]),
    ("sim --robots 0", ["sim", "--structure", "cube:2", "--robots", "0"]),
    ("sim --robots two", ["sim", "--structure", "cube:2", "--robots", "two"]),
    ("sim --remove 999", ["sim", *S, "--no-trading", "--remove", "999"]),
    ("sim --log into a missing folder", ["sim", *S, "--log", "{dir}/missing/run.jsonl"]),
    ("sim --log /proc/nope.jsonl", ["sim", *S, "--log", "/proc/nope/run.jsonl"]),
    ("sim --structure cube:1000", ["sim", "--structure", "cube:1000", "--robots", "2"]),
    ("sim --structure cube:-1", ["sim", "--structure", "cube:-1", "--robots", "2"]),
    # structure files
    ("structure: alias bomb under notes:", ["plan", "--structure", "{dir}/bomb_notes.yaml", "--robots", "2"]),
    ("structure: alias bomb under constraints:", ["sim", "--structure", "{dir}/bomb_constraints.yaml", "--robots", "2"]),
    ("structure: non-UTF-8 bytes", ["plan", "--structure", "{dir}/latin1.yaml", "--robots", "2"]),
    ("structure: footprint point .inf", ["plan", "--structure", "{dir}/inf_footprint.yaml", "--robots", "2"]),
    ("structure: footprint point .nan", ["plan", "--structure", "{dir}/nan_footprint.yaml", "--robots", "2"]),
    ("structure: position .nan", ["plan", "--structure", "{dir}/nan_position.yaml", "--robots", "2"]),
    ("structure: unknown key colour:", ["plan", "--structure", "{dir}/unknown_key.yaml", "--robots", "2"]),
    ("structure: build_time 1e308", ["plan", "--structure", "{dir}/huge_build_time.yaml", "--robots", "1"]),
    ("structure: no such file", ["plan", "--structure", "{dir}/none.yaml", "--robots", "2"]),
    # plan
    ("plan --build-time fixed:inf", ["plan", *S, "--build-time", "fixed:inf"]),
    ("plan --robots -1", ["plan", "--structure", "cube:2", "--robots", "-1"]),
    ("plan --plot picture.jpg", ["plan", *S, "--plot", "{dir}/picture.jpg"]),
    # experiments
    ("experiments --build-time fixed:inf", ["experiments", "--table", "5", "--build-time", "fixed:inf"]),
    ("experiments --plot /proc/nope", ["experiments", "--table", "5", "--plot", "/proc/nope"]),
    ("experiments --table 7", ["experiments", "--table", "7"]),
    ("experiments --seeds 0", ["experiments", "--table", "5", "--seeds", "0"]),
    ("experiments --first-seed -1", ["experiments", "--table", "5", "--first-seed", "-1"]),
    ("experiments --loss nan", ["experiments", "--table", "5", "--loss", "nan"]),
    # team
    ("team --speedup 0", ["team", *S, "--speedup", "0"]),
    ("team --speedup -5", ["team", *S, "--speedup", "-5"]),
    ("team --speedup nan", ["team", *S, "--speedup", "nan"]),
    ("team --speedup inf", ["team", *S, "--speedup", "inf"]),
    ("team --port 0", ["team", *S, "--port", "0"]),
    ("team --port 65535", ["team", *S, "--port", "65535"]),
    ("team --port 70000", ["team", *S, "--port", "70000"]),
    ("team --timeout-s -1", ["team", *S, "--timeout-s", "-1"]),
    ("team --seed -1", ["team", *S, "--seed", "-1"]),
    ("team --log into a missing folder", ["team", *S, "--log", "{dir}/missing/team.jsonl"]),
    # replay
    ("replay: a NaN time", ["replay", "{dir}/log_nan.jsonl"]),
    ("replay: a string time", ["replay", "{dir}/log_string_time.jsonl"]),
    ('replay: "robots": "two"', ["replay", "{dir}/log_robots_two.jsonl"]),
    ("replay: non-UTF-8 bytes", ["replay", "{dir}/log_latin1.jsonl"]),
    ("replay: not JSON", ["replay", "{dir}/log_not_json.jsonl"]),
    ("replay: no such file", ["replay", "{dir}/none.jsonl"]),
    # inspect
    ("inspect views: non-UTF-8 views.json", ["inspect", "views", "{dir}/views", "--structure", "cube:2"]),
    ("inspect views: NaN in views.json", ["inspect", "views", "{dir}/nanviews", "--structure", "cube:2"]),
    ("inspect simulate --radius-m -1", ["inspect", "simulate", "--structure", "cube:2", "--out", "{dir}/o", "--radius-m", "-1"]),
    ("inspect simulate --views 0", ["inspect", "simulate", "--structure", "cube:2", "--out", "{dir}/o", "--views", "0"]),
    # devices: numbers refused before any port is opened
    ("create drive --velocity 900", ["create", "drive", "--port", "loop://", "--velocity", "900", "--duration", "1"]),
    ("create drive --duration nan", ["create", "drive", "--port", "loop://", "--velocity", "100", "--duration", "nan"]),
    ("arm set-id --new-id 300", ["arm", "set-id", "--port", "loop://", "--id", "1", "--new-id", "300"]),
    ("fake urg --corrupt-byte-rate 2", ["fake", "urg", "--corrupt-byte-rate", "2"]),
    ("kinect render --height -1", ["kinect", "render", "--out", "{dir}/k", "--height", "-1"]),
    ("render-board --dpi 0", ["render-board", "--out", "{dir}/b.png", "--dpi", "0"]),
    # demo on a real lab: the simulated lab's flags refused, the lab file checked before anything starts
    ("demo --lab with --take-away", ["demo", "--out", "{dir}/d1", "--lab", DEMO_LAB, "--take-away", "random:1"]),
    ("demo --lab with --speedup", ["demo", "--out", "{dir}/d2", "--lab", DEMO_LAB, "--speedup", "4"]),
    ("demo --robots-elsewhere without --lab", ["demo", "--out", "{dir}/d3", "--robots-elsewhere"]),
    ("demo --lab no such file", ["demo", "--out", "{dir}/d4", "--lab", "{dir}/none.yaml"]),
    ("demo --lab a lab of no robots", ["demo", "--out", "{dir}/d5", "--lab", "{dir}/lab_no_robots.yaml"]),
    ("demo --lab its key file missing", ["demo", "--out", "{dir}/d6", "--lab", DEMO_LAB, "--robots-elsewhere"]),
    ("demo --lab motion not allowed", ["demo", "--out", "{dir}/d7", "--lab", "{dir}/lab_still.yaml"]),
    ("demo --robots with --robots-elsewhere", ["demo", "--out", "{dir}/d8", "--lab", "{dir}/lab_still.yaml",
                                               "--robots", "1", "--robots-elsewhere"]),
]
