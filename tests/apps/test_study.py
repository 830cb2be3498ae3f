"""The study: planning, outputs, and bad configuration."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.apps.study import StudyConfig, format_table, plan_trials, run_study
from lasertwin.tasks.spot import Profile
from lasertwin.apps.trial import SpotTaskConfig, TrialConfig

#: a study folder written by the old, flat TrialConfig (tests/golden/README.md)
LEGACY_STUDY = Path(__file__).resolve().parents[1] / "golden" / "legacy_study"


def test_plan_is_seeded_and_independent_of_the_other_tissues():
    a = plan_trials(StudyConfig(seed=3))
    b = plan_trials(StudyConfig(seed=3))
    assert [s.config for s in a] == [s.config for s in b]
    assert len(a) == 20
    liver_only = plan_trials(StudyConfig(tissues=("liver",), seed=3))
    assert [s.config for s in liver_only] == [s.config for s in a if s.tissue == "liver"]
    specimens = {s.config.bench.specimen for s in a}
    assert len(specimens) == 20
    assert len({s.config.bench.seed for s in a}) == 20


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(tissues=("kidney",)), "tissue"),
        (dict(tissues=()), "tissues"),
        (dict(trials=0), "trials"),
        (dict(controller="mpc"), "controller"),
        (dict(seed=-2), "seed"),
    ],
)
def test_bad_study_config(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        StudyConfig(**kwargs)


def test_study_writes_summary_series_and_figure(tmp_path):
    template = TrialConfig(task=SpotTaskConfig(Profile(ramp_s=2.0, hold_s=2.0)))
    study = StudyConfig(tissues=("gelatin", "bone"), trials=2, template=template, seed=1)
    outcome = run_study(study, tmp_path, workers=2, progress=False, record="none")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["tissues"]) == {"gelatin", "bone"}
    g = summary["tissues"]["gelatin"]
    assert len(g["trials"]) == 2 and g["paper_rmse_k"]["mean"] == 2.46
    rmse = [t["rmse_measured_k"] for t in g["trials"]]
    assert np.isclose(g["rmse_measured_k"]["mean"], np.mean(rmse))
    assert (tmp_path / "fig3.png").stat().st_size > 10_000
    csv = np.genfromtxt(tmp_path / "trials" / "gelatin_0.csv", delimiter=",", names=True)
    assert len(csv) == 400 and "t_measured_c" in csv.dtype.names
    assert "gelatin" in format_table(outcome.summary)
    # the parallel run equals the serial one, trial by trial
    serial = run_study(study, None, workers=1, progress=False, record="none")
    for (s1, r1), (s2, r2) in zip(outcome.results, serial.results):
        assert s1.label == s2.label
        np.testing.assert_array_equal(r1.series["t_measured_c"], r2.series["t_measured_c"])


def test_a_trial_reruns_exactly_from_its_recorded_metadata(tmp_path):
    from lasertwin.apps.study import rerun_trial

    template = TrialConfig(task=SpotTaskConfig(Profile(ramp_s=1.0, hold_s=1.0)))
    study = StudyConfig(tissues=("muscle",), trials=1, template=template, seed=11)
    outcome = run_study(study, tmp_path, workers=1, progress=False, record="median")
    meta = json.loads((tmp_path / "trials" / "muscle_0.json").read_text())
    assert meta["lasertwin_version"] and meta["seed"] == outcome.results[0][0].config.bench.seed
    again = rerun_trial(tmp_path / "trials" / "muscle_0.json")
    assert again.metrics == pytest.approx(meta["metrics"], rel=0, abs=0, nan_ok=True)
    np.testing.assert_array_equal(again.series["t_measured_c"], outcome.results[0][1].series["t_measured_c"])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["recordings"]["muscle"]["file"] == "muscle_median.rrd"
    assert (tmp_path / "muscle_median.rrd").stat().st_size > 10_000
    with pytest.raises(ParameterError, match="metadata"):
        rerun_trial({"metrics": {}})


TINY = TrialConfig(task=SpotTaskConfig(Profile(ramp_s=0.3, hold_s=0.2)))


def test_spooled_snapshots_come_back_whole_and_leave_the_result_light(tmp_path):
    from lasertwin.apps.study.record import load_snapshots, spool_snapshots
    from lasertwin.apps.trial import Trial

    result = Trial(TINY).run(snapshot_period_s=0.1, snapshot_frames=False)
    snaps = list(result.snapshots)
    assert len(snaps) >= 4
    spool_snapshots(tmp_path / "t.pkl", result)
    assert result.snapshots == [] and sorted(p.name for p in tmp_path.iterdir()) == ["t.pkl"]
    back = load_snapshots(tmp_path / "t.pkl")
    assert [b.time_s for b in back] == [a.time_s for a in snaps]
    for a, b in zip(snaps, back):
        for name in ("surface_c", "section_c", "qpos", "tip_position_m", "tip_rotation", "spot_centre_m"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name))


def test_a_parallel_studys_recordings_come_from_its_spool_which_it_removes(tmp_path, monkeypatch):
    import tempfile

    import lasertwin.apps.study.run as study_run

    made, calls = [], []
    mkdtemp, run_trials = tempfile.mkdtemp, study_run.run_trials

    def spool_here(prefix=None, dir=None):
        made.append(Path(mkdtemp(prefix=prefix, dir=dir)))
        return str(made[-1])

    def counted(*args, **kwargs):
        calls.append(args[0])
        return run_trials(*args, **kwargs)

    monkeypatch.setattr(study_run.tempfile, "mkdtemp", spool_here)
    monkeypatch.setattr(study_run, "run_trials", counted)
    template = TrialConfig(task=SpotTaskConfig(Profile(ramp_s=0.5, hold_s=0.5)))
    study = StudyConfig(tissues=("muscle", "gelatin"), trials=2, template=template, seed=11)
    outcome = run_study(study, tmp_path / "study", workers=2, progress=False, record="median")
    assert len(calls) == 1  # the medians' snapshots came from the spool: no trial ran again for them
    assert len(made) == 1 and not made[0].exists()
    assert made[0].parent == tmp_path / "study"  # in the study's folder, not the system's temporary one
    recordings = outcome.summary["recordings"]
    assert list(recordings) == ["muscle", "gelatin"]  # the study's order, whichever was made first
    for tissue in ("muscle", "gelatin"):
        trials = [(s, r) for s, r in outcome.results if s.tissue == tissue]
        lower = sorted(trials, key=lambda sr: sr[1].metrics["rmse_measured_k"])[0][0].label
        assert recordings[tissue] == {"file": f"{tissue}_median.rrd", "trial": lower}  # the lower median of two
        assert (tmp_path / "study" / f"{tissue}_median.rrd").stat().st_size > 10_000


def test_a_spool_left_by_a_killed_study_is_removed_by_the_next_run_in_its_folder(tmp_path):
    template = TrialConfig(task=SpotTaskConfig(Profile(ramp_s=0.3, hold_s=0.2)))
    study = StudyConfig(tissues=("gelatin",), trials=1, template=template, seed=3)
    stale = tmp_path / ".snapshots-killed"
    stale.mkdir()
    (stale / "gelatin_0.pkl").write_bytes(b"left by kill -9")
    run_study(study, tmp_path, workers=1, progress=False, record="median")
    assert not stale.exists()
    assert not list(tmp_path.glob(".snapshots-*"))  # its own spool is gone too
    assert (tmp_path / "gelatin_median.rrd").is_file()


def test_a_study_resumes_what_is_done_and_refuses_another_studys_folder(tmp_path):
    from lasertwin.exceptions import OutputError

    study = StudyConfig(tissues=("liver",), trials=2, template=TINY, seed=4)
    first = run_study(study, tmp_path, workers=1, progress=False, record="none")
    assert first.summary["resumed_trials"] == 0
    (tmp_path / "trials" / "liver_1.csv").unlink()  # as if interrupted before liver_1 was written
    written = (tmp_path / "trials" / "liver_0.json").stat().st_mtime_ns
    again = run_study(study, tmp_path, workers=1, progress=False, record="none")
    assert again.summary["resumed_trials"] == 1
    assert (tmp_path / "trials" / "liver_0.json").stat().st_mtime_ns == written  # not run again
    for (_, a), (_, b) in zip(first.results, again.results):
        assert a.metrics == pytest.approx(b.metrics, rel=0, abs=0, nan_ok=True)
    other = StudyConfig(tissues=("liver",), trials=2, template=TINY, seed=5)
    with pytest.raises(OutputError, match="another study"):
        run_study(other, tmp_path, workers=1, progress=False, record="none")
    assert (tmp_path / "trials" / "liver_0.json").stat().st_mtime_ns == written  # refused: nothing touched
    fresh = run_study(other, tmp_path, workers=1, progress=False, record="none", fresh=True)
    assert fresh.summary["resumed_trials"] == 0
    assert json.loads((tmp_path / "study.json").read_text())["study"]["seed"] == 5


def test_an_interrupted_study_keeps_finished_trials_leaves_no_process_and_resumes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import signal, sys\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"  # as a foreground job has it (see test_sweep_signals)
        "from lasertwin.apps.study import StudyConfig, run_study\n"
        "from lasertwin.apps.trial import Profile, SpotTaskConfig, TrialConfig\n"
        "t = TrialConfig(task=SpotTaskConfig(Profile(ramp_s=1.0, hold_s=2.0)))\n"
        "try:\n"
        "    run_study(StudyConfig(tissues=('gelatin',), trials=6, template=t), sys.argv[1], workers=2,"
        " progress=False, record='none')\n"
        "except KeyboardInterrupt:\n"
        "    sys.exit(130)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "trials").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert list((tmp_path / "trials").glob("*.json")), "no trial finished"
    children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()  # a hung study must fail the test, not outlive it
        proc.communicate()
        raise AssertionError("the study did not stop within 20 s of Ctrl-C") from None
    assert time.monotonic() - t0 < 5.0 and proc.returncode == 130, err
    assert "Traceback" not in err
    time.sleep(0.5)
    alive = [c for c in children if os.path.exists(f"/proc/{c}") and "zombie" not in open(f"/proc/{c}/status").read()]
    assert alive == [], "workers outlived the study"
    done = {p.stem for p in (tmp_path / "trials").glob("*.json")}
    assert 1 <= len(done) < 6
    t = TrialConfig(task=SpotTaskConfig(Profile(ramp_s=1.0, hold_s=2.0)))
    out = run_study(StudyConfig(tissues=("gelatin",), trials=6, template=t), tmp_path, workers=2, progress=False,
                    record="none")
    assert out.summary["resumed_trials"] == len(done)
    assert sorted(p.stem for p in (tmp_path / "trials").glob("*.json")) == [f"gelatin_{k}" for k in range(6)]


def _legacy_study() -> StudyConfig:
    """The study of tests/golden/legacy_study in today's layout."""
    from lasertwin.bench.config import BenchConfig
    from lasertwin.control.builtin import PIConfig
    from lasertwin.control.config import ControllerConfig
    from lasertwin.physics.camera import CameraConfig
    from lasertwin.physics.optics import GaussianBeam

    template = TrialConfig(bench=BenchConfig(beam=GaussianBeam(power_w=1.0), camera=CameraConfig(netd_k=0.04)),
                           task=SpotTaskConfig(Profile(ramp_s=0.3, hold_s=0.2)),
                           controller=ControllerConfig(pi=PIConfig(kp_w_per_m2_k=1200.0)))
    return StudyConfig(tissues=("liver",), trials=1, seed=4, controller="pi", template=template)


