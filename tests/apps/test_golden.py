"""GOLDEN REGRESSIONS: outputs pinned to files made by an earlier version (tests/golden/README.md).

These tests do not prove the physics (the other tests do); they prove that nothing changed.  A
failure here after a deliberate change of physics or timing means: update the golden files
(tests/golden/README.md says how) and say why in the commit.  A failure after a refactor that
claims to change nothing means the claim is wrong.

* the full series of two 3 s trials (nominal gelatin; the study's first drawn bone specimen),
  compared at 1e-9 relative: the twin is deterministic, and what may differ between CPUs and
  BLAS builds is the rounding of the last bits of a double (~1e-16 relative per operation: a
  fused multiply-add, a different blocking in the solver's small matmuls), which the stable
  closed loop carries through 300 frames at ~1e-13; 1e-9 leaves a wide margin for that and
  still sees any change of a model, a constant or the loop's timing;
* the study's RMSE table (tests/golden/study_baseline.json) is checked by ``python -m
  lasertwin.apps.ci_gate`` after CI's study, since the suite cannot run 20 trials of 90 s; here the
  gate's own rules are tested;
* the study's per-trial CSVs (tests/golden/study_trials.json): ``tools/compare_study.py``
  compares a study folder byte for byte, then column by column; tested here on small folders.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from lasertwin.apps import ci_gate
from lasertwin.common.serial import to_dict
from lasertwin.physics.robot import PandaTwin
from lasertwin.apps.trial import Trial

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
ROOT = GOLDEN.parents[1]
#: relative tolerance on the golden series (module docstring: why)
SERIES_RTOL = 1e-9


def _load_module(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


make_golden = _load_module("lasertwin_make_golden", GOLDEN / "make_golden.py")
compare_study = _load_module("lasertwin_compare_study", ROOT / "tools" / "compare_study.py")


@pytest.fixture(scope="module")
def robot():
    return PandaTwin()


@pytest.fixture(scope="module")
def golden_runs(robot):
    """name -> (config, result, energy ledger) of each golden trial, run by today's code."""
    out = {}
    for name, cfg in make_golden.golden_configs().items():
        trial = Trial(cfg, robot)
        result = trial.run()
        out[name] = (cfg, result, trial.solver.energy)
    return out


def assert_series_equal(got: dict[str, np.ndarray], want: dict[str, np.ndarray], rtol: float = SERIES_RTOL) -> None:
    """Same columns in the same order, same length, NaN at the same rows, values within ``rtol``
    of each column's largest magnitude (a column that crosses zero has no relative scale of its
    own per value)."""
    assert list(got) == list(want), "the series' columns changed (a deliberate change updates the golden files)"
    for name, b in want.items():
        a = np.asarray(got[name], dtype=float)
        assert a.shape == b.shape, f"{name}: {a.size} rows, golden {b.size}"
        assert np.array_equal(np.isnan(a), np.isnan(b)), f"{name}: NaN at other rows than the golden series"
        finite = np.isfinite(b)
        scale = float(np.max(np.abs(b[finite]))) if finite.any() else 0.0
        np.testing.assert_allclose(a[finite], b[finite], rtol=rtol, atol=rtol * scale, err_msg=name)


@pytest.mark.parametrize("name", make_golden.NAMES)
def test_golden_short_trial_series(golden_runs, name):
    cfg, result, _ = golden_runs[name]
    meta, want = make_golden.load(name)
    assert to_dict(cfg.bench.specimen) == meta["specimen"], "the golden trial's specimen is not the one drawn today"
    assert int(cfg.bench.seed) == meta["seed"]
    assert result.status == meta["status"]
    assert_series_equal(result.series, want)
    for key, value in meta["metrics"].items():
        got = result.metrics[key]
        assert (math.isnan(got) and math.isnan(value)) or math.isclose(got, value, rel_tol=SERIES_RTOL, abs_tol=1e-12), key


@pytest.mark.parametrize("name", make_golden.NAMES)
def test_golden_short_trial_energy(golden_runs, name):
    _, _, ledger = golden_runs[name]
    meta, _ = make_golden.load(name)
    assert math.isclose(ledger.absorbed_j, meta["energy"]["absorbed_j"], rel_tol=SERIES_RTOL)
    assert math.isclose(ledger.stored_j, meta["energy"]["stored_j"], rel_tol=SERIES_RTOL)
    assert math.isclose(ledger.lost_j["top"], meta["energy"]["lost_j"]["top"], rel_tol=SERIES_RTOL)


