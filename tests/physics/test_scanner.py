"""The galvanometer scanner's physics: the servo law against the second-order closed forms and
its limits, the deflection geometry against the two-mirror closed forms, the inverse map's round
trip, the watchdog's timing, and the config's checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.layout import TissuePlane
from lasertwin.physics.optics import GaussianBeam
from lasertwin.physics.scanner import (AxisConfig, ScannerConfig, deflected_pose, held_references, mirror_angles_rad, servo_step,
                                       servo_track, settling_time_s, spot_centres_m, step_overshoot, watchdog_scan)

AXIS = AxisConfig()
WN, ZETA = AXIS.omega_n_rad_per_s, AXIS.damping_ratio
BIG = 1e9  # no limit


def _run(ref, t_end, h, max_angle=BIG, max_rate=BIG, theta=0.0):
    n = int(round(t_end / h))
    out = np.empty(n + 1)
    servo_track(theta, 0.0, np.array([ref]), n, h, WN, ZETA, max_angle, max_rate, n, n, out)
    return out


def _closed_form(t, step):
    wd = WN * math.sqrt(1 - ZETA**2)
    phi = math.acos(ZETA)
    return step * (1 - np.exp(-ZETA * WN * t) * np.sin(wd * t + phi) / math.sqrt(1 - ZETA**2))


def test_small_step_matches_the_second_order_closed_form_and_overshoot():
    step = 1e-3  # 1 mrad: no limit binds
    t_peak = math.pi / (WN * math.sqrt(1 - ZETA**2))
    h = t_peak / 100
    out = _run(step, 10 * t_peak, h)
    t = np.arange(out.size) * h
    np.testing.assert_allclose(out, _closed_form(t, step), rtol=0, atol=1e-15)
    assert int(np.argmax(out)) == 100  # the peak at t_p = pi / w_d
    assert out.max() / step - 1 == pytest.approx(step_overshoot(ZETA), rel=1e-9)
    assert step_overshoot(0.7) == pytest.approx(0.0460, abs=1e-4)  # 4.6 % at zeta = 0.7


def test_settling_into_two_percent_within_the_envelope_time():
    step = 1e-3
    ts = settling_time_s(WN, ZETA, 0.02)
    h = 1e-6
    out = _run(step, 3 * ts, h)
    t = np.arange(out.size) * h
    err = np.abs(out - step) / step
    assert err[t >= ts].max() <= 0.02
    # the envelope exp(-zeta w_n t)/sqrt(1 - zeta^2) bounds the error everywhere
    assert np.all(err <= np.exp(-ZETA * WN * t) / math.sqrt(1 - ZETA**2) + 1e-12)
    assert 0.5e-3 < ts < 1.5e-3  # ~0.9 ms at 1 kHz, zeta 0.7


def test_the_exact_step_does_not_depend_on_the_sub_step():
    coarse = _run(1e-3, 2e-3, 2e-5)
    fine = _run(1e-3, 2e-3, 2e-5 / 7)
    np.testing.assert_allclose(coarse, fine[::7], rtol=0, atol=1e-15)


def test_the_rate_limit_binds_on_a_large_step():
    step = math.radians(10)
    rate = AXIS.max_rate_rad_per_s
    h = 1e-6
    out = _run(step, 5e-3, h, max_rate=rate)
    slope = np.diff(out) / h
    assert slope.max() <= rate * (1 + 1e-12)
    ramp = (out[:-1] > 0.1 * step) & (out[:-1] < 0.5 * step)
    assert ramp.sum() > 100
    np.testing.assert_allclose(slope[ramp], rate, rtol=1e-9)  # ramps at exactly the limit
    reach = np.argmax(out >= 0.9 * step) * h
    assert reach == pytest.approx(0.9 * step / rate, rel=0.05)  # a linear servo would take ~0.3 ms
    assert abs(out[-1] - step) < 1e-4 * step  # and settles


def test_the_angle_limit_clamps_at_the_stop():
    lim = AXIS.max_angle_rad
    out = _run(math.radians(30), 20e-3, 1e-5, max_angle=lim, max_rate=AXIS.max_rate_rad_per_s)
    assert out.max() == lim
    assert out[-1] == lim
    theta, rate = servo_step(lim, 0.0, math.radians(30), 1e-5, WN, ZETA, lim, AXIS.max_rate_rad_per_s)
    assert (theta, rate) == (lim, 0.0)  # at rest on the stop


def test_steady_state_is_the_reference():
    out = _run(0.1, 20e-3, 1e-5, max_rate=AXIS.max_rate_rad_per_s, max_angle=AXIS.max_angle_rad)
    assert abs(out[-1] - 0.1) < 1e-12


def test_faults_stick_the_mirror_or_drop_its_reference():
    n = 1000
    out = np.empty(n + 1)
    servo_track(0.0, 0.0, np.array([0.05]), n, 1e-5, WN, ZETA, BIG, BIG, 300, n, out)
    assert np.all(out[300:] == out[300]) and out[300] != 0.0
    servo_track(0.05, 0.0, np.array([0.05]), n, 1e-5, WN, ZETA, BIG, BIG, n, 0, out)
    assert abs(out[-1]) < 1e-6  # drifts back to rest


@pytest.mark.parametrize("field, value", [("natural_frequency_hz", 0.0), ("damping_ratio", 1.0),
                                          ("max_angle_rad", 1.0), ("max_rate_rad_per_s", -1.0)])
def test_axis_config_rejects_bad_values_by_name(field, value):
    with pytest.raises(ParameterError, match=field):
        AxisConfig(**{field: value})


def test_scanner_config_rejects_bad_values_by_name():
    with pytest.raises(ParameterError, match="y_mirror_position_m"):
        ScannerConfig(x_mirror_position_m=0.0, y_mirror_position_m=-0.01)
    with pytest.raises(ParameterError, match="spot_model"):
        ScannerConfig(spot_model="square")
    with pytest.raises(ParameterError, match="substeps_per_sample"):
        ScannerConfig(substeps_per_sample=0)
    with pytest.raises(ParameterError, match="x_axis"):
        ScannerConfig(x_axis=1.0)


# -- geometry --------------------------------------------------------------------------------
PLANE = TissuePlane(np.zeros(3), np.eye(3))
DOWN = np.diag([1.0, -1.0, -1.0])  # beam along -z; the tip's x = world x, its y = world -y
L = 0.05
TIP = np.array([0.0, 0.0, L])
CFG = ScannerConfig()


def test_zero_angles_give_todays_footprint_bit_for_bit():
    beam = GaussianBeam()
    rng = np.random.default_rng(0)
    rot = _tilted(rng, 0.2)
    p, r = deflected_pose(TIP, rot, 0.0, 0.0, CFG)
    a, b = beam.footprint(TIP, rot, PLANE), beam.footprint(p, r, PLANE)
    assert np.array_equal(a.centre_m, b.centre_m) and a.spot_radius_m == b.spot_radius_m
    assert a.transmitted_power_w == b.transmitted_power_w and a.incidence_angle_rad == b.incidence_angle_rad


@pytest.mark.parametrize("theta", [1e-4, 1e-2, 0.1])
def test_one_mirror_moves_the_spot_by_the_closed_form(theta):
    zx, zy = CFG.x_mirror_position_m, CFG.y_mirror_position_m
    cx = spot_centres_m(TIP, DOWN, np.array([theta]), np.array([0.0]), CFG, PLANE)[0]
    cy = spot_centres_m(TIP, DOWN, np.array([0.0]), np.array([theta]), CFG, PLANE)[0]
    assert cx[0] == pytest.approx((L - zx) * math.tan(2 * theta), rel=1e-12)
    assert abs(cx[1]) < 1e-15
    assert -cy[1] == pytest.approx((L - zy) * math.tan(2 * theta), rel=1e-12)  # the tip's +y is world -y
    if theta <= 1e-4:  # ~ 2 theta L' to first order, L' the distance from the pivot
        assert cx[0] == pytest.approx(2 * theta * (L - zx), rel=1e-6)
    # the path from the (virtual) tip grows as 1/cos(2 theta) past the mirror: a larger spot
    beam = GaussianBeam()
    p, r = deflected_pose(TIP, DOWN, theta, 0.0, CFG)
    fp = beam.footprint(p, r, PLANE)
    assert fp.tip_distance_m == pytest.approx(zx + (L - zx) / math.cos(2 * theta), rel=1e-12)
    assert fp.incidence_angle_rad == pytest.approx(2 * theta, rel=1e-9)
    assert fp.spot_radius_m >= beam.footprint(TIP, DOWN, PLANE).spot_radius_m


def _tilted(rng, angle):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    turn = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    return turn @ DOWN


def test_the_inverse_map_round_trips_on_a_tilted_pose():
    rng = np.random.default_rng(3)
    rot = _tilted(rng, 0.15)
    offsets = rng.uniform(-5e-3, 5e-3, size=(40, 2))
    angles = mirror_angles_rad(TIP, rot, offsets, CFG, PLANE)
    base = spot_centres_m(TIP, rot, np.zeros(1), np.zeros(1), CFG, PLANE)[0]
    got = spot_centres_m(TIP, rot, angles[:, 0], angles[:, 1], CFG, PLANE) - base
    np.testing.assert_allclose(got, offsets, rtol=0, atol=1e-11)
    far = np.array([[0.1, 0.0]])  # ~26 deg mechanical at normal incidence: beyond the 20 deg stop
    with pytest.raises(ParameterError, match="stops"):
        mirror_angles_rad(TIP, DOWN, far, CFG, PLANE)
    clipped = mirror_angles_rad(TIP, DOWN, far, CFG, PLANE, clip=True)
    assert np.abs(clipped).max() == CFG.x_axis.max_angle_rad



def test_a_newton_step_of_the_inverse_map_is_one_forward_map():
    """A frame's 16 offsets on a 2.5 mm orbit (the bench's case): each Newton step evaluates the
    point and its four central-difference neighbours in one forward map, and the converged
    point's residual is the last evaluation's, not evaluated again: with the undeflected spot,
    at most 5 maps for up to 3 steps (5 a step and 2 more were 18).  The round trip holds to
    1e-11 m."""
    import lasertwin.physics.scanner.geometry as geometry

    phase = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    offsets = 2.5e-3 * np.stack([np.cos(phase), np.sin(phase)], axis=1)
    calls = []
    real = geometry.spot_centres_m

    def counted(*args, **kwargs):
        calls.append(np.size(args[2]))
        return real(*args, **kwargs)

    geometry.spot_centres_m = counted
    try:
        angles = mirror_angles_rad(TIP, DOWN, offsets, CFG, PLANE)
    finally:
        geometry.spot_centres_m = real
    assert 3 <= len(calls) <= 5, calls
    assert calls[0] == 1 and all(c == 5 * len(offsets) for c in calls[1:])
    base = spot_centres_m(TIP, DOWN, np.zeros(1), np.zeros(1), CFG, PLANE)[0]
    got = spot_centres_m(TIP, DOWN, angles[:, 0], angles[:, 1], CFG, PLANE) - base
    np.testing.assert_allclose(got, offsets, rtol=0, atol=1e-11)

# -- watchdog ------------------------------------------------------------------------------
def test_the_watchdog_trips_after_the_hold_and_not_before():
    h, tol, hold = 1e-5, 1e-3, 1e-4
    nominal = np.zeros(40)
    measured = np.zeros(40)
    measured[5:15] = 2e-3  # ten samples over: 100 us, not more than the hold
    assert watchdog_scan(measured, nominal, tol, hold, h, 0.0)[0] == -1
    measured[5:17] = 2e-3  # twelve: trips at the eleventh
    k, err, _ = watchdog_scan(measured, nominal, tol, hold, h, 0.0)
    assert k == 15 and err == 2e-3
    # the time over the tolerance carries over from the previous frame
    k, _, _ = watchdog_scan(np.full(5, 2e-3), np.zeros(5), tol, hold, h, 9.5e-5)
    assert k == 1


def test_the_scanner_faults_name_their_axis_and_need_a_scanner():
    from lasertwin.bench.config import BenchConfig
    from lasertwin.physics.faults import FaultConfig, FaultInjector

    with pytest.raises(ParameterError, match="mirror_stuck_axis"):
        FaultConfig(mirror_stuck_axis="z")
    faults = FaultConfig(mirror_stuck_start_s=1.0, mirror_stuck_axis="y", servo_failure_start_s=2.0, servo_failure_axis="both")
    inj = FaultInjector(faults, np.random.default_rng(0))
    assert inj.mirror_fault_times_s(0) == (math.inf, 2.0)
    assert inj.mirror_fault_times_s(1) == (1.0, 2.0)
    with pytest.raises(ParameterError, match="faults.mirror_stuck_start_s"):
        BenchConfig(faults=faults)
    assert BenchConfig(faults=faults, scanner=ScannerConfig()).scanner == ScannerConfig()


def test_a_scanner_config_round_trips_and_a_bench_without_one_serialises_as_before():
    from lasertwin.bench.config import BenchConfig
    from lasertwin.common.serial import from_dict, to_dict, with_overrides

    cfg = BenchConfig(scanner=ScannerConfig(x_axis=AxisConfig(damping_ratio=0.5)))
    assert from_dict(BenchConfig, to_dict(cfg)) == cfg
    assert "scanner" not in to_dict(BenchConfig())  # today's configs and their fingerprints unchanged
    assert with_overrides(BenchConfig(), {"scanner.x_axis.damping_ratio": 0.5}) == cfg


# -- the reference between a frame's samples --------------------------------------------------------

F_HZ, FRAME_S, N_SAMPLES = 100.0, 0.01, 16  # a 100 Hz sine, 16 reference samples per 10 ms frame
AMP_RAD = 0.02  # its rate, 12.6 rad/s, and angle stay far inside the limits


def _h(f_hz):
    """H(j w) = w_n^2 / (w_n^2 - w^2 + 2 j zeta w_n w): the linear servo's frequency response."""
    w = 2 * math.pi * f_hz
    return WN**2 / (WN**2 - w**2 + 2j * ZETA * WN * w)


