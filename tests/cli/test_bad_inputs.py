"""Every bad input of tests/cli/bad_inputs.py: one line naming what and where, exit 2, no traceback, no hang.

`main(argv)` runs in-process (a subprocess per case would cost ~2 s of start-up each) in a thread
with a time guard, so a hang fails its row instead of the suite.
"""

from __future__ import annotations

import contextlib
import io
import json
import threading

import pytest

from m3lab.cli.main import main
from tests.cli.bad_inputs import CASES, FILES

GUARD_S = 30.0
#: argparse's errors that mean the row no longer reaches the input it tries
NOT_THE_CASE = ("unrecognized arguments", "invalid choice", "the following arguments are required")


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    for name, data in FILES.items():
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        (d / name).write_bytes(data)
    good = d / "good.jsonl"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["sim", "--structure", "cube:2", "--robots", "2", "--log", str(good)]) == 0
    lines = [json.loads(line) for line in good.read_text().splitlines()]
    message = next(m for m in lines if m["kind"] == "message")
    head = json.dumps(lines[0])
    (d / "log_nan.jsonl").write_text(head + "\n" + json.dumps(message).replace(f'"t": {message["t"]}', '"t": NaN') + "\n")
    (d / "log_string_time.jsonl").write_text(head + "\n" + json.dumps({**message, "t": "soon"}) + "\n")
    (d / "log_robots_two.jsonl").write_text(json.dumps({**lines[0], "settings": {**lines[0]["settings"], "robots": "two"}}) + "\n")
    return d


def run_main(argv: list[str]) -> tuple[int | None, str, bool]:
    """(exit code, stderr, hung) of main(argv) in a thread."""
    out, err, result = io.StringIO(), io.StringIO(), {}

    def target() -> None:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                result["code"] = main(argv)
            except SystemExit as exc:  # argparse's usage errors
                result["code"] = exc.code
            except BaseException as exc:  # noqa: BLE001 - a traceback is what this suite looks for
                result["code"] = None
                err.write(f"Traceback (in-process): {type(exc).__name__}: {exc}\n")

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(GUARD_S)
    return result.get("code"), err.getvalue(), thread.is_alive()


@pytest.mark.parametrize("name, argv", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_exit_2(scratch, name, argv):
    code, err, hung = run_main([a.replace("{dir}", str(scratch)) for a in argv])
    assert not hung, f"{name}: still running after {GUARD_S} s"
    assert "Traceback" not in err, err
    assert code == 2, f"{name}: exit {code}, stderr {err!r}"
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert len(lines[0]) < 400
    for wrong in NOT_THE_CASE:  # refused for another reason than the input tried: the row is stale
        assert wrong not in err, f"{name}: {err}"
