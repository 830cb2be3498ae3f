"""The controllers on a first-order plant dy/dt = -a_p (y - T0) + b u, whose gain b the controller
does not know: MRAC theory says the tracking error goes to zero (to the dead zone) and the
Lyapunov function V = e^2/2 + (b/2) sum(a~^2/gamma) never increases."""

import math

import numpy as np
import pytest

from lasertwin.control.builtin import PAPER_INITIAL_COEFFICIENTS, AdaptiveConfig, AdaptiveController, ControllerInput, FixedIntensityController, IntensityLimits, PIConfig, PIController
from lasertwin.exceptions import ParameterError

T0 = 21.0
DT = 0.01
WIDE = IntensityLimits(0.0, 1e9)


def ramp(t):
    return T0 + 29.0 * min(t / 20.0, 1.0)


def simulate(controller, b_kw, a_p=0.05, t_end=200.0, limits=WIDE, reference=ramp, record=None, ambient=T0):
    """Exact zero-order-hold discretisation of the plant; u in [W/m^2], b_kw in [K/s per kW/m^2]."""
    y = T0
    errors = []
    decay = math.exp(-a_p * DT)
    for k in range(int(round(t_end / DT))):
        t = k * DT
        r = reference(t)
        u = limits.clip(controller.update(ControllerInput(t, y, 0.0, r), limits))[0]
        if record is not None:
            record(t, y, controller)
        y_ss = ambient + b_kw * u / 1e3 / a_p
        y = y_ss + (y - y_ss) * decay
        errors.append(y - reference(t + DT))
    return np.array(errors)


@pytest.mark.parametrize("b_kw", [0.3, 1.0, 3.0])
def test_adaptive_error_goes_to_dead_zone_and_coefficients_stay_bounded(b_kw):
    config = AdaptiveConfig(reference_time_constant_s=1.0)
    ctrl = AdaptiveController(config)
    errors = simulate(ctrl, b_kw)
    # over the last 20 s of the hold the error sits inside the dead zone (plus one step of drift)
    assert np.abs(errors[-2000:]).max() < config.dead_zone_k + 0.02
    assert np.all(np.isfinite(ctrl.coefficients))
    assert np.all(ctrl.coefficients >= np.array(config.lower))
    assert np.all(ctrl.coefficients <= np.array(config.upper))


def test_lyapunov_function_never_increases():
    # No dead zone, no projection active, reference model dy_m/dt = a_m (r - y_m), f = 0, and a
    # plant dy/dt = -a_p y + b u (ambient 0 degC) so that exact model matching exists.
    a_p, b_kw, tau = 0.05, 1.0, 1.0
    a_m = 1.0 / tau
    gains = np.array([2e-3, 2e-2, 2e-3])
    ctrl = AdaptiveController(
        AdaptiveConfig(reference_time_constant_s=tau, dead_zone_k=0.0, gains=tuple(gains), lower=(-9, -9, -9), upper=(9, 9, 9))
    )
    ideal = np.array([(a_p - a_m) / b_kw, 0.0, a_m / b_kw])  # model matching (module docstring)
    values = []

    def record(t, y, c):
        if c.model_c is None:
            return
        e = y - c.model_c
        mis = (c.coefficients - ideal)[[0, 2]]
        values.append(0.5 * e * e + 0.5 * b_kw * np.sum(mis**2 / gains[[0, 2]]))
        errors.append(e)

    errors = []

    simulate(ctrl, b_kw, a_p=a_p, t_end=60.0, record=record, ambient=0.0)
    v = np.array(values)
    # dV/dt = -a_m e^2 <= 0 in continuous time; the 10 ms discretisation allows a rise of O(dt^2).
    assert np.max(np.diff(v)) < 1e-4 * v[0]
    # V bounded and dV/dt = -a_m e^2 integrable: e -> 0 (Barbalat), parameters need not converge.
    assert abs(errors[-1]) < 0.01 and np.abs(errors[-500:]).max() < 0.05


