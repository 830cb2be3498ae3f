"""The study: planning, outputs, and bad configuration."""

import json

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.study import StudyConfig, format_table, plan_trials, run_study
from lasertwin.twin import Profile, TrialConfig


def test_plan_is_seeded_and_independent_of_the_other_tissues():
    a = plan_trials(StudyConfig(seed=3))
    b = plan_trials(StudyConfig(seed=3))
    assert [s.config for s in a] == [s.config for s in b]
    assert len(a) == 20
    liver_only = plan_trials(StudyConfig(tissues=("liver",), seed=3))
    assert [s.config for s in liver_only] == [s.config for s in a if s.tissue == "liver"]
    specimens = {s.config.specimen for s in a}
    assert len(specimens) == 20
    assert len({s.config.seed for s in a}) == 20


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
    template = TrialConfig(profile=Profile(ramp_s=2.0, hold_s=2.0))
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
    from lasertwin.study import rerun_trial

    template = TrialConfig(profile=Profile(ramp_s=1.0, hold_s=1.0))
    study = StudyConfig(tissues=("muscle",), trials=1, template=template, seed=11)
    outcome = run_study(study, tmp_path, workers=1, progress=False, record="median")
    meta = json.loads((tmp_path / "trials" / "muscle_0.json").read_text())
    assert meta["lasertwin_version"] and meta["seed"] == outcome.results[0][0].config.seed
    again = rerun_trial(tmp_path / "trials" / "muscle_0.json")
    assert again.metrics == pytest.approx(meta["metrics"], rel=0, abs=0, nan_ok=True)
    np.testing.assert_array_equal(again.series["t_measured_c"], outcome.results[0][1].series["t_measured_c"])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["recordings"]["muscle"]["file"] == "muscle_median.rrd"
    assert (tmp_path / "muscle_median.rrd").stat().st_size > 10_000
    with pytest.raises(ParameterError, match="metadata"):
        rerun_trial({"metrics": {}})