def test_a_study_folder_of_the_old_layout_resumes_and_its_trial_reruns(tmp_path):
    from lasertwin.apps.study import rerun_trial
    from lasertwin.common.serial import from_dict, to_dict

    study = _legacy_study()
    old = json.loads((LEGACY_STUDY / "study.json").read_text())
    assert "template" in old["study"] and "profile" in old["study"]["template"]  # the old, flat layout
    assert from_dict(StudyConfig, old["study"]) == study
    meta = json.loads((LEGACY_STUDY / "trials" / "liver_0.json").read_text())
    spec = plan_trials(study)[0]
    assert from_dict(TrialConfig, meta["config"]) == spec.config
    assert from_dict(TrialConfig, to_dict(spec.config)) == spec.config  # today's layout reads back too
    # the old folder resumes under today's layout: the trial is read back, not run
    shutil.copytree(LEGACY_STUDY, tmp_path / "study")
    written = (tmp_path / "study" / "trials" / "liver_0.json").stat().st_mtime_ns
    out = run_study(study, tmp_path / "study", workers=1, progress=False, record="none")
    assert out.summary["resumed_trials"] == 1
    assert (tmp_path / "study" / "trials" / "liver_0.json").stat().st_mtime_ns == written
    # and the old metadata reruns the trial it recorded
    again = rerun_trial(LEGACY_STUDY / "trials" / "liver_0.json")
    assert again.config == spec.config and again.status == meta["status"]
    # the old file names no grid: it ran on the solver's default of its day, whose depth grading
    # grew 1.3 per layer (today's 1.28 is the one checked against the independent solver).  On
    # that grading every figure the old trial recorded comes back (today's metrics add the error
    # structure); on today's, the trial moves by the grading's few mK and nothing else
    from dataclasses import replace as _replace

    from lasertwin.apps.trial import run_trial
    from lasertwin.physics.bioheat.grid import Grid

    old = run_trial(_replace(again.config, bench=_replace(again.config.bench, grid=Grid.graded(depth_growth=1.3))))
    assert {k: old.metrics[k] for k in meta["metrics"]} == pytest.approx(meta["metrics"], rel=1e-9, nan_ok=True)
    csv = np.genfromtxt(LEGACY_STUDY / "trials" / "liver_0.csv", delimiter=",", names=True)
    np.testing.assert_allclose(old.series["t_true_c"], csv["t_true_c"], rtol=2e-8)
    assert {k: again.metrics[k] for k in meta["metrics"]} == pytest.approx(meta["metrics"], abs=0.01, nan_ok=True)
    assert again.metrics["rmse_measured_k"] != meta["metrics"]["rmse_measured_k"]  # the grading did change it
    with pytest.raises(ParameterError, match="bench.specimen"):
        rerun_trial({**meta, "config": {k: v for k, v in meta["config"].items() if k != "specimen"}})


