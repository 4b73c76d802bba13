"""`sim --plot` and `urg scan --plot` draw their pictures, and refuse to replace one unless --overwrite."""

from __future__ import annotations

from pathlib import Path

from m3lab.cli.main import main

DATA = Path(__file__).resolve().parents[1] / "data"
PNG = b"\x89PNG\r\n\x1a\n"


def test_sim_plot_draws_the_gantt_chart_and_refuses_to_replace_it(tmp_path, capsys) -> None:
    png = tmp_path / "gantt.png"
    assert main(["sim", "--structure", "cube:3", "--robots", "3", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == PNG
    before = png.read_bytes()
    assert main(["sim", "--structure", "cube:3", "--robots", "3", "--plot", str(png)]) == 2
    assert "use --overwrite" in capsys.readouterr().err and png.read_bytes() == before
    assert main(["sim", "--structure", "cube:3", "--robots", "3", "--plot", str(png), "--overwrite", "--seed", "1"]) == 0


def test_urg_scan_plot_draws_the_scan(tmp_path, capsys) -> None:
    png = tmp_path / "scan.png"
    assert main(["urg", "scan", "--port", f"replay://{DATA / 'urg_gd_scan.jsonl'}", "--plot", str(png), "--json"]) == 0
    assert png.read_bytes()[:8] == PNG and png.stat().st_size > 10_000
    assert main(["urg", "scan", "--port", f"replay://{DATA / 'urg_gd_scan.jsonl'}", "--plot", str(png)]) == 2
