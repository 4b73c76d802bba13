"""A command that needs a library from an extra says which extra to install: one line, exit 2."""

from __future__ import annotations

import sys

import pytest

from m3lab.cli.main import main
from m3lab.extras import MissingExtra, require


def hide(monkeypatch, *modules: str) -> None:
    """As if `modules` were not installed: importing one raises ModuleNotFoundError."""
    for name in modules:
        monkeypatch.setitem(sys.modules, name, None)


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


def test_require_returns_the_module():
    assert require("json", "none") is sys.modules["json"]


def test_require_names_the_extra(monkeypatch):
    hide(monkeypatch, "open3d")
    with pytest.raises(MissingExtra, match=r"^open3d is not installed: pip install 'm3lab\[vision\]'$"):
        require("open3d", "vision")


def test_a_module_that_fails_to_load_says_why(monkeypatch, tmp_path):
    (tmp_path / "needs_a_library.py").write_text("raise ImportError('libusb-1.0.so.0: cannot open shared object file')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(MissingExtra, match=r"needs_a_library is installed but cannot be loaded \(libusb-1.0.so.0: "
                                           r"cannot open shared object file\): reinstall with pip install 'm3lab\[vision\]'"):
        require("needs_a_library", "vision")


def test_kinect_render_without_open3d(monkeypatch, capsys, tmp_path):
    hide(monkeypatch, "open3d")
    monkeypatch.delitem(sys.modules, "m3lab.perception.kinect_render", raising=False)  # imported afresh
    assert main(["kinect", "render", "--out", str(tmp_path / "rec")]) == 2
    assert one_line(capsys) == "m3lab kinect: error: open3d is not installed: pip install 'm3lab[vision]'"
    assert not (tmp_path / "rec").exists()


def test_kinect_grab_without_freenect(monkeypatch, capsys, tmp_path):
    from m3lab.drivers.kinect_freenect import device

    hide(monkeypatch, "freenect")
    monkeypatch.setattr(device, "freenect", None)
    assert main(["kinect", "grab", "--out", str(tmp_path / "rec")]) == 2
    assert one_line(capsys) == "m3lab kinect: error: freenect is not installed: pip install 'm3lab[kinect]'"


def test_core_commands_run_without_the_extras(monkeypatch, capsys):
    hide(monkeypatch, "open3d", "freenect", "ray")
    assert main(["plan", "--structure", "testbed", "--robots", "2"]) == 0
    assert main(["sim", "--structure", "cube:3", "--robots", "2"]) == 0