def test_a_failed_trial_is_counted_not_averaged():
    """A trial that failed part-way (its controller raised, its watchdog fired, its worker died)
    has a partial RMSE that is no trial's result: the tissue's mean and SD are over the finished
    trials, the failed one is counted and listed, and a tissue with none finished says so."""
    from lasertwin.apps.study import summarise
    from lasertwin.apps.study.report import FAILED_STATUSES
    from lasertwin.apps.trial import TrialResult
    from lasertwin.tasks.errors import ERROR_KEYS

    study = StudyConfig(tissues=("gelatin", "bone"), trials=3)
    specs = plan_trials(study)
    results = []
    for i, spec in enumerate(specs):
        status = "failed" if i in (1, 3, 4, 5) else "ok"  # gelatin: ok, failed, ok; bone: all failed
        rmse = 100.0 if status == "failed" else 1.0 + i
        metrics = {"rmse_measured_k": rmse, "rmse_true_k": rmse, "overshoot_k": 0.5, "settling_time_s": 1.0,
                   "d_f_min_m": 0.1, "d_f_max_m": 0.3, **{k: 0.0 for k in ERROR_KEYS}}
        results.append((spec, TrialResult(spec.config, {}, metrics, 1.0, status, {})))
    s = summarise(study, results, 1.0)
    g, b = s["tissues"]["gelatin"], s["tissues"]["bone"]
    assert g["rmse_measured_k"]["mean"] == pytest.approx(2.0) and g["failed"] == 1  # (1 + 3) / 2, not (1 + 100 + 3) / 3
    assert g["rmse_measured_k"]["sd"] == pytest.approx(np.std([1.0, 3.0], ddof=1))
    assert [t["status"] for t in g["trials"]] == ["ok", "failed", "ok"]
    assert b["failed"] == 3 and np.isnan(b["rmse_measured_k"]["mean"]) and b["median_trial"] is None
    table = format_table(s)
    assert "every trial failed" in table and "100" not in table
    assert set(FAILED_STATUSES) == {"failed", "timeout", "died"}
