"""ABC-SMC to a stated convergence criterion (lasertwin.apps.calibrate.converge)."""

import numpy as np
import pytest

from lasertwin.apps.calibrate.converge import Convergence, Generation, convergence_test, run_until_converged
from lasertwin.exceptions import ParameterError


def _gen(i, eps, trials, median, width=1.0):
    return Generation(i, eps, trials // 5, trials, 0.5, (median,), (median - width / 2,), (median + width / 2,))


def test_not_converged_before_the_trial_budget_even_if_epsilon_stalls():
    conv = Convergence(min_trials=2000)
    ok, why = convergence_test([_gen(0, 1.0, 900, 0.0), _gen(1, 0.99, 1800, 0.0)], conv)
    assert not ok and "fewer than 2000" in why


def test_not_converged_while_epsilon_falls_at_a_good_acceptance():
    conv = Convergence(min_trials=100, eps_ratio=0.9, min_acceptance=0.05)
    ok, why = convergence_test([_gen(0, 1.0, 900, 0.0), _gen(1, 0.85, 1800, 0.0)], conv)
    assert not ok and "epsilon still falling" in why
    starved = Generation(1, 0.85, 360, 1800, 0.01, (0.0,), (-0.5,), (0.5,))
    ok, why = convergence_test([_gen(0, 1.0, 900, 0.0), starved], conv)
    assert ok and "acceptance" in why


def test_not_converged_while_the_posterior_narrows():
    conv = Convergence(min_trials=100, width_change=0.2)
    ok, why = convergence_test([_gen(0, 1.0, 900, 0.0, width=1.0), _gen(1, 0.99, 1800, 0.0, width=0.7)], conv)
    assert not ok and "narrowing" in why


def test_not_converged_while_the_posterior_moves():
    conv = Convergence(min_trials=100, eps_ratio=0.9, median_shift=0.1)
    ok, why = convergence_test([_gen(0, 1.0, 900, 0.0), _gen(1, 0.95, 1800, 0.2)], conv)  # moved 0.2 of its width
    assert not ok and "still moving" in why


def test_converged_when_epsilon_stalls_and_the_medians_hold_after_the_budget():
    conv = Convergence(min_trials=1000, eps_ratio=0.9, median_shift=0.1)
    ok, why = convergence_test([_gen(0, 1.0, 900, 0.0), _gen(1, 0.95, 1800, 0.05)], conv)
    assert ok and "1800 model trials" in why


def test_not_converged_while_the_weights_are_degenerate():
    """The session-7 run's failure: 60 particles whose weights sum to an effective two.  A median
    read off two particles cannot be said to have stopped moving."""
    conv = Convergence(min_trials=1000, eps_ratio=0.9, median_shift=0.1, min_ess=0.25)
    stalled = [_gen(0, 1.0, 900, 0.0), _gen(1, 0.95, 1800, 0.05)]
    degenerate = Generation(1, 0.95, 360, 1800, 0.5, (0.05,), (-0.45,), (0.55,), particles=60, ess=2.0)
    ok, why = convergence_test([stalled[0], degenerate], conv)
    assert not ok and "degenerate" in why and "2.0 of 60" in why
    healthy = Generation(1, 0.95, 360, 1800, 0.5, (0.05,), (-0.45,), (0.55,), particles=60, ess=15.0)
    assert convergence_test([stalled[0], healthy], conv)[0]  # 15 >= 0.25 x 60
    assert not convergence_test([stalled[0], Generation(*healthy.__dict__.values())], Convergence(min_trials=1000, min_ess=0.3))[0]


def test_bad_criteria_are_refused():
    with pytest.raises(ParameterError, match="eps_ratio"):
        Convergence(eps_ratio=1.0)
    with pytest.raises(ParameterError, match="min_trials"):
        Convergence(min_trials=0)
    with pytest.raises(ParameterError, match="min_ess"):
        Convergence(min_ess=1.5)


def _model(p):
    return {"m": p["a"] + 0.3 * np.random.standard_normal()}


def test_a_noisy_model_converges_on_its_noise_floor_and_a_resumed_run_keeps_its_generations(tmp_path):
    """With scatter 0.3 on the statistic, epsilon cannot fall much below it: the run stops once it
    stalls, and its posterior holds the observed value."""
    conv = Convergence(min_trials=50, eps_ratio=0.8, median_shift=0.3, width_change=0.5, min_acceptance=0.2,
                       max_generations=10)
    db = tmp_path / "abc.db"
    first, hist1, ok1, _ = run_until_converged(_model, {"a": (0.0, 5.0)}, {"m": 2.0}, db, population=30, trials_per_run=1,
                                               conv=Convergence(min_trials=50, max_generations=2), progress=False)
    assert len(hist1) == 2 and not ok1
    post, hist, ok, why = run_until_converged(_model, {"a": (0.0, 5.0)}, {"m": 2.0}, db, population=30, trials_per_run=1,
                                              conv=conv, progress=False)
    assert hist[:2] == hist1  # the resumed run counts the generations it found
    assert ok, why
    assert hist[-1].epsilon / hist[-2].epsilon > 0.8 or hist[-1].acceptance_rate < 0.2
    assert hist[-1].q05[0] < 2.0 < hist[-1].q95[0]
    eps = [g.epsilon for g in hist]
    assert eps[0] > eps[-1]


def test_unknowns_of_very_different_scales_run_on_the_unit_cube_and_come_back_in_their_units(tmp_path):
    """A waist of 1e-4 m beside an acceleration of a few m/s^2: scipy's normal kernel would call
    such a covariance singular; scaled to [0, 1] the run goes on, and the posterior is in units."""
    def model(p):
        return {"m": p["w"] * 1e4 + p["a"] + 0.05 * np.random.standard_normal()}

    bounds = {"w": (1.4e-4, 2.0e-4), "a": (1.0, 5.0), "c": (0.0, 1e-3)}
    post, hist, _, _ = run_until_converged(model, bounds, {"m": 4.0}, tmp_path / "abc.db", population=20, trials_per_run=1,
                                           conv=Convergence(min_trials=10, max_generations=3), progress=False)
    assert len(hist) == 3
    for j, (lo, hi) in enumerate(bounds.values()):
        assert lo <= post.samples[:, j].min() and post.samples[:, j].max() <= hi
        assert lo <= hist[-1].median[j] <= hi