def test_golden_files_say_what_made_them():
    for name in make_golden.NAMES:
        meta, series = make_golden.load(name)
        assert len(meta["git_commit"]) == 40 and meta["lasertwin_version"]
        assert list(series) == meta["columns"] and len(series["time_s"]) == 300  # 3 s at 100 fps
    base = json.loads((GOLDEN / "study_baseline.json").read_text())
    table = json.loads((GOLDEN / "study_trials.json").read_text())
    assert base["git_commit"] == table["git_commit"] and len(base["git_commit"]) == 40
    assert base["study"] == {"tissues": ["gelatin", "liver", "bone", "muscle"], "trials": 5, "controller": "adaptive", "seed": 0}
    labels = [lab for t in base["tissues"].values() for lab in t["trials"]]
    assert sorted(labels) == sorted(table["trials"]) and len(labels) == 20
    for t in base["tissues"].values():  # the mean is the mean of the trials it lists
        assert math.isclose(t["rmse_measured_k_mean"], float(np.mean(list(t["trials"].values()))), rel_tol=1e-12)
        assert t["rmse_measured_k_mean"] < ci_gate.MAX_RMSE_K


# ------------------------------------------------------------------------------ the study gate
def _summary_from_baseline(base: dict, shift_k: dict[str, float] | None = None) -> dict:
    """A summary.json content whose RMSEs are the baseline's, each tissue's trials moved by ``shift_k``."""
    shift_k = shift_k or {}
    tissues = {}
    for name, t in base["tissues"].items():
        d = shift_k.get(name, 0.0)
        trials = [{"label": lab, "rmse_measured_k": r + d} for lab, r in t["trials"].items()]
        tissues[name] = {"rmse_measured_k": {"mean": t["rmse_measured_k_mean"] + d, "sd": t["rmse_measured_k_sd"]},
                         "runaways": 0, "interlocks": 0, "trials": trials}
    return {"lasertwin_version": "x", "study": dict(base["study"]), "tissues": tissues}


@pytest.fixture(scope="module")
def baseline():
    return json.loads((GOLDEN / "study_baseline.json").read_text())


def _failed(findings):
    return [f.what for f in findings if not f.ok]


def test_gate_passes_the_baseline_itself(baseline):
    assert _failed(ci_gate.check_summary(_summary_from_baseline(baseline), baseline)) == []


@pytest.mark.parametrize("shift", [0.051, -0.051])
def test_gate_fails_a_move_of_more_than_0_05_k_either_way(baseline, shift):
    summary = _summary_from_baseline(baseline, {"liver": shift})
    bad = _failed(ci_gate.check_summary(summary, baseline, exact_k=None))
    assert len(bad) == 1 and bad[0].startswith("liver: mean RMSE") and "moved" in bad[0]


def test_gate_band_and_golden_regression(baseline):
    summary = _summary_from_baseline(baseline, {"bone": 0.049})
    assert _failed(ci_gate.check_summary(summary, baseline, exact_k=None)) == []  # inside the band
    bad = _failed(ci_gate.check_summary(summary, baseline))  # but not the golden table
    assert len(bad) == 1 and "golden regression" in bad[0] and bad[0].startswith("bone")
    tiny = _summary_from_baseline(baseline, {"bone": 5e-10})
    assert _failed(ci_gate.check_summary(tiny, baseline)) == []  # within 1e-9 K


