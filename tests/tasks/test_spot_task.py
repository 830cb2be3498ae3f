"""The spot task's exact rules, without a bench: r(t), its ranges, the metrics of known series.

r(t) is a linear ramp from the initial temperature to the target over ``ramp_s``, then the
target; the loop asks for it one float at a time and the metrics for whole arrays, and the two
must agree to the bit.  The metrics are checked on series whose RMSE, settling time and time
over the limit are known by hand.  (Gaps found by mutation testing, docs/testing.md.)
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.tasks.spot import SPOT_COLUMNS, Profile, SpotTask, rmse, spot_metrics


def _closed_form(t, initial_c, target_c, ramp_s):
    return target_c if ramp_s == 0.0 else initial_c + (target_c - initial_c) * min(max(t / ramp_s, 0.0), 1.0)


@pytest.mark.parametrize("ramp_s", [0.0, 1.0, 2.5, 20.0])
def test_reference_is_the_ramp_then_the_hold_one_float_or_an_array_alike(ramp_s):
    p = Profile(target_c=50.0, ramp_s=ramp_s, hold_s=1.0)
    t = np.array([-1.0, 0.0, 0.01, 0.5, 1.0, 2.0, ramp_s, ramp_s + 0.5, 30.0])
    scalars = [p.reference_c(float(x), 20.0) for x in t]
    assert all(type(v) is float for v in scalars)
    assert scalars == pytest.approx([_closed_form(x, 20.0, 50.0, ramp_s) for x in t], rel=1e-15)
    as_array = p.reference_c(t, 20.0)
    assert as_array.dtype == np.float64 and as_array.shape == t.shape
    np.testing.assert_array_equal(as_array, scalars)
    # integer times are times too (a float result, never an integer array)
    ints = p.reference_c(np.array([0, 1, 3]), 20.0)
    assert ints.dtype == np.float64
    np.testing.assert_array_equal(ints, [_closed_form(x, 20.0, 50.0, ramp_s) for x in (0.0, 1.0, 3.0)])
    zero_d = p.reference_c(np.float64(0.5), 20.0)
    assert type(zero_d) is float and zero_d == scalars[3]


def test_a_zero_ramp_is_the_target_at_once_whatever_the_target():
    p = Profile(target_c=50.5, ramp_s=0.0, hold_s=1.0)
    assert p.reference_c(0.0, 20.0) == 50.5
    np.testing.assert_array_equal(p.reference_c(np.array([0, 1, 2]), 20.0), [50.5, 50.5, 50.5])
    assert p.duration_s == 1.0


def test_profile_ranges_are_the_documented_ones_with_units():
    for name, ok, bad in (("target_c", (0.0, 100.0), (-1e-9, 100.001)),
                          ("ramp_s", (0.0, 3600.0), (-1e-9, 3600.001)),
                          ("hold_s", (1e-9, 3600.0), (0.0, 3600.001))):  # a hold of zero length is no trial
        unit = "[degC]" if name == "target_c" else "[s]"
        for value in ok:
            assert getattr(Profile(**{name: value}), name) == value
        for value in bad:
            with pytest.raises(ParameterError, match=rf"^{name}=.* is invalid: allowed .*{re.escape(unit)}$"):
                Profile(**{name: value})


def test_spot_task_rejects_what_is_not_a_profile_or_a_temperature():
    with pytest.raises(ParameterError, match=r"^profile=50\.0 is invalid: allowed a lasertwin\.tasks\.spot\.Profile$"):
        SpotTask(50.0, 20.0)
    with pytest.raises(ParameterError, match=r"^initial_c=nan is invalid: allowed a finite number \[degC\]"):
        SpotTask(Profile(), math.nan)
    task = SpotTask(Profile(ramp_s=1.0, hold_s=2.0), 20, max_temperature_c=55)
    assert (task.initial_c, task.max_temperature_c, task.duration_s) == (20.0, 55.0, 3.0)
    assert task.columns == SPOT_COLUMNS


def _series(t, true, profile, initial_c=20.0):
    r = profile.reference_c(t, initial_c)
    return {"time_s": t, "reference_c": r, "reference_measured_c": r, "t_true_c": true, "t_measured_c": true,
            "d_f_actual_m": np.full(t.size, 0.25)}


def test_the_hold_starts_at_the_end_of_the_ramp():
    p = Profile(target_c=50.0, ramp_s=1.0, hold_s=1.0)
    t = np.arange(200) * 0.01
    r = p.reference_c(t, 20.0)
    true = r.copy()
    true[100] += 3.0  # one sample 3 K hot exactly at t = ramp_s, the hold's first sample
    m = spot_metrics(_series(t, true, p), p)
    assert m["hold_rmse_true_k"] == pytest.approx(3.0 / math.sqrt(100), rel=1e-12)
    assert m["rmse_true_k"] == pytest.approx(3.0 / math.sqrt(200), rel=1e-12)
    assert m["settling_time_s"] == pytest.approx(0.01, abs=1e-12)  # in the band from the next sample on


def test_settled_means_within_one_kelvin_inclusive_and_from_the_start_if_never_out():
    p = Profile(target_c=50.0, ramp_s=1.0, hold_s=1.0)
    t = np.arange(200) * 0.01
    r = p.reference_c(t, 20.0)
    # exactly 1 K off through the hold is in the band: settled at the hold's start
    assert spot_metrics(_series(t, r + 1.0, p), p)["settling_time_s"] == 0.0
    assert spot_metrics(_series(t, r, p), p)["settling_time_s"] == 0.0
    # out of the band in the ramp only does not count
    true = np.where(t < 1.0, r + 5.0, r)
    assert spot_metrics(_series(t, true, p), p)["settling_time_s"] == 0.0
    # out of the band at the last sample: never settled
    true = r.copy()
    true[-1] += 1.5
    assert math.isnan(spot_metrics(_series(t, true, p), p)["settling_time_s"])


def test_rmse_is_over_the_entries_where_both_are_finite():
    a = np.array([1.0, 2.0, np.nan, 4.0, 5.0])
    b = np.array([0.0, 2.0, 3.0, np.inf, 2.0])
    assert rmse(a, b) == pytest.approx(math.sqrt((1.0 + 0.0 + 9.0) / 3.0), rel=1e-15)
    assert rmse(b, a) == rmse(a, b)
    assert math.isnan(rmse(np.array([np.nan]), np.array([1.0])))


def test_finish_fills_time_and_reference_and_counts_the_time_over_the_limit():
    p = Profile(target_c=50.0, ramp_s=1.0, hold_s=1.0)
    task = SpotTask(p, 20.0, max_temperature_c=55.0)
    n = 200
    true = np.full(n, 50.0)
    true[120:137] = 56.0  # 17 frames over 55 degC
    true[150] = 55.0  # at the limit is not over it
    s = {"time_s": np.full(n, np.nan), "reference_c": np.full(n, np.nan), "reference_measured_c": np.full(n, 50.0),
         "t_true_c": true, "t_measured_c": true.copy(), "d_f_actual_m": np.linspace(0.2, 0.3, n)}
    m = task.finish(s, 0.01)
    np.testing.assert_array_equal(s["time_s"], np.arange(n) * 0.01)
    np.testing.assert_array_equal(s["reference_c"], p.reference_c(np.arange(n) * 0.01, 20.0))
    assert m["time_over_limit_s"] == pytest.approx(0.17, abs=1e-12)
    assert m["max_true_c"] == 56.0 and m["overshoot_k"] == 6.0
    assert (m["d_f_min_m"], m["d_f_max_m"]) == (0.2, 0.3)


def test_start_asks_a_copy_of_the_controller_about_the_untouched_specimen_at_t0():
    # the first command is what the controller would ask on a frame of the specimen at its initial
    # temperature at t = 0 (no Laplacian, r(0)); the controller itself is not advanced
    from types import SimpleNamespace

    from lasertwin.physics.optics.focus import FocusMap
    from lasertwin.physics.optics import GaussianBeam

    class Recording:
        def __init__(self):
            self.inputs = []

        def update(self, m, limits):
            self.inputs.append((m, limits))
            return 0.5 * (limits.low_w_per_m2 + limits.high_w_per_m2)

        def reset(self):
            pass

        def state(self):
            return {}

    focus = FocusMap(GaussianBeam(), (0.01, 0.5))
    bench = SimpleNamespace(focus=focus)
    p = Profile(target_c=50.0, ramp_s=2.0, hold_s=1.0)
    controller = Recording()
    command = SpotTask(p, 21.5).start(bench, controller)
    assert controller.inputs == []  # a copy was asked
    assert command.d_f_m == focus.distance_m(0.5 * (focus.limits.low_w_per_m2 + focus.limits.high_w_per_m2))[0]
    # what it asked: a Spy's copy is itself, so its inputs show
    seen = []

    class Spy(Recording):
        def __deepcopy__(self, memo):
            seen.append(self)
            return self

    spy = Spy()
    SpotTask(p, 21.5).start(bench, spy)
    (m, limits), = spy.inputs
    assert (m.time_s, m.t_peak_c, m.laplacian_k_per_m2, m.reference_c) == (0.0, 21.5, 0.0, 21.5)
    assert limits == focus.limits and seen == [spy]


def test_the_reference_law_ramps_linearly_then_holds():
    from lasertwin.tasks.spot import reference_c

    assert reference_c(-1.0, 20.0, 50.0, 10.0) == 20.0  # before the shutter opens: the start
    assert reference_c(0.0, 20.0, 50.0, 10.0) == 20.0
    assert reference_c(2.5, 20.0, 50.0, 10.0) == pytest.approx(27.5)  # 3 K/s
    assert reference_c(10.0, 20.0, 50.0, 10.0) == 50.0
    assert reference_c(1e4, 20.0, 50.0, 10.0) == 50.0  # the hold
    assert reference_c(3.0, 20.0, 50.0, 0.0) == 50.0  # no ramp: the target at once
    assert reference_c(5.0, 60.0, 50.0, 10.0) == pytest.approx(55.0)  # a ramp down is a ramp too