def test_saturation_does_not_wind_the_coefficients_up():
    # The plant cannot reach 50 degC with at most 5 kW/m^2: b u/a_p = 1 * 5 / 0.05 = 100 K? use b=0.1 -> 10 K
    limits = IntensityLimits(0.0, 5e3)
    ctrl = AdaptiveController(AdaptiveConfig(reference_time_constant_s=1.0))
    snapshots = []
    simulate(ctrl, b_kw=0.1, t_end=150.0, limits=limits, record=lambda t, y, c: snapshots.append(c.coefficients.copy()))
    snaps = np.array(snapshots)
    # once the request stays above the limit, the coefficients stop moving in the windup direction
    late = snaps[int(60 / DT):]
    assert np.ptp(late, axis=0).max() < 1e-9
    # Eq. 3's initial coefficients ask 24 kW/m^2 at the first frame, above the 5 kW/m^2 that can be
    # delivered, and the plant stays below the model, so every update pushes up into the limit:
    # the coefficients never leave their initial values, and the request is theirs exactly
    # (a_T T + a_r r with T = 21 + b u_max / a_p = 31 degC, r = 50 degC)
    np.testing.assert_array_equal(snaps, np.tile(np.array(ctrl.config.initial), (len(snaps), 1)))
    m = ControllerInput(150.0, 31.0, 0.0, 50.0)
    a_t, _, a_r = ctrl.config.initial
    assert ctrl.update(m, limits) == pytest.approx((a_t * 31.0 + a_r * 50.0) * 1e3, rel=1e-12)
    np.testing.assert_array_equal(ctrl.coefficients, np.array(ctrl.config.initial))


def test_dead_zone_ignores_camera_noise():
    ctrl = AdaptiveController(AdaptiveConfig(dead_zone_k=0.1))
    rng = np.random.default_rng(3)
    for k in range(1000):
        noise = rng.normal(0.0, 0.03)  # NETD 30 mK; |noise| < 0.1 K except once in ~1e4 draws
        ctrl.update(ControllerInput(k * DT, 40.0 + float(np.clip(noise, -0.09, 0.09)), 0.0, 40.0), WIDE)
    assert np.array_equal(ctrl.coefficients, np.array(PAPER_INITIAL_COEFFICIENTS))


def test_paper_units_of_eq3():
    # I = a_T T + a_f f + a_r r with T, r in degC, f in K/mm^2, I in kW/m^2.
    ctrl = AdaptiveController()
    u = ctrl.update(ControllerInput(0.0, 21.0, -2.0e6, 21.0), WIDE)
    assert math.isclose(u, (0.152 * 21 - 0.288 * (-2.0) + 21.0) * 1e3, rel_tol=1e-12)


@pytest.mark.parametrize("b_kw", [0.3, 3.0])
def test_pi_tracks_without_steady_error(b_kw):
    ctrl = PIController(PIConfig(kp_w_per_m2_k=1e3, ki_w_per_m2_k_s=5e2, initial_w_per_m2=1e3))
    errors = simulate(ctrl, b_kw)
    assert np.abs(errors[-2000:]).max() < 0.02


def test_pi_integrator_is_clamped_at_saturation():
    limits = IntensityLimits(0.0, 5e3)
    ctrl = PIController()
    simulate(ctrl, b_kw=0.1, t_end=100.0, limits=limits)
    assert ctrl.integral_w_per_m2 <= limits.high_w_per_m2


def test_fixed_intensity_ignores_the_camera():
    ctrl = FixedIntensityController(7e3)
    assert ctrl.update(ControllerInput(0.0, 90.0, 0.0, 50.0), WIDE) == 7e3


@pytest.mark.parametrize(
    "field,value",
    [("t_peak_c", float("nan")), ("laplacian_k_per_m2", float("inf")), ("reference_c", float("nan")), ("time_s", float("nan"))],
)
def test_bad_measurement_is_rejected_and_state_kept(field, value):
    ctrl = AdaptiveController()
    ctrl.update(ControllerInput(0.0, 21.0, 0.0, 21.0), WIDE)
    before = ctrl.coefficients.copy()
    kwargs = dict(time_s=0.01, t_peak_c=30.0, laplacian_k_per_m2=0.0, reference_c=21.0)
    kwargs[field] = value
    with pytest.raises(ParameterError, match=field):
        ctrl.update(ControllerInput(**kwargs), WIDE)
    assert np.array_equal(ctrl.coefficients, before)