def test_gate_fails_above_the_absolute_bound_runaways_and_other_studies(baseline):
    high = copy.deepcopy(baseline)
    high["tissues"]["gelatin"]["rmse_measured_k_mean"] = 3.02
    summary = _summary_from_baseline(baseline)
    summary["tissues"]["gelatin"]["rmse_measured_k"]["mean"] = 3.02
    bad = _failed(ci_gate.check_summary(summary, high, exact_k=None))
    assert len(bad) == 1 and "absolute bound" in bad[0]
    summary = _summary_from_baseline(baseline)
    summary["tissues"]["muscle"]["runaways"] = 1
    assert len(_failed(ci_gate.check_summary(summary, baseline))) == 1
    summary = _summary_from_baseline(baseline)
    summary["study"]["seed"] = 1
    assert "not the baseline's study" in _failed(ci_gate.check_summary(summary, baseline))[0]
    summary = _summary_from_baseline(baseline)
    del summary["tissues"]["liver"]
    assert _failed(ci_gate.check_summary(summary, baseline)) == ["liver: missing from the study"]
    summary = _summary_from_baseline(baseline)
    summary["tissues"]["liver"]["rmse_measured_k"]["mean"] = math.nan
    assert len(_failed(ci_gate.check_summary(summary, baseline, exact_k=None))) == 2  # NaN passes no bound


def test_gate_command_exit_codes(baseline, tmp_path, capsys):
    good, bad = tmp_path / "good", tmp_path / "bad"
    for folder, shift in ((good, 0.0), (bad, -0.06)):
        folder.mkdir()
        (folder / "summary.json").write_text(json.dumps(_summary_from_baseline(baseline, {"muscle": shift})))
    base = str(GOLDEN / "study_baseline.json")
    assert ci_gate.main([str(good), "--baseline", base]) == 0
    assert ci_gate.main([str(bad), "--baseline", base]) == 1
    out = capsys.readouterr().out
    assert "study gate: OK" in out and "FAIL muscle: mean RMSE" in out
    assert ci_gate.main([str(tmp_path / "none"), "--baseline", base]) == 2
    assert ci_gate.main([str(good), "--baseline", base, "--tolerance-k", "-1"]) == 2
    assert ci_gate.main([str(good), "--baseline", str(tmp_path / "new.json"), "--update"]) == 0
    written = json.loads((tmp_path / "new.json").read_text())
    assert written["tissues"]["muscle"]["trials"] == baseline["tissues"]["muscle"]["trials"]


# ------------------------------------------------------------------------ the CSV comparison
def _write_study(folder: Path, rows: int = 5) -> None:
    (folder / "trials").mkdir(parents=True)
    t = np.arange(rows) * 0.01
    for k, label in enumerate(("gelatin_0", "bone_0")):
        table = np.column_stack([t, 20.0 + k + np.sqrt(t + 1.0), np.where(t > 0.02, 1e-3 * t, np.nan)])
        np.savetxt(folder / "trials" / f"{label}.csv", table, delimiter=",", header="time_s,t_true_c,x",
                   comments="", fmt="%.9g")


def test_compare_study_byte_identical_numeric_and_different(tmp_path, capsys):
    study = tmp_path / "study"
    _write_study(study)
    golden = tmp_path / "golden.json"
    assert compare_study.main([str(study), "--golden", str(golden), "--write"]) == 0
    assert compare_study.main([str(study), "--golden", str(golden)]) == 0
    assert "2/2 byte-identical" in capsys.readouterr().out
    ref = tmp_path / "ref"
    _write_study(ref)
    csv = study / "trials" / "bone_0.csv"
    lines = csv.read_text().splitlines()
    cells = lines[2].split(",")
    value = float(cells[1])
    cells[1] = f"{value * (1 + 1e-9):.12g}"  # a change in the last digits: numerically equal
    lines[2] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    assert compare_study.main([str(study), "--golden", str(golden), "--reference", str(ref)]) == 1
    assert compare_study.main([str(study), "--golden", str(golden), "--reference", str(ref), "--numeric-ok"]) == 0
    assert "numeric   bone_0" in capsys.readouterr().out
    cells[1] = f"{value + 1e-6:.12g}"  # a micro-kelvin: a real difference
    lines[2] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    assert compare_study.main([str(study), "--golden", str(golden), "--reference", str(ref), "--numeric-ok"]) == 1
    out = capsys.readouterr().out
    assert "DIFFERS   bone_0" in out and "t_true_c" in out
    (study / "trials" / "gelatin_0.csv").unlink()
    assert compare_study.main([str(study), "--golden", str(golden), "--numeric-ok"]) == 1
    assert compare_study.main([str(tmp_path / "nothing"), "--golden", str(golden)]) == 2
