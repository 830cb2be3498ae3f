"""Loop-level invariants of the closed loop, each checked on short trials (a few simulated seconds).

The module tests prove each part against closed forms; these prove that the loop joins them as
designed, with every expected figure computed from the configuration and the physics, never from
the part under test:

* energy: what the solver absorbs equals the time integral of the power the beam transmits into
  the tissue, P (1 - R), times the Beer-Lambert fraction absorbed within the block's depth,
  1 - exp(-mu_a D) (the spot is a few mm wide on an 80 mm block: the power outside the top face is
  exp(-2 (40 mm / w)^2), nothing);
* frame age: the frame used at a tick was exposed the camera's latency earlier, rounded up to
  the frame period (the loop resolves time to one frame period);
* the arm follows the controller: the measured d_f at the end of each tick is the time-optimal
  trapezoid (the robot's speed and acceleration limits) driven by the logged commands, delayed
  by the servo lag identified for the arm (lasertwin.bench.fast.arm.SERVO_LAG_S);
* the footprint centre stays within the robot's lateral hold of the target;
* the interlock trips no later than its rule allows (the reading, extrapolated over its
  horizon, passing the limit), and no light reaches the tissue after it trips.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.optics import WATER_REFRACTIVE_INDEX, normal_reflectance
from lasertwin.physics.robot import PandaTwin
from lasertwin.physics.safety import SafetyConfig
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile
from lasertwin.apps.trial import SpotTaskConfig, Trial, TrialConfig
from lasertwin.bench.config import BenchConfig

#: a 2 s ramp to 50 degC and a 1 s hold: 300 frames
SHORT = Profile(target_c=50.0, ramp_s=2.0, hold_s=1.0)


@pytest.fixture(scope="module")
def robot():
    return PandaTwin()


def _run(cfg: TrialConfig, robot: PandaTwin):
    """(result, the solver's energy ledger as a dict) of one trial."""
    trial = Trial(cfg, robot)
    result = trial.run()
    energy = getattr(result, "energy", None)
    if energy is None:  # before TrialResult carried the ledger
        led = trial.solver.energy
        energy = {"absorbed_j": led.absorbed_j, "stored_j": led.stored_j, "lost_j": dict(led.lost_j)}
    elif not isinstance(energy, dict):
        energy = {"absorbed_j": energy.absorbed_j, "stored_j": energy.stored_j, "lost_j": dict(energy.lost_j)}
    return result, energy


@pytest.fixture(scope="module")
def nominal(robot):
    return _run(TrialConfig(bench=BenchConfig(specimen=get_tissue("gelatin"), seed=3),
                            task=SpotTaskConfig(SHORT)), robot)


def _transmitted_w(cfg: TrialConfig) -> float:
    """P (1 - R) at normal incidence: the arm holds the fibre vertical (tilt < 0.1 deg, test_robot),
    which moves the Fresnel reflectance by O(theta^2) ~ 3e-6 of R, below 1e-7 of the power."""
    return cfg.bench.beam.power_w * (1.0 - normal_reflectance(WATER_REFRACTIVE_INDEX))


def _absorbed_fraction(cfg: TrialConfig, depth_m: float = 0.02) -> float:
    """Beer-Lambert: the share of the transmitted power absorbed within the block's depth [1]."""
    return -math.expm1(-cfg.bench.specimen.absorption_per_m * depth_m)


# ----------------------------------------------------------------------------------- energy
def test_absorbed_energy_is_the_transmitted_power_integrated(nominal):
    result, energy = nominal
    cfg = result.config
    duration = len(result.series["time_s"]) * 0.01
    expected = _transmitted_w(cfg) * _absorbed_fraction(cfg) * duration
    assert math.isclose(energy["absorbed_j"], expected, rel_tol=1e-7)
    # and the solver's balance closes, the top face losing heat (never gaining it) while it is hot
    assert energy["lost_j"]["top"] > 0.0
    lost = sum(energy["lost_j"].values())
    assert math.isclose(energy["stored_j"], energy["absorbed_j"] - lost, rel_tol=1e-9)


def test_absorbed_energy_follows_beer_lambert_and_power_drift(robot):
    # a weak absorber (mu_a D = 1: 63 % absorbed) under a +1 %/s power drift: the solver integrates
    # the trapezoid of P(t) = P0 (1 + r t) over each tick, so the sum is P0 (T + r T^2 / 2) exactly
    weak = get_tissue("gelatin").with_(absorption_per_m=50.0)
    drift = 0.01
    cfg = TrialConfig(bench=BenchConfig(specimen=weak, faults=FaultConfig(power_drift_per_s=drift)),
                      task=SpotTaskConfig(SHORT))
    result, energy = _run(cfg, robot)
    assert result.status == "ok"
    T = len(result.series["time_s"]) * 0.01
    expected = _transmitted_w(cfg) * (1.0 - math.exp(-1.0)) * (T + 0.5 * drift * T * T)
    assert math.isclose(energy["absorbed_j"], expected, rel_tol=1e-7)


def test_delivered_peak_is_the_beams_at_the_measured_distance(nominal):
    result, _ = nominal
    s, beam = result.series, result.config.bench.beam
    w = beam.waist_m * np.sqrt(1.0 + (s["d_f_actual_m"] / beam.rayleigh_range_m) ** 2)  # fibre: waist at the tip
    np.testing.assert_allclose(s["spot_radius_m"], w, rtol=1e-9)
    peak = 2.0 * _transmitted_w(result.config) / (np.pi * w**2)
    np.testing.assert_allclose(s["i_delivered_w_per_m2"], peak, rtol=1e-7)


# -------------------------------------------------------------------------------- frame age
def test_frame_age_is_the_configured_latency(nominal):
    result, _ = nominal
    s, cam = result.series, result.config.bench.camera
    dt = 0.01  # 100 fps
    expected = math.ceil(cam.latency_s / dt - 1e-9) * dt  # 15 ms -> the frame of 20 ms ago
    age = s["frame_age_s"]
    used = np.isfinite(age)
    assert used.sum() >= len(age) - 3 - 5  # the first ticks have no frame yet; 1e-3 drops
    np.testing.assert_allclose(age[used], expected, atol=1e-12)
    assert np.all(np.isnan(s["t_measured_c"][~used])) and np.all(np.isfinite(s["t_measured_c"][used]))
    # the reference a frame is judged against is r at that frame's exposure
    r = result.config.task.profile.reference_c(s["time_s"][used] - expected, result.config.bench.specimen.initial_temperature_c)
    np.testing.assert_allclose(s["reference_measured_c"][used], r, rtol=1e-12)


def test_frame_age_follows_a_longer_latency(robot):
    cfg = TrialConfig(bench=BenchConfig(camera=replace(BenchConfig().camera, latency_s=0.031)),
                      task=SpotTaskConfig(Profile(target_c=50.0, ramp_s=1.0, hold_s=0.5)))
    result, _ = _run(cfg, robot)
    age = result.series["frame_age_s"]
    np.testing.assert_allclose(age[np.isfinite(age)], 0.04, atol=1e-12)
    assert np.isnan(age[:4]).all()  # nothing has arrived before the first frame's 40 ms


# ------------------------------------------------------------------------- the arm follows
def _trapezoid_step(e: float, u: float, a: float, vmax: float, tau: float) -> tuple[float, float]:
    """The robot's documented d_f reference law over one period ``tau``: the time-optimal move over
    ``e`` >= 0 from speed ``u`` (toward the goal) with |v| <= vmax, |acc| <= a, replanned each
    period; braking at ``a`` when the goal cannot be met without overshoot."""
    if u < 0.0 or u * u > 2.0 * a * e + 1e-15:
        if u > 0.0:
            t_stop = u / a
            return (u * u / (2 * a), 0.0) if tau >= t_stop else (u * tau - 0.5 * a * tau**2, u - a * tau)
        u_new = min(u + a * tau, vmax)
        return 0.5 * (u + u_new) * tau, u_new
    v_peak = min(vmax, math.sqrt(a * e + 0.5 * u * u))
    t1 = max(v_peak - u, 0.0) / a
    d1 = 0.5 * (u + v_peak) * t1
    t2 = max(e - d1 - v_peak**2 / (2 * a), 0.0) / v_peak if v_peak > 0.0 else 0.0
    if tau <= t1:
        return u * tau + 0.5 * a * tau**2, u + a * tau
    if tau <= t1 + t2:
        return d1 + v_peak * (tau - t1), v_peak
    if tau < t1 + t2 + v_peak / a:
        s = tau - t1 - t2
        return d1 + v_peak * t2 + v_peak * s - 0.5 * a * s * s, v_peak - a * s
    return e, 0.0


def _reference_from_commands(commands: np.ndarray, x0: float, a: float, vmax: float, dt: float) -> np.ndarray:
    """x at the end of each tick of the reference driven by ``commands`` (one per tick)."""
    x, v, out = x0, 0.0, np.empty(len(commands))
    for k, target in enumerate(commands.tolist()):
        e = target - x
        sign = 1.0 if e >= 0.0 else -1.0
        d, u = _trapezoid_step(abs(e), sign * v, a, vmax, dt)
        x, v = x + sign * d, sign * u
        out[k] = x
    return out


def test_actual_d_f_follows_the_command_within_the_servo_lag(nominal, robot):
    from lasertwin.bench.fast.arm import SERVO_LAG_S  # the MuJoCo arm's lag behind its reference, identified

    result, _ = nominal
    s, rc = result.series, robot.config
    dt = 0.01
    cmd, act = s["d_f_command_m"], s["d_f_actual_m"]
    # the fibre was pre-positioned at rest on the first command before the laser opened
    assert abs(act[0] - cmd[0]) < 1e-3
    ref = _reference_from_commands(cmd, cmd[0], rc.max_accel_m_per_s2, rc.max_speed_m_per_s, dt)
    t_end = dt * np.arange(1, len(ref) + 1)
    t_ref = np.concatenate([[0.0], t_end])
    x_ref = np.concatenate([[cmd[0]], ref])

    def lagged(lag: float) -> np.ndarray:
        return np.interp(t_end - lag, t_ref, x_ref)

    # within the identified lag the arm is on the reference to 0.1 mm: 0.05 % of the ~0.2 m
    # working d_f, 0.1 % of the delivered peak irradiance
    assert np.max(np.abs(act - lagged(SERVO_LAG_S))) <= 1e-4
    # and the lag that best explains this trial is that lag, to 1 ms (a command that reached the
    # arm one tick late would show as 10 ms more)
    lags = np.arange(-0.01, 0.0201, 0.00025)
    rms = [np.sqrt(np.mean((act - lagged(lag)) ** 2)) for lag in lags]
    assert abs(float(lags[int(np.argmin(rms))]) - SERVO_LAG_S) <= 1e-3
    # and the commands that moved it stayed within the robot's limits
    assert np.max(np.abs(np.diff(act))) <= rc.max_speed_m_per_s * dt * 1.05


# --------------------------------------------------------------------------- on the target
def test_footprint_centre_stays_on_target(nominal):
    result, _ = nominal
    # the robot holds the beam over the target to 0.1 mm while it moves along the axis (test_robot:
    # drift < 1e-4 m over a 0.30 m move at full speed), a tenth of the interlock's 1 mm limit
    off = result.series["spot_offset_m"]
    assert np.all(np.isfinite(off)) and off.max() <= 1e-4
    assert result.config.bench.safety.max_spot_offset_m >= 10 * off.max()


# -------------------------------------------------------------------------------- interlock
def _trip_row(result) -> int:
    assert result.status == "interlock" and result.interlock is not None
    return int(round(result.interlock["time_s"] / 0.01))


def _assert_dark_after_trip(result, energy) -> None:
    s = result.series
    k = _trip_row(result)
    assert np.all(s["laser_on"][:k] == 1.0) and np.all(s["laser_on"][k:] == 0.0)
    assert np.all(s["i_delivered_w_per_m2"][k:] == 0.0)
    # energy: the tick of the trip carries half a tick of light (the trapezoid from open to shut)
    on = np.concatenate([[1.0], s["laser_on"]])
    expected = _transmitted_w(result.config) * _absorbed_fraction(result.config) * 0.01 * float(np.sum(0.5 * (on[:-1] + on[1:])))
    assert math.isclose(energy["absorbed_j"], expected, rel_tol=1e-7)
    # and the fibre is retracted to the far end of the range
    assert s["d_f_command_m"][-1] == pytest.approx(max(s["d_f_command_m"]))


def test_interlock_trips_on_the_first_frame_of_an_over_temperature_bias(robot):
    # a +40 K calibration bias from t = 1 s makes the reading ~65 degC > 60: the first biased frame
    # (exposed at 1.00 s) reaches the loop one frame age later, and the interlock must trip then
    start = 1.0
    cfg = TrialConfig(bench=BenchConfig(faults=FaultConfig(bias_k=40.0, bias_start_s=start)),
                      task=SpotTaskConfig(Profile(target_c=50.0, ramp_s=2.0, hold_s=0.5)))
    result, energy = _run(cfg, robot)
    age = math.ceil(cfg.bench.camera.latency_s / 0.01 - 1e-9) * 0.01
    assert result.interlock["reason"] == "over temperature"
    assert result.interlock["time_s"] == pytest.approx(start + age, abs=1e-9)
    assert result.interlock["value"] > cfg.bench.safety.max_temperature_c
    _assert_dark_after_trip(result, energy)


def test_interlock_trips_no_later_than_its_horizon_allows(robot):
    # limit 40 degC under a 14.5 K/s ramp to 50: the interlock must trip on the first fresh reading
    # whose extrapolation over the horizon (rate over the last 3 frame intervals) passes 40 degC,
    # which is before the reading itself passes it
    safety = SafetyConfig(max_temperature_c=40.0)
    cfg = TrialConfig(bench=BenchConfig(safety=safety), task=SpotTaskConfig(SHORT))
    result, energy = _run(cfg, robot)
    s = result.series
    k_trip = _trip_row(result)
    assert result.interlock["reason"] == "over temperature"
    rows = np.nonzero(np.isfinite(s["t_measured_c"]))[0]
    y, t = s["t_measured_c"][rows], s["time_s"][rows]
    first = None
    for j in range(len(rows)):
        rate = max(0.0, (y[j] - y[j - 3]) / (t[j] - t[j - 3])) if j >= 3 else 0.0
        if y[j] + rate * safety.prediction_horizon_s > safety.max_temperature_c:
            first = int(rows[j])
            break
    assert first is not None and k_trip == first
    assert s["t_measured_c"][k_trip] <= safety.max_temperature_c  # the horizon bought time: the reading was not over yet
    assert s["t_true_c"][k_trip] < safety.max_temperature_c + 1.0
    _assert_dark_after_trip(result, energy)


def test_interlock_trips_when_a_push_moves_the_spot_off_target(robot):
    cfg = TrialConfig(bench=BenchConfig(faults=FaultConfig(push_start_s=1.0, push_s=0.3, push_force_n=(30.0, 0.0, 0.0))),
                      task=SpotTaskConfig(Profile(target_c=50.0, ramp_s=1.5, hold_s=0.5)))
    result, energy = _run(cfg, robot)
    s = result.series
    k = _trip_row(result)
    assert result.interlock["reason"] == "spot off target"
    limit = cfg.bench.safety.max_spot_offset_m
    assert k == int(np.argmax(s["spot_offset_m"] > limit))  # the first tick past the limit
    assert s["time_s"][k] >= 1.0
    _assert_dark_after_trip(result, energy)


# ----------------------------------------------------- edges of the loop (killed mutants, see docs/testing.md)
def test_interlock_limits_are_the_documented_ranges_with_units():
    from lasertwin.exceptions import ParameterError

    # closed or open at the documented ends, and the message names the unit
    for name, ok, bad, unit in (("max_temperature_c", (20.0, 200.0), (19.99, 200.01), "[degC]"),
                                ("frame_timeout_s", (1e-6, 10.0), (0.0, 10.01), "[s]"),
                                ("max_spot_offset_m", (1e-9, 0.05), (0.0, 0.0501), "[m]"),
                                ("prediction_horizon_s", (0.0, 1.0), (-1e-9, 1.01), "[s]")):
        for value in ok:
            assert getattr(SafetyConfig(**{name: value}), name) == value
        for value in bad:
            with pytest.raises(ParameterError, match=rf"{name}=.* is invalid: allowed .*{re.escape(unit)}"):
                SafetyConfig(**{name: value})
    with pytest.raises(ParameterError, match=r"enabled=1 is invalid: allowed True or False"):
        SafetyConfig(enabled=1)


def test_an_external_trip_records_its_value_and_latches():
    from lasertwin.physics.safety import Interlock

    lock = Interlock(SafetyConfig())
    event = lock.trip(1.25, "command outside workspace", 2)
    assert event.as_dict() == {"time_s": 1.25, "reason": "command outside workspace", "value": 2.0}
    assert lock.trip(2.0, "again", 3.0) is None and lock.event is event
    assert Interlock(SafetyConfig(enabled=False)).trip(1.0, "x", 1.0) is None


def test_the_task_rejects_a_controller_without_its_methods_and_snapshots_are_kept_by_default(robot):
    from lasertwin.exceptions import ParameterError
    from lasertwin.loop.runner import run

    trial = Trial(TrialConfig(task=SpotTaskConfig(Profile(target_c=50.0, ramp_s=0.1, hold_s=0.1))), robot)
    with pytest.raises(ParameterError, match=r"^controller='object' is invalid: allowed a lasertwin\.tasks\.spot\.Controller "
                                             r"\(reset\(\), update\(\), state\(\)\) \(missing reset\(\), update\(\), state\(\)\)$"):
        run(trial.bench, trial.task, object())
    out = run(trial.bench, trial.task, trial.controller, snapshot_period_s=0.1)
    assert [s.time_s for s in out.snapshots] == pytest.approx([0.0, 0.1])
    assert all(s.frame is not None for s in out.snapshots)  # full frames unless asked for light ones


def test_interlock_rules_on_known_readings():
    from lasertwin.physics.safety import Interlock

    c = SafetyConfig()  # 60 degC, 50 ms horizon over the last 3 frame intervals, 0.1 s timeout, 1 mm

    def feed(readings, dt=0.01):
        lock = Interlock(c, check_stale=False)
        for k, y in enumerate(readings):
            lock.check(k * dt, True, y, 0.0)
        return lock.event

    # rate over 3 intervals, (55.6 - 50) / 0.03 = 187 K/s: 55.6 + 9.3 > 60 trips
    assert feed([50.0, 55.0, 55.0, 55.6]).time_s == pytest.approx(0.03)
    # (50.5 - 50) / 0.03 = 17 K/s: 50.5 + 0.8 does not (the 58s in between are not the ends)
    assert feed([50.0, 58.0, 58.0, 50.5]) is None
    assert feed([59.97] * 4) is None  # no rise: no extrapolation
    assert feed([60.0] * 4) is None  # at the limit is not over it
    assert feed([60.0, 60.0, 60.0, 60.0001]).reason == "over temperature"
    # no fresh frame: past (not at) the timeout after the last fresh one, or after t = 0
    lock = Interlock(c, check_stale=False)
    assert lock.check(0.05, True, 30.0, 0.0) is None and lock.check(0.15, False, None, 0.0) is None
    assert lock.check(0.2, False, None, 0.0).as_dict() == {"time_s": 0.2, "reason": "no fresh frame", "value": pytest.approx(0.15)}
    lock = Interlock(c, check_stale=False)
    assert lock.check(0.1, False, None, 0.0) is None and lock.check(0.11, False, None, 0.0).reason == "no fresh frame"
    # spot off target: past (not at) 1 mm, with its offset
    lock = Interlock(c, check_stale=False)
    assert lock.check(0.0, True, 30.0, 1e-3) is None
    assert lock.check(0.01, True, 30.0, 2e-3).as_dict() == {"time_s": 0.01, "reason": "spot off target", "value": 2e-3}