def test_time_must_advance():
    ctrl = AdaptiveController()
    ctrl.update(ControllerInput(1.0, 21.0, 0.0, 21.0), WIDE)
    with pytest.raises(ParameterError, match="time_s"):
        ctrl.update(ControllerInput(1.0, 21.0, 0.0, 21.0), WIDE)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(gains=(-1.0, 0.0, 0.0)), "gains"),
        (dict(initial=(0.152, -0.288, 9.0)), "initial"),
        (dict(dead_zone_k=-0.1), "dead_zone_k"),
        (dict(reference_time_constant_s=float("nan")), "reference_time_constant_s"),
        (dict(gains=(1.0, 2.0)), "gains"),
    ],
)
def test_bad_adaptive_config(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        AdaptiveConfig(**kwargs)


def test_bad_limits_and_pi_config():
    with pytest.raises(ParameterError, match="high_w_per_m2"):
        IntensityLimits(5.0, 1.0)
    with pytest.raises(ParameterError, match="kp_w_per_m2_k"):
        PIConfig(kp_w_per_m2_k=-1.0)
    with pytest.raises(ParameterError, match="intensity_w_per_m2"):
        FixedIntensityController(0.0)


# -- the laws themselves (lasertwin.control.builtin.adaptive_law, pi_law, fixed_law): what a wrong twin would show --

def _adaptive_step(e_k, laplacian_k_per_m2, last_side=0, dead_zone_k=0.0, coefficients=(0.1, -0.3, 1.0)):
    """(coefficients before, after, phi) of one adaptation step of the law at T_peak = 40 degC."""
    from lasertwin.control.builtin import adaptive_law

    a = np.array(coefficients, dtype=float)
    before = a.copy()
    gains, lower, upper = np.array([2e-3, 2e-2, 2e-3]), np.full(3, -100.0), np.full(3, 100.0)
    t_peak, r = 40.0, 40.0 - e_k
    adaptive_law(a, gains, lower, upper, dead_zone_k, 0.0, 0.0, last_side, math.nan, 0.01, t_peak, laplacian_k_per_m2, r)
    return before, a, np.array([t_peak, laplacian_k_per_m2 / 1e6, r])


@pytest.mark.parametrize("e_k", [2.0, -2.0])
@pytest.mark.parametrize("laplacian_k_per_m2", [3.0e5, -3.0e5])
def test_each_coefficient_moves_the_way_that_lowers_the_error(e_k, laplacian_k_per_m2):
    # too hot (e > 0): every term a_i phi_i of Eq. 3 must fall (less light), too cold: rise; the
    # Laplacian's term too, whichever its sign (a sign slip in its update breaks one of the four)
    before, after, phi = _adaptive_step(e_k, laplacian_k_per_m2)
    change = (after - before) * phi
    assert np.all(np.sign(change) == -np.sign(e_k)), change
    # and by exactly -gamma e phi dt (gradient of e^2/2 scaled by the gains)
    np.testing.assert_allclose(after - before, -np.array([2e-3, 2e-2, 2e-3]) * e_k * phi * 0.01, rtol=1e-12)
    assert np.sign(after[1] - before[1]) == -np.sign(e_k) * np.sign(laplacian_k_per_m2)


def test_the_adaptation_shrinks_the_error_by_the_dead_zone_and_skips_steps_into_saturation():
    before, after, phi = _adaptive_step(0.5, 1e5, dead_zone_k=0.2)
    np.testing.assert_allclose(after - before, -np.array([2e-3, 2e-2, 2e-3]) * 0.3 * phi * 0.01, rtol=1e-12)
    before, after, _ = _adaptive_step(0.15, 1e5, dead_zone_k=0.2)
    assert np.array_equal(before, after)  # inside the dead zone: nothing moves
    # saturated high: a step that asks for more light (too cold) is skipped, one for less is taken
    before, after, _ = _adaptive_step(-1.0, 1e5, last_side=1)
    assert np.array_equal(before, after)
    before, after, _ = _adaptive_step(1.0, 1e5, last_side=1)
    assert not np.array_equal(before, after)
    before, after, _ = _adaptive_step(1.0, 1e5, last_side=-1)
    assert np.array_equal(before, after)
    before, after, _ = _adaptive_step(-1.0, 1e5, last_side=-1)
    assert not np.array_equal(before, after)


def test_the_adaptation_is_projected_onto_the_bounds_and_the_first_frame_does_not_adapt():
    from lasertwin.control.builtin import adaptive_law

    a = np.array([0.0, -1.0, 1.0])
    adaptive_law(a, np.full(3, 1e3), np.array([-0.5, -2.0, 0.5]), np.array([0.5, 0.0, 1.5]), 0.0, 0.0, 0.0, 0, math.nan,
                 1.0, 60.0, 1e6, 40.0)
    assert a.tolist() == [-0.5, -2.0, 0.5]  # each clipped at the bound it ran into
    a = np.array([0.1, -0.3, 1.0])
    request, model, e = adaptive_law(a, np.full(3, 1.0), np.full(3, -9.0), np.full(3, 9.0), 0.0, 0.0, math.nan, 0,
                                     math.nan, 5.0, 60.0, 0.0, 40.0)
    assert a.tolist() == [0.1, -0.3, 1.0] and model == 40.0 and e == 20.0  # no previous frame: dt = 0


def test_eq3_request_reads_the_laplacian_in_k_per_mm2_and_gives_w_per_m2():
    ctrl = AdaptiveController()
    a_t, a_f, a_r = PAPER_INITIAL_COEFFICIENTS
    for lap in (4.0e5, -4.0e5):
        ctrl.reset()
        request = ctrl.update(ControllerInput(0.0, 30.0, lap, 35.0), WIDE)
        assert request == pytest.approx((a_t * 30.0 + a_f * lap / 1e6 + a_r * 35.0) * 1e3, rel=1e-12)


def test_the_reference_model_relaxes_to_r_with_its_time_constant():
    ctrl = AdaptiveController(AdaptiveConfig(reference_time_constant_s=2.0))
    ctrl.update(ControllerInput(0.0, 20.0, 0.0, 20.0), WIDE)
    assert ctrl.model_c == 20.0  # the first frame starts the model at r
    ctrl.update(ControllerInput(1.0, 20.0, 0.0, 30.0), WIDE)
    assert ctrl.model_c == pytest.approx(30.0 - 10.0 * math.exp(-0.5), rel=1e-12)
    assert ctrl.error_k == pytest.approx(20.0 - ctrl.model_c, rel=1e-12)


def test_pi_law_integrates_the_error_unless_that_winds_into_saturation():
    from lasertwin.control.builtin import pi_law

    request, integral, err = pi_law(1e3, 0.0, 100.0, 50.0, 0.1, 38.0, 40.0, 0.0, 1e6)
    assert integral == pytest.approx(1e3 + 50.0 * 2.0 * 0.1) and request == pytest.approx(integral + 200.0)
    assert err == -2.0
    # a request past the top: a too-cold error (more light) is not integrated; past the bottom, a too-hot one
    assert pi_law(1e3, 0.0, 1e6, 50.0, 0.1, 38.0, 40.0, 0.0, 1e4)[1] == 1e3
    assert pi_law(1e3, 0.0, 1e6, 50.0, 0.1, 42.0, 40.0, 0.0, 1e4)[1] == 1e3
    # and the integral stays within the limits
    assert pi_law(1e3, 0.0, 0.0, 50.0, 0.1, 42.0, 40.0, 5e3, 1e9)[1] == 5e3
    assert pi_law(5e3, 0.0, 0.0, 5e5, 0.1, 40.0, 40.0, 0.0, 2e3)[1] == 2e3
    assert pi_law(1e3, math.nan, 100.0, 50.0, 7.0, 38.0, 40.0, 0.0, 1e6)[1] == 1e3  # first frame: dt = 0


def test_fixed_law_asks_the_same_whatever_the_frame():
    from lasertwin.control.builtin import fixed_law

    assert fixed_law(7e3, 90.0, 50.0) == (7e3, 40.0)
    assert fixed_law(7e3, 10.0, 50.0) == (7e3, -40.0)


def test_saturated_high_a_small_excess_still_adapts_toward_less_light():
    # too hot by less than 1 K past the dead zone while the request is saturated high: the step
    # asks for less light, out of saturation, so it is taken (only steps deeper in are skipped)
    before, after, phi = _adaptive_step(0.4, 1e5, last_side=1)
    assert not np.array_equal(before, after)
    assert np.all(np.sign((after - before) * phi) == -1.0)
    before, after, phi = _adaptive_step(-0.4, 1e5, last_side=-1)  # too cold while saturated low
    assert np.all(np.sign((after - before) * phi) == 1.0)


def test_pi_law_does_not_wind_into_high_saturation_on_a_small_error():
    from lasertwin.control.builtin import pi_law

    # too cold by 0.9 K with the request above the high limit: the integral must not grow
    request, integral, _ = pi_law(9.9e4, 0.0, 2e3, 1e3, 0.01, 39.1, 40.0, 1e3, 1e5)
    assert request > 1e5 and integral == 9.9e4
    # inside the limits the same error integrates by Ki e dt
    _, integral, _ = pi_law(5e4, 0.0, 2e3, 1e3, 0.01, 39.1, 40.0, 1e3, 1e5)
    assert integral == pytest.approx(5e4 + 1e3 * 0.9 * 0.01, rel=1e-12)


def test_the_controllers_give_their_python_laws_numbers_bit_for_bit():
    """The controllers call compiled copies of their laws: the same numbers as the Python
    functions, frame by frame, through the dead zone, saturation on either side and the bounds."""
    from lasertwin.common.jit import nan_if_none
    from lasertwin.control.builtin import adaptive_law, pi_law
    from lasertwin.physics.optics.focus import saturation_side

    rng = np.random.default_rng(5)
    limits = IntensityLimits(5e3, 4e4)
    adaptive, pi = AdaptiveController(AdaptiveConfig(reference_time_constant_s=0.5)), PIController()
    coefficients = np.array(adaptive.config.initial)
    model, side, integral, last = math.nan, 0, pi.config.initial_w_per_m2, math.nan
    sides = set()
    c = adaptive.config
    for k in range(400):
        t = 0.01 * k
        m = ControllerInput(t, float(rng.uniform(20.0, 60.0)), float(rng.normal(0.0, 3e5)), float(rng.uniform(20.0, 55.0)))
        want, model, _ = adaptive_law(coefficients, np.array(c.gains), np.array(c.lower), np.array(c.upper), c.dead_zone_k,
                                      c.reference_time_constant_s, last, side, model, m.time_s, m.t_peak_c,
                                      m.laplacian_k_per_m2, m.reference_c)
        got = adaptive.update(m, limits)
        assert got == want
        np.testing.assert_array_equal(adaptive.coefficients, coefficients)
        side = saturation_side(float(want), limits.low_w_per_m2, limits.high_w_per_m2)
        sides.add(side)
        want_pi, integral, _ = pi_law(integral, last, pi.config.kp_w_per_m2_k, pi.config.ki_w_per_m2_k_s, m.time_s,
                                      m.t_peak_c, m.reference_c, limits.low_w_per_m2, limits.high_w_per_m2)
        assert pi.update(m, limits) == want_pi and pi.integral_w_per_m2 == integral
        last = nan_if_none(m.time_s)
    assert sides == {-1, 0, 1}


def test_finite_readings_whose_sum_overflows_are_still_accepted_and_non_finite_ones_rejected():
    fixed = FixedIntensityController(2e4)
    assert fixed.update(ControllerInput(0.0, 1e308, 1e308, 1e308), WIDE) == 2e4  # finite, however large
    assert fixed.update(ControllerInput(0.0, np.float64(30.0), -1e5, 31.0), WIDE) == 2e4  # numpy floats are floats
    for bad in (math.inf, -math.inf, math.nan):
        with pytest.raises(ParameterError):
            fixed.update(ControllerInput(0.0, 30.0, bad, 31.0), WIDE)
