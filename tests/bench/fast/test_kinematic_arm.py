"""The kinematic arm surrogate against the MuJoCo arm it stands for."""

from __future__ import annotations

import numpy as np
import pytest

from lasertwin.physics import layout
from lasertwin.exceptions import ParameterError, UnreachableError
from lasertwin.bench.fast.arm import DEFAULT_FOCUS_RANGE_M, SERVO_LAG_S, KinematicArm, identify_servo_lag
from lasertwin.physics.robot import PandaTwin, RobotConfig


@pytest.fixture(scope="module")
def panda() -> PandaTwin:
    return PandaTwin()


def test_constants_are_the_mujoco_arms(panda: PandaTwin) -> None:
    arm = KinematicArm()
    assert arm.focus_range_m == DEFAULT_FOCUS_RANGE_M == panda.focus_range_m
    for a, b in zip(arm.camera_pose(), panda.camera_pose()):
        assert np.allclose(a, b, atol=1e-12)
    assert np.allclose(arm.tissue_plane.origin_m, panda.tissue_plane.origin_m, atol=1e-12)
    assert np.allclose(arm.tissue_plane.rotation, panda.tissue_plane.rotation, atol=1e-12)
    panda.reset()
    pos, rot = panda.fibre_tip_pose()
    apos, arot = arm.fibre_tip_pose()
    assert np.allclose(apos, pos, atol=1e-9) and np.allclose(arot, rot, atol=1e-9)


def test_reference_is_the_same_profile_and_d_f_follows_mujoco(panda: PandaTwin) -> None:
    """The same commands, tick by tick: the limited reference is identical (the same profile
    generator), the measured d_f within 25 um RMS of MuJoCo's over a ramp at the speed limit,
    where MuJoCo's own lag behind the reference is ~0.3 mm."""
    panda.reset()
    arm = KinematicArm()
    cmds = [0.08] * 60 + [0.3] * 120 + [0.25] * 60
    err, lag = [], []
    for d in cmds:
        panda.command_focus_distance(d)
        arm.command_focus_distance(d)
        panda.step(0.01)
        arm.step(0.01)
        assert arm.focus_reference_m == pytest.approx(panda.focus_reference_m, abs=1e-15)
        err.append(arm.focus_distance_m() - panda.focus_distance_m())
        lag.append(panda.focus_distance_m() - panda.focus_reference_m)
    assert np.sqrt(np.mean(np.square(err))) < 25e-6
    assert np.max(np.abs(lag)) > 2e-4  # the lag is real, and the surrogate carries it


def test_servo_lag_constant_is_identified(panda: PandaTwin) -> None:
    ident = identify_servo_lag(moves_m=(0.08, 0.20), hold_s=0.6, twin=panda)
    assert ident["lag_s"] == pytest.approx(SERVO_LAG_S, rel=0.05)
    assert ident["rms_error_m"] < 25e-6


def test_refuses_what_it_cannot_do() -> None:
    arm = KinematicArm()
    with pytest.raises(ParameterError, match="xy_m"):
        arm.command_tip_xy((0.5, 0.0))
    with pytest.raises(ParameterError, match="force_n"):
        arm.apply_force((30.0, 0.0, 0.0))
    out = arm.command_focus_distance(2.0)
    assert out.saturated and out.accepted_m == DEFAULT_FOCUS_RANGE_M[1]
    strict = KinematicArm(RobotConfig(on_unreachable="raise"))
    with pytest.raises(UnreachableError):
        strict.command_focus_distance(2.0)
    with pytest.raises(ParameterError, match="duration_s"):
        arm.step(0.0105)
    assert np.all(np.isnan(arm.qpos))
    assert layout.default_tissue_plane().origin_m[2] + arm.focus_distance_m() == pytest.approx(arm.fibre_tip_pose()[0][2])


