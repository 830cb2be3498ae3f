"""Predictive studies and the ablation (lasertwin.apps.calibrate.predictive, .ablation)."""

import math

import numpy as np
import pytest

from lasertwin.apps.calibrate.ablation import ablation_rows
from lasertwin.apps.calibrate.predictive import placement, predictive_rows, prior_draws
from lasertwin.apps.trial import SpotTaskConfig, TrialConfig
from lasertwin.apps.unknowns import apply_unknowns, get_unknowns
from lasertwin.bench.config import BenchConfig
from lasertwin.physics.tissue import get_tissue, sample_specimen
from lasertwin.tasks.errors import ERROR_KEYS
from lasertwin.tasks.spot import Profile

SHORT = SpotTaskConfig(Profile(ramp_s=2.0, hold_s=2.0))


def _trials(tissue, values, seq, n=2):
    out = []
    for child in seq.spawn(n):
        s, c = child.spawn(2)
        cfg = TrialConfig(bench=BenchConfig(specimen=sample_specimen(tissue, np.random.default_rng(s)),
                                            seed=int(c.generate_state(1)[0]), fidelity="fast"), task=SHORT)
        out.append(apply_unknowns(cfg, values))
    return out


def test_prior_draws_lie_in_the_priors_and_are_seeded():
    us = get_unknowns(["laser_power", "surface_h", "absorption"])
    a = prior_draws(us, 200, np.random.default_rng(1), tissue="bone")
    assert a == prior_draws(us, 200, np.random.default_rng(1), tissue="bone")
    for u in us:
        lo, hi = u.bounds("bone")
        v = np.array([d[u.name] for d in a])
        assert lo <= v.min() and v.max() <= hi
    # a log-uniform prior puts half its draws below the geometric mean of its ends
    h = np.array([d["surface_h"] for d in a])
    assert 0.4 < np.mean(h < math.sqrt(10.0 * 500.0)) < 0.6


def test_predictive_rows_and_the_placement_of_the_paper():
    draws = [{"laser_power": 0.7}, {"laser_power": 1.05}]
    rows = predictive_rows(draws, ["gelatin"], _trials, seed=0, progress=False)
    assert [r["draw"] for r in rows] == [0, 1] and all(r["failed"] == 0 for r in rows)
    assert all(set(ERROR_KEYS) <= set(r) for r in rows)
    # more power heats faster: the initial overshoot grows with it
    assert rows[1]["initial_overshoot_k"] > rows[0]["initial_overshoot_k"]
    place = placement(rows, paper={"gelatin": (1e3, 1.0)})[0]
    assert place["paper_rmse_mean_k_quantile"] == 1.0 and place["paper_rmse_mean_k_inside_pi90"] is False
    assert place["paper_rmse_mean_k_outside_by_k"] == pytest.approx(1e3 - place["rmse_mean_k_q95"])
    inside = placement(rows, paper={"gelatin": (place["rmse_mean_k_median"], 0.1)})[0]
    assert inside["paper_rmse_mean_k_inside_pi90"] and inside["paper_rmse_mean_k_outside_by_k"] == 0.0


def test_ablation_reruns_the_same_specimens_with_one_switch_off():
    rows = ablation_rows({"more power": {"beam.power_w": 1.0}, "same": {}}, ["gelatin"], _trials, seed=0, progress=False)
    by = {r["variant"]: r for r in rows}
    assert by["all on"]["delta_rmse_mean_k"] == 0.0
    assert by["same off"]["rmse_mean_k"] == by["all on"]["rmse_mean_k"]  # same specimens, same seeds
    assert by["more power off"]["delta_rmse_mean_k"] != 0.0
