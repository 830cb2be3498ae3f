"""The command line's success paths: ``lasertwin study`` (with the ``--max-rmse`` exit code that CI
relies on), ``lasertwin run --nominal`` and every ``lasertwin bench`` target (quick form, or resolved and shrunk: see QUICK_IN_FULL).

The study and run commands have no flag for the trial's length, so the tests give the study a
short default profile (``StudyConfig``'s template, and the default rig's, which ``lasertwin study``
starts from) through monkeypatch; everything else (planning,
running, writing, the exit code) is the command's own.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lasertwin.apps import cli, study
from lasertwin.apps.perf import BENCHMARKS
from lasertwin.tasks.spot import Profile
from lasertwin.apps.trial import SpotTaskConfig, TrialConfig

#: the short trial of these tests: a 1 s ramp to 50 degC and a 0.5 s hold
SHORT = Profile(target_c=50.0, ramp_s=1.0, hold_s=0.5)


@pytest.fixture
def short_studies(monkeypatch):
    """Every StudyConfig the commands build gets the short profile as its template's default."""
    real = study.StudyConfig

    @functools.wraps(real)
    def short(*args, **kwargs):
        kwargs.setdefault("template", TrialConfig(task=SpotTaskConfig(SHORT)))
        return real(*args, **kwargs)

    monkeypatch.setattr(study, "StudyConfig", short)
    real_load = study.load_rig

    def short_rig(path=study.PAPER_RIG):
        # the package's default trial on the short profile (the calibrated rig's aggressive start
        # trips the interlock on a 1 s ramp to 50 degC; these tests are of the command, not of it)
        rig = real_load(path)
        return dataclasses.replace(rig, study=dataclasses.replace(rig.study, template=TrialConfig(task=SpotTaskConfig(SHORT))))

    monkeypatch.setattr(study, "load_rig", short_rig)
    return short


def test_study_command_writes_its_outputs_and_passes_max_rmse(short_studies, tmp_path, capsys, monkeypatch):
    out = tmp_path / "study"
    calls = []
    real_run = study.run_study

    def remember(*args, **kwargs):
        calls.append(real_run(*args, **kwargs))
        return calls[-1]

    monkeypatch.setattr(study, "run_study", remember)
    # the default records the median trial from its own snapshots, as CI's study does
    argv = ["study", "--tissue", "gelatin", "--trials", "1", "--out", str(out), "--no-progress", "--workers", "1"]
    assert cli.main(argv + ["--max-rmse", "100"]) == 0
    text = capsys.readouterr().out
    assert "OK: every tissue's mean RMSE is at most 100.0 K" in text and "gelatin" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["study"]["tissues"] == ["gelatin"] and summary["study"]["trials"] == 1
    assert summary["template"]["task"]["profile"] == {"target_c": 50.0, "ramp_s": 1.0, "hold_s": 0.5}
    assert summary["recordings"]["gelatin"]["file"] == "gelatin_median.rrd"
    assert (out / "gelatin_median.rrd").stat().st_size > 0 and (out / "fig3.png").stat().st_size > 0
    rows = (out / "trials" / "gelatin_0.csv").read_text().splitlines()
    assert len(rows) == 1 + 150  # header + 1.5 s at 100 fps
    rmse = summary["tissues"]["gelatin"]["rmse_measured_k"]["mean"]
    # the same study against a bound it does not meet: exit 1, the tissue named (the study is not
    # run twice: the command gets the outcome of the first run)
    monkeypatch.setattr(study, "run_study", lambda *a, **k: calls[0])
    assert cli.main(argv + ["--max-rmse", f"{0.5 * rmse:.6g}"]) == 1
    captured = capsys.readouterr()
    assert "FAIL: mean RMSE above" in captured.err and "gelatin" in captured.err
    assert cli.main(argv + ["--max-rmse", f"{1.01 * rmse:.6g}"]) == 0
    assert len(calls) == 1


def test_run_nominal_prints_its_metrics(short_studies, capsys):
    assert cli.main(["run", "--tissue", "gelatin", "--nominal"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("gelatin (adaptive): RMSE ") and "status ok" in text


#: The benchmarks whose quick form runs here in full, through ``lasertwin bench NAME --quick --json``.
#: The others' quick forms run many or long trials (the fault matrix: 14 faults x 2 tasks x 40 s;
#: the fast level: a study and a sweep; gym: 200 steps x 2 fidelities x 3 modes; solver: 2 x 900
#: steps under tracemalloc), past this file's budget: they are resolved and their signature
#: checked, and sweep and roi run shrunk through their own knobs (below).
QUICK_IN_FULL = ("optics", "camera", "robot", "viz")


def _run_bench(name: str, capsys) -> dict:
    assert cli.main(["bench", name, "--quick", "--json"]) == 0
    text = capsys.readouterr().out
    figures = json.loads(text[text.index("\n{") + 1:] if not text.startswith("{") else text)
    assert isinstance(figures, dict) and figures
    return figures


@pytest.mark.parametrize("name", sorted(BENCHMARKS))
def test_every_bench_target_resolves_to_a_quick_benchmark(name):
    import inspect

    from lasertwin.apps.perf import get_benchmark

    fn = get_benchmark(name)
    assert callable(fn) and "quick" in inspect.signature(fn).parameters, BENCHMARKS[name]


@pytest.mark.parametrize("name", QUICK_IN_FULL)
def test_bench_target_runs_quick(name, capsys):
    _run_bench(name, capsys)


def test_bench_sweep_runs_shrunk(monkeypatch, capsys):
    import lasertwin.apps.perf as benchmarks
    import lasertwin.apps.sweep.benchmark as sweep_benchmark

    real = benchmarks.get_benchmark
    monkeypatch.setattr(sweep_benchmark, "ray_available", lambda: False)  # Ray: the optional extra
    monkeypatch.setattr(benchmarks, "get_benchmark",
                        lambda n: functools.partial(real(n), trials=1, hold_s=0.2) if n == "sweep" else real(n))
    figures = _run_bench("sweep", capsys)
    assert figures["trials"] == 1


def test_bench_roi_runs_shrunk(monkeypatch, capsys):
    import lasertwin.apps.region.cli as region_cli

    monkeypatch.setattr(region_cli, "Profile", lambda **kw: Profile(target_c=45.0, ramp_s=0.2, hold_s=0.1))
    figures = _run_bench("region", capsys)
    assert figures["simulated_s"] == pytest.approx(0.3)


def test_console_script_runs_a_bench(tmp_path):
    exe = Path(sys.executable).with_name("lasertwin")
    assert exe.is_file(), "the project's console script is installed with the package"
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run([str(exe), "bench", "optics", "--quick", "--json"], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    assert '"' in out.stdout and "{" in out.stdout