def test_the_trapezoid_keeps_the_speed_and_acceleration_limits_and_stops_on_the_target() -> None:
    cfg = RobotConfig()
    arm = KinematicArm(cfg)
    arm.command_focus_distance(0.05)
    arm.step(3.0)
    arm.command_focus_distance(0.45)
    period = cfg.ik_period_s
    x, v = [arm.focus_reference_m], [0.0]
    for _ in range(300):
        arm.step(period)
        x.append(arm.focus_reference_m)
        v.append((x[-1] - x[-2]) / period)
    v = np.array(v)
    assert v.max() <= cfg.max_speed_m_per_s * (1 + 1e-9)
    assert v.max() == pytest.approx(cfg.max_speed_m_per_s)  # 0.4 m is long enough to cruise
    assert np.abs(np.diff(v)).max() <= cfg.max_accel_m_per_s2 * period * (1 + 1e-6)
    assert x[-1] == 0.45 and np.all(np.diff(x) >= 0.0)  # monotone, no overshoot, exactly on the target


def test_the_measured_d_f_lags_the_reference_by_the_servo_lag_times_the_speed() -> None:
    from lasertwin.bench.fast.arm import servo_follow

    arm = KinematicArm()
    arm.command_focus_distance(0.05)
    arm.step(3.0)
    arm.command_focus_distance(0.45)
    lags = []
    for _ in range(100):
        arm.step(0.01)
        lags.append(arm.focus_reference_m - arm.focus_distance_m())
    # in the cruise (0.3 m/s) the first-order servo trails by tau * v
    assert np.median(lags[30:90]) == pytest.approx(SERVO_LAG_S * 0.3, rel=1e-3)
    # the law: a ramp followed from rest converges to x - tau k; no lag follows the reference exactly
    assert servo_follow(0.0, 0.003, 0.0, 0.01, 0.0, 0.0, 0.005) == pytest.approx(0.0015)
    y = servo_follow(0.0, 0.003, -0.3 * 1e-3, 0.01, 1e-3, np.exp(-10.0), 0.01)
    assert y == pytest.approx(0.003 - 1e-3 * 0.3, rel=1e-9)


def test_the_trapezoid_decelerates_onto_the_goal_after_a_cruise() -> None:
    """A move long enough to cruise: accelerate (0.5 s), cruise at vmax (1.5 s), brake (0.5 s);
    evaluated inside each phase against the closed form."""
    from lasertwin.physics.robot import trapezoid_advance

    e, a, vmax = 1.0, 1.0, 0.5
    assert trapezoid_advance(e, 0.0, a, vmax, 0.3) == pytest.approx((0.045, 0.3))
    assert trapezoid_advance(e, 0.0, a, vmax, 1.0) == pytest.approx((0.125 + 0.25, 0.5))
    s = 0.3  # into the braking phase, which starts at 2.0 s
    assert trapezoid_advance(e, 0.0, a, vmax, 2.0 + s) == pytest.approx((0.875 + 0.5 * s - 0.5 * a * s * s, 0.5 - a * s))
    assert trapezoid_advance(e, 0.0, a, vmax, 2.6) == (e, 0.0)


def test_the_servo_lag_is_the_exact_first_order_response_within_and_at_the_end_of_a_segment() -> None:
    """y' = (x(s) - y) / lag for a reference ramp x(s) = x0 + k s: from y(0) = y0 the exact answer
    is y(s) = x(s) - lag k + (y0 - x0 + lag k) exp(-s / lag); with lag 0, y follows x."""
    import math

    from lasertwin.bench.fast.arm import servo_follow

    x0, x1, period, lag = 0.30, 0.303, 0.01, 0.02
    k = (x1 - x0) / period
    decay = math.exp(-period / lag)
    for y0 in (x0, x0 - 0.002):  # from rest on the reference, and from behind it
        for s in (0.0025, 0.005, period):
            exact = x0 + k * s - lag * k + (y0 - x0 + lag * k) * math.exp(-s / lag)
            assert servo_follow(x0, x1, y0, period, lag, decay, s) == pytest.approx(exact, abs=1e-15)
    # from rest the measured d_f trails the reference by lag k (1 - exp(-s / lag)), growing
    trail = [x0 + k * s - servo_follow(x0, x1, x0, period, lag, decay, s) for s in (0.0025, 0.005, period)]
    assert 0.0 < trail[0] < trail[1] < trail[2] < lag * k
    assert servo_follow(x0, x1, x0, period, 0.0, 0.0, 0.004) == pytest.approx(x0 + k * 0.004, abs=1e-15)
    assert servo_follow(x0, x1, x0 - 0.002, period, 0.0, 0.0, period) == pytest.approx(x1, abs=1e-15)
