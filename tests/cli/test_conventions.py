"""docs/conventions.md, held: every subcommand's flags, and the JSON of the fast commands.

The parser walk covers build_parser and every nested subcommand (their deferred arguments too).
"""

from __future__ import annotations

import argparse
import json
import re

import pytest

from m3lab.cli.main import build_parser, main
from m3lab.cli.parser import walk

#: spellings the conventions replaced, and what replaced them
RETIRED = {"--timeout": "--timeout-s", "--force": "--overwrite", "--draw": "--plot", "--frames-dir": "--kinect"}
#: commands that talk to a device: each takes --port, defaulting to $M3LAB_PORT_<DEVICE>
DEVICE_COMMANDS = {"m3lab create": "CREATE", "m3lab urg": "URG", "m3lab arm": "ARM"}
NO_PORT = {"m3lab arm ik", "m3lab arm fk", "m3lab arm write-config"}  # geometry and files only
#: behave names each device of the robot by its own flag
BEHAVE_DEVICE_FLAGS = {"--create": "CREATE", "--urg": "URG", "--arm": "ARM", "--kinect": "KINECT"}


def parsers() -> list[argparse.ArgumentParser]:
    return list(walk(build_parser()))


def options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]


def leaf_parsers() -> list[argparse.ArgumentParser]:
    """The parsers that run a command (no further subcommands)."""
    return [p for p in parsers() if not any(isinstance(a, argparse._SubParsersAction) for a in p._actions)]


def test_the_walk_reaches_every_command() -> None:
    progs = {p.prog for p in parsers()}
    assert {"m3lab sim", "m3lab behave scan", "m3lab fake urg", "m3lab calibrate floor", "m3lab arm move"} <= progs


def test_no_retired_flag_spelling() -> None:
    found = [(p.prog, s, RETIRED[s]) for p in parsers() for a in options(p) for s in a.option_strings if s in RETIRED]
    assert not found, "use the conventions' flags: " + ", ".join(f"{prog} {old} -> {new}" for prog, old, new in found)


def test_pictures_are_drawn_by_plot() -> None:
    """--image is an input picture only; --out never names a .png written by a command that draws it."""
    wrong = []
    for p in parsers():
        for a in options(p):
            text = f"{a.metavar or ''} {a.help or ''}".lower()
            if "--image" in a.option_strings and re.search(r"\b(draw|write|picture of)\b", text):
                wrong.append(f"{p.prog} --image")
            if "--out" in a.option_strings and ".png" in str(a.metavar).lower() and "render-board" not in p.prog:
                wrong.append(f"{p.prog} --out {a.metavar}")
    assert not wrong


def test_every_argument_has_help() -> None:
    missing = [f"{p.prog} {a.option_strings or a.dest}" for p in parsers() for a in options(p)
               if not a.help and a.help is not argparse.SUPPRESS]
    assert not missing


def test_a_time_limit_is_in_seconds_and_says_so() -> None:
    limits = [(p.prog, s) for p in parsers() for a in options(p) for s in a.option_strings if "timeout" in s]
    assert limits and all(s.endswith("-s") for _, s in limits), limits


def test_every_device_command_takes_a_port_from_the_environment() -> None:
    for p in leaf_parsers():
        device = next((d for prefix, d in DEVICE_COMMANDS.items() if p.prog.startswith(prefix + " ")), None)
        if device is None or p.prog in NO_PORT:
            continue
        port = next((a for a in p._actions if "--port" in a.option_strings), None)
        assert port is not None, f"{p.prog} has no --port"
        assert f"$M3LAB_PORT_{device}" in port.help, f"{p.prog} --port does not name $M3LAB_PORT_{device}"


def test_behave_takes_each_device_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each device flag of behave names its variable, and one left out (without --lab --robot) is taken from it."""
    import argparse

    from m3lab.cli.lab_defaults import fill_from_lab

    for device in BEHAVE_DEVICE_FLAGS.values():
        monkeypatch.setenv(f"M3LAB_PORT_{device}", f"/dev/{device.lower()}")
    for p in leaf_parsers():
        if not p.prog.startswith("m3lab behave "):
            continue
        for a in options(p):
            for flag in set(a.option_strings) & set(BEHAVE_DEVICE_FLAGS):
                assert f"$M3LAB_PORT_{BEHAVE_DEVICE_FLAGS[flag]}" in a.help, f"{p.prog} {flag}"
                args = argparse.Namespace(**{a.dest: a.default})
                fill_from_lab(args)
                assert getattr(args, a.dest) == f"/dev/{BEHAVE_DEVICE_FLAGS[flag].lower()}", f"{p.prog} {flag}"


def test_urg_honours_its_port_variable(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    monkeypatch.setenv("M3LAB_PORT_URG", "/nonexistent/urg")
    assert main(["urg", "info"]) == 2
    assert "/nonexistent/urg" in capsys.readouterr().err


def test_a_command_that_names_a_robot_says_robot() -> None:
    named = [(p.prog, s) for p in parsers() for a in options(p) for s in a.option_strings
             if re.search(r"robot", str(a.metavar or "").lower()) and s != "--robot"]
    assert not named


def test_overwriting_is_one_flag() -> None:
    odd = [(p.prog, s) for p in parsers() for a in options(p) for s in a.option_strings
           if re.fullmatch(r"--(force|clobber|replace|backup|keep|keep-old|no-overwrite)", s)]
    assert not odd


def summaries() -> dict[str, str]:
    """Each command's one-line summary in `m3lab --help`."""
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {choice.dest: choice.help for choice in sub._choices_actions}