def _sine_through_the_servo(hold, frames=4):
    """(times [s], angles [rad]) of the last frame of a servo fed a 100 Hz sine's 16 samples a frame
    (the linear hold's sample k: the sine at its part's end, where the ramp reaches it; the
    zero-order hold's: at its part's middle, the staircase's best phase) at the servo step."""
    ts = FRAME_S / N_SAMPLES
    s = int(math.ceil(ts / ScannerConfig().servo_step_s - 1e-9))
    hs = ts / s
    k = np.arange(frames * N_SAMPLES)
    at = (k + 1.0) * ts if hold == "linear" else (k + 0.5) * ts
    refs = held_references(AMP_RAD * np.sin(2 * np.pi * F_HZ * at), 0.0, s, hold)
    n = refs.size
    out = np.empty(n + 1)
    servo_track(0.0, 0.0, refs, 1, hs, WN, ZETA, BIG, BIG, n, n, out)
    last = slice(n - n // frames + 1, n + 1)  # one whole period, past the transient (e^-44)
    return np.arange(n + 1)[last] * hs, out[last], hs


def _fundamental(t, x):
    return 2.0 * np.mean(x * np.exp(-2j * math.pi * F_HZ * t))


def test_held_references_ramp_from_the_previous_sample_or_hold_it():
    x = np.array([1.0, 3.0, 2.0])
    assert np.array_equal(held_references(x, 0.0, 2, "zero"), [1, 1, 3, 3, 2, 2])
    assert np.allclose(held_references(x, 0.0, 2, "linear"), [0.5, 1, 2, 3, 2.5, 2])
    assert np.array_equal(held_references(np.full(3, 0.7), 0.7, 5, "linear"), np.full(15, 0.7))  # still: held


def test_a_linearly_held_sine_is_followed_as_the_second_order_closed_form_says():
    """The servo fed the chord through a 100 Hz sine's 16 samples a frame answers its fundamental
    as H(j w) times the chord's own gain, sinc^2(f T_s) (the triangle kernel's transform), times
    the servo step's hold (sinc(f h) e^{j w h / 2}: each step holds the ramp's value at its end):
    amplitude ratio and phase to 2e-5 (what is left: the chord's harmonics next to the servo
    step's rate, f_step -+ f, folded onto f by the step's hold; the chord's gain is 1.3e-2 off 1,
    the step hold's phase 3e-3 rad).  Lagging by the servo's delay 2 zeta / w_n, the mirror is on
    the sine within the chord's sag A (w T_s)^2 / 8, the second-order residual |H e^{j w 2 zeta /
    w_n} - 1| A (the (f / f_n)^2 order) and half a servo step.  The zero-order hold's staircase
    (sampled at its parts' middles, its best phase) leaves at least the RMS of its first two
    harmonics through the servo, A |sinc(n / 16) H(n f)| for n = 15, 17: more than that bound."""
    ts = FRAME_S / N_SAMPLES
    w = 2 * math.pi * F_HZ
    t, x, hs = _sine_through_the_servo("linear")
    want = AMP_RAD * np.sinc(F_HZ * ts) ** 2 * np.sinc(F_HZ * hs) * np.exp(0.5j * w * hs) * _h(F_HZ) / 1j
    got = _fundamental(t, x)
    assert abs(abs(got) / abs(want) - 1.0) < 2e-5
    assert abs(np.angle(got / want)) < 2e-5
    lead = 2 * ZETA / WN
    sag = AMP_RAD * (w * ts) ** 2 / 8  # 0.019 A
    servo = AMP_RAD * abs(_h(F_HZ) * np.exp(1j * w * lead) - 1.0)  # 5e-4 A: the (f / f_n)^2 order
    err_linear = np.abs(x - AMP_RAD * np.sin(w * (t - lead))).max()  # the mirror lags by the delay
    bound = sag + servo + 0.5 * AMP_RAD * w * hs
    assert err_linear <= bound
    tz, xz, _ = _sine_through_the_servo("zero")
    err_zero = np.abs(xz - AMP_RAD * np.sin(w * (tz - lead))).max()
    rms = AMP_RAD * math.sqrt(sum((np.sinc(n / N_SAMPLES) * abs(_h(n * F_HZ))) ** 2 for n in (15, 17)) / 2)
    assert err_zero >= rms > bound  # 0.054 A >= 0.024 A > 0.023 A >= 0.016 A
    want_zero = AMP_RAD * np.sinc(F_HZ * ts) * _h(F_HZ) / 1j  # the staircase is its own reference: no step hold
    assert abs(_fundamental(tz, xz) / want_zero - 1.0) < 2e-5  # the staircase's fundamental: sinc(f T_s) H


def test_the_hold_is_checked_by_name():
    with pytest.raises(ParameterError, match="reference_hold"):
        ScannerConfig(reference_hold="cubic")
    assert ScannerConfig().reference_hold == "zero"
