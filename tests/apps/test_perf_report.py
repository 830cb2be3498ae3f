"""``lasertwin bench report``: every benchmark gets a row, the header says where and when it ran.

One benchmark (optics, about a second) runs for real, in its own process as the command runs it;
the others are replaced by canned outcomes so that the test stays short (their quick forms are
run by tests/apps/test_cli_success.py)."""

from __future__ import annotations

import datetime as dt
import os
import re
import subprocess

import pytest

from lasertwin.apps import cli
from lasertwin.apps.perf import BENCHMARKS
from lasertwin.apps.perf import report

REAL = "optics"


def _canned(name: str) -> report.BenchmarkRun:
    return report.BenchmarkRun(name, {"figure_s": 1.5, "nested": {"count": 3, "flag": True}}, f"{name}: canned report",
                               0.01, (0.5, 0.5, 0.5), None, ["lasertwin", "bench", name, "--quick", "--json"])


@pytest.fixture
def only_optics_runs(monkeypatch):
    real = report.run_one
    ran = []

    def run_one(name):
        ran.append(name)
        return real(name) if name == REAL else _canned(name)

    monkeypatch.setattr(report, "run_one", run_one)
    return ran


def test_report_has_the_header_and_a_row_per_benchmark(tmp_path, only_optics_runs, capsys):
    out = tmp_path / "sub" / "benchmarks.md"
    assert cli.main(["bench", "report", "--out", str(out)]) == 0
    assert sorted(only_optics_runs) == sorted(BENCHMARKS)
    text = out.read_text(encoding="utf-8")
    assert [p.name for p in out.parent.iterdir()] == ["benchmarks.md"]  # written atomically: no temporary left
    assert f"wrote {out}" in capsys.readouterr().out

    header = dict(re.findall(r"^- \*\*(.+?)\*\*: (.*)$", text, flags=re.M))
    assert header["command"] == f"`lasertwin bench report --out {out}`"
    assert dt.datetime.fromisoformat(header["date"]).tzinfo is not None
    cpu = header["CPU"]
    with open("/proc/cpuinfo", encoding="utf-8") as fh:
        models = [ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")]
    if models:
        assert cpu == models[0]
    assert header["cores"].split()[0] == str(os.cpu_count())
    for key in ("load average before", "load average after"):
        assert re.fullmatch(r"\d+\.\d\d / \d+\.\d\d / \d+\.\d\d \(1, 5, 15 min\)", header[key]), header[key]
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=os.path.dirname(report.__file__))
    if head.returncode == 0:
        assert header["git commit"].split()[0] == head.stdout.strip()

    summary = text.split("## Summary", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| \[`(\w+)`\]\(#\w+\) \| .* \| (ok|failed.*?) \| ([\d.]+) \| ([\d.]+) \|$", summary, flags=re.M)
    assert [r[0] for r in rows] == sorted(BENCHMARKS)
    assert all(r[1] == "ok" for r in rows)
    for name in BENCHMARKS:
        assert f"\n## {name}\n" in text
        assert f"`lasertwin bench {name} --quick --json`" in text
    # the real benchmark's figures, flattened into its table, and its printed report
    optics = text.split(f"\n## {REAL}\n", 1)[1].split("\n## ", 1)[0]
    assert re.search(r"^\| `us_normal_d30cm` \| [\d.]+ \|$", optics, flags=re.M), optics
    assert "optics benchmark: footprint" in optics
    # a canned one's nested figures
    assert "| `nested.count` | 3 |" in text and "| `nested.flag` | True |" in text


def test_a_failed_benchmark_is_a_row_and_exit_1(tmp_path, monkeypatch):
    def run_one(name):
        if name == "grid":
            return report.BenchmarkRun(name, None, "", 0.2, (1.0, 1.0, 1.0), "exit 5: lasertwin: internal error: boom",
                                       ["lasertwin", "bench", name, "--quick", "--json"])
        return _canned(name)

    monkeypatch.setattr(report, "run_one", run_one)
    out = tmp_path / "b.md"
    assert cli.main(["bench", "report", "--out", str(out)]) == cli.EXIT_FAILED
    text = out.read_text(encoding="utf-8")
    assert "| failed: exit 5: lasertwin: internal error: boom |" in text
    assert "Failed: exit 5" in text


def test_out_is_checked_before_any_benchmark_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(report, "run_one", lambda name: pytest.fail("ran a benchmark"))
    assert cli.main(["bench", "report", "--out", str(tmp_path)]) == cli.EXIT_INPUT  # a folder
    (tmp_path / "file").write_text("x")
    assert cli.main(["bench", "report", "--out", str(tmp_path / "file" / "b.md")]) == cli.EXIT_INPUT
    assert cli.main(["bench", "optics", "--out", str(tmp_path / "b.md")]) == cli.EXIT_INPUT  # report only
    assert "only with `lasertwin bench report`" in capsys.readouterr().err


def test_figures_are_read_from_the_end_of_the_output():
    text, figures = report._split_json("a report\n{ not json\n{\n  \"x\": 1.0\n}\n")
    assert text == "a report\n{ not json" and figures == {"x": 1.0}
    with pytest.raises(ValueError):
        report._split_json("no figures\n")


def test_a_long_figures_table_is_folded_under_its_report():
    many = report.BenchmarkRun("faults", {f"row{i:03d}": float(i) for i in range(report.FOLD_ROWS + 1)}, "the matrix",
                               1.0, (0.1, 0.1, 0.1), None, ["lasertwin", "bench", "faults", "--quick", "--json"])
    text = report.render([many, _canned("optics")], {"command": "`lasertwin bench report`"})
    faults, optics = text.split("\n## faults\n")[1].split("\n## optics\n")
    assert f"<details><summary>its {report.FOLD_ROWS + 1} figures</summary>" in faults and "</details>" in faults
    assert "<details>" not in optics and "| `figure_s` | 1.5 |" in optics