def test_demo_and_behave_help_are_complete() -> None:
    demo = next(p for p in parsers() if p.prog == "m3lab demo")
    assert demo.description.rstrip().endswith(".") and "Table 5" in demo.description
    behave = next(p for p in parsers() if p.prog == "m3lab behave")
    behaviours = [name for name in behave._actions[-1].choices]
    assert len(behaviours) >= 6
    for name in behaviours:
        assert name in summaries()["behave"] and name in behave.description, name


# ---- JSON -------------------------------------------------------------------------------------

#: suffixes a JSON key may carry for its unit (SI), and the non-SI ones the fast commands must not use
SI_SUFFIXES = ("_s", "_m", "_rad", "_mps", "_radps", "_v", "_hz", "_px")
NON_SI = re.compile(r"_(ms|mm|cm|deg|sec|secs|seconds|minutes|metres|meters|mv|ma)$")
FAST_COMMANDS = {
    "plan": ["plan", "--structure", "cube:3", "--robots", "3", "--json"],
    "sim": ["sim", "--structure", "cube:3", "--robots", "3", "--json"],
    "sim with error correction": ["sim", "--structure", "cube:3", "--robots", "3", "--no-trading", "--remove", "5",
                                  "--json"],
    "experiments": ["experiments", "--table", "5", "--case", "Ex. 1", "--seeds", "1", "--json"],
}


@pytest.fixture(scope="module")
def outputs() -> dict[str, dict]:
    import contextlib
    import io

    found = {}
    for name, argv in FAST_COMMANDS.items():
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            assert main(argv) == 0, name
        found[name] = json.loads(out.getvalue())
    return found


def keys(data, path: str = ""):
    """(path, key, value) for every key of every object in `data`, however deep."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield path, k, v
            yield from keys(v, f"{path}.{k}")
    elif isinstance(data, list):
        for v in data:
            yield from keys(v, f"{path}[]")


def test_robot_ids_are_strings(outputs: dict[str, dict]) -> None:
    plan = outputs["plan"]
    assert [r["robot"] for r in plan["robots"]] == ["1", "2", "3"]
    assert list(outputs["sim"]["nodes_built"]) == ["1", "2", "3"]
    for name, data in outputs.items():
        for path, key, value in keys(data):
            if key == "robot" or (key.endswith("_robot") and not key.endswith("per_robot")) or key.endswith("_ids"):
                assert isinstance(value, (str, list)) and not isinstance(value, bool), (name, path, key, value)


def test_the_issue_keys_keep_their_names(outputs: dict[str, dict]) -> None:
    assert {"makespan", "lower_bound", "sim_wall_s", "messages_sent", "violations", "built_once",
            "structure_size"} <= set(outputs["sim"])
    assert {"placements_failed", "missing_detected", "tiles_reawarded"} <= set(outputs["sim with error correction"])


def test_units_are_si_and_named_by_suffix(outputs: dict[str, dict]) -> None:
    wrong = [(name, path, key) for name, data in outputs.items() for path, key, _ in keys(data) if NON_SI.search(key)]
    assert not wrong


def test_a_list_and_a_count_never_share_a_name(outputs: dict[str, dict]) -> None:
    kinds: dict[str, set[str]] = {}
    map_keys = {"central", "trading", "m3lab", "no_trading"}  # methods: keys of tables, not field names
    for data in outputs.values():
        for _, key, value in keys(data):
            if key in map_keys or key.isdigit():
                continue
            if isinstance(value, dict) and set(value) == {"mean", "min", "max"}:
                value = value["mean"]  # a spread over the seeds is of the kind of what it spreads
            if isinstance(value, bool):
                continue
            if isinstance(value, (int, float)):
                kinds.setdefault(key, set()).add("count")
            elif isinstance(value, list):
                kinds.setdefault(key, set()).add("collection")
    shared = sorted(k for k, v in kinds.items() if v == {"count", "collection"})
    assert not shared, f"a count in one place and a list in another: {shared}"
    assert "robot_count" in outputs["sim"] and isinstance(outputs["plan"]["robots"], list)
