"""The arm as a kinematic surrogate, for the fast fidelity level: d_f alone, no joints.

What it models
--------------
In the paper's set-up the fibre stays vertical over the specimen's centre and only d_f moves, so
what the heat sees of the arm is one signal: the measured d_f.  :class:`KinematicArm` produces it
the way :class:`lasertwin.physics.robot.PandaTwin` does, without MuJoCo:

* the d_f reference follows the last command along the same time-optimal trapezoidal profile
  (:func:`lasertwin.physics.robot.trapezoid_advance`, the lab's 0.3 m/s and 2.4 m/s^2), replanned once per
  IK period (10 ms);
* within a period the reference is interpolated linearly to its end value (as the MuJoCo servos
  interpolate the joint targets), and the measured d_f follows it through a first-order lag
  tau (exact for the linear segment), the servo lag identified from the MuJoCo arm by
  :func:`identify_servo_lag` (figure printed by ``lasertwin bench fast``);
* poses: the tip is vertical over the target, the tissue plane and the camera pose are those of
  :mod:`lasertwin.physics.layout` (the MuJoCo scene is built from it; a test checks they agree).

Lateral commands and pushes have no meaning for a surrogate without joints: they are refused.
``qpos`` is NaN (no joints).
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.jit import law
from lasertwin.physics import layout
from lasertwin.exceptions import ParameterError
from lasertwin.physics.robot import FocusCommand, RobotConfig, trapezoid_advance

__all__ = ["SERVO_LAG_S", "DEFAULT_FOCUS_RANGE_M", "KinematicArm", "focus_range_m", "servo_lag_s", "identify_servo_lag",
           "reference_step", "servo_follow", "arm_step"]

#: [s] First-order lag of the MuJoCo arm's measured d_f behind its reference, identified by
#: :func:`identify_servo_lag` for the default RobotConfig (20 Hz critically damped servos with
#: feed-forward torque); tests/bench/fast/test_kinematic_arm.py re-identifies it.
SERVO_LAG_S = 0.98e-3
#: [m] PandaTwin().focus_range_m for the default RobotConfig (tests/bench/fast/test_kinematic_arm.py checks).
DEFAULT_FOCUS_RANGE_M = (0.01, 0.5480000000000003)
#: The fibre tip's rotation over the target: z column (the beam) down, as the MuJoCo arm holds it.
_TIP_ROTATION = np.diag([1.0, -1.0, -1.0])


#: RobotConfig fields that set the servo's lag (the others: limits, targets, what to do when
#: saturated, leave it as it is).
_SERVO_FIELDS = ("timestep_s", "ik_period_s", "servo_bandwidth_hz", "servo_damping_ratio", "armature_kg_m2",
                 "joint_damping_n_m_s_per_rad", "nullspace_gain_per_s")


@lru_cache(maxsize=8)
def servo_lag_s(config: RobotConfig = RobotConfig()) -> float:
    """The servo lag [s] for ``config``: :data:`SERVO_LAG_S` if its servo is the default's, else
    identified from a PandaTwin (once per process and config)."""
    default = RobotConfig()
    if all(getattr(config, f) == getattr(default, f) for f in _SERVO_FIELDS):
        return SERVO_LAG_S
    return identify_servo_lag(config)["lag_s"]


@lru_cache(maxsize=8)
def focus_range_m(config: RobotConfig = RobotConfig()) -> tuple[float, float]:
    """The reachable d_f range [m] of the MuJoCo arm for ``config`` (the default's is a constant;
    any other builds a PandaTwin once per process)."""
    if replace(config, on_unreachable="saturate", control_period_s=0.01, command_latency_s=0.0,
               command_jitter_s=0.0, start_focus_distance_m=None) == RobotConfig():
        return DEFAULT_FOCUS_RANGE_M
    from lasertwin.physics.robot import PandaTwin

    lo, hi = PandaTwin(config).focus_range_m
    return (float(lo), float(hi))


@law
def reference_step(reference_m: float, speed_m_per_s: float, target_m: float, max_accel_m_per_s2: float,
                   max_speed_m_per_s: float, period_s: float) -> tuple[float, float]:
    """The d_f reference after one IK period ``period_s`` [s] toward ``target_m`` [m] along the
    time-optimal trapezoid (:func:`lasertwin.physics.robot.trapezoid_advance`, replanned every
    period), at rest exactly on the target once it arrives.  Returns (reference [m], its speed
    [m/s])."""
    e = target_m - reference_m
    sign = 1.0 if e >= 0.0 else -1.0
    dist, u = trapezoid_advance(abs(e), sign * speed_m_per_s, max_accel_m_per_s2, max_speed_m_per_s, period_s)
    x = reference_m + sign * dist
    v = sign * u
    if v == 0.0 and abs(target_m - x) < 1e-12:
        x = target_m
    return x, v


@law
def servo_follow(start_m: float, end_m: float, measured_start_m: float, period_s: float, lag_s: float,
                 period_decay: float, elapsed_s: float) -> float:
    """The measured d_f [m] ``elapsed_s`` into a segment whose reference runs linearly from
    ``start_m`` to ``end_m`` over ``period_s``: y' = (x(s) - y) / lag, solved exactly from
    ``measured_start_m`` (``period_decay`` = exp(-period / lag), used at the segment's end; lag 0:
    y = x)."""
    if lag_s == 0.0:
        return start_m + (end_m - start_m) * elapsed_s / period_s
    k = (end_m - start_m) / period_s
    xs = start_m + k * elapsed_s
    decay = period_decay if elapsed_s == period_s else math.exp(-elapsed_s / lag_s)
    return xs - lag_s * k + (measured_start_m - start_m + lag_s * k) * decay


@law
def arm_step(reference_m: float, speed_m_per_s: float, target_m: float, measured_m: float, max_accel_m_per_s2: float,
             max_speed_m_per_s: float, period_s: float, lag_s: float, period_decay: float) -> tuple[float, float, float]:
    """One whole IK period of the arm: :func:`reference_step`, then :func:`servo_follow` to the
    segment's end.  Returns (reference [m], its speed [m/s], measured d_f [m])."""
    x, v = reference_step(reference_m, speed_m_per_s, target_m, max_accel_m_per_s2, max_speed_m_per_s, period_s)
    return x, v, servo_follow(reference_m, x, measured_m, period_s, lag_s, period_decay, period_s)


_servo_lag = servo_lag_s  # the module function, under a name the constructor's argument does not shadow


class KinematicArm:
    """d_f follows its command under the arm's speed and acceleration limits, through the servo
    lag (module docstring).  The subset of :class:`lasertwin.physics.robot.PandaTwin` a bench uses.

    Args:
        config: the arm's configuration (its limits, IK period, target, clearance).
        servo_lag_s: first-order lag of the measured d_f [s] (None: :func:`servo_lag_s` of the
            config, :data:`SERVO_LAG_S` for the default servo).
    """

    def __init__(self, config: RobotConfig = RobotConfig(), servo_lag_s: float | None = None) -> None:
        if not isinstance(config, RobotConfig):
            raise ParameterError("config", config, "a RobotConfig")
        self.config = config
        lag = _servo_lag(config) if servo_lag_s is None else servo_lag_s
        self.servo_lag_s = check.in_range("servo_lag_s", lag, 0.0, 1.0, "s")
        self.focus_range_m: tuple[float, float] = focus_range_m(config)
        self.tissue_plane = config.layout.tissue_plane()
        self._xy = config.target_xy
        self._period = config.ik_period_s
        self._seg_steps = int(round(config.ik_period_s / config.timestep_s))
        self._decay = math.exp(-self._period / self.servo_lag_s) if self.servo_lag_s > 0.0 else 0.0
        self.reset()

    def reset(self) -> None:
        """At rest at ``home_focus_distance_m`` over the target."""
        self._x = float(self.config.home_focus_distance_m)
        self._v = 0.0
        self._target = self._x
        self._d = self._x  # measured d_f
        self._steps = 0
        self._seg_left = 0
        self._x_start = self._x  # reference at the segment's start
        self._d_start = self._x
        self._saturations = 0

    @property
    def time_s(self) -> float:
        return self._steps * self.config.timestep_s

    @property
    def focus_target_m(self) -> float:
        return self._target

    @property
    def focus_reference_m(self) -> float:
        """The d_f of the limited reference at the current segment's end [m]."""
        return self._x

    @property
    def qpos(self) -> np.ndarray:
        """Joint positions [rad]: NaN, the surrogate has no joints."""
        return np.full(7, np.nan)

    def command_focus_distance(self, d_f_m: float) -> FocusCommand:
        """As :meth:`lasertwin.physics.robot.PandaTwin.command_focus_distance`."""
        d = d_f_m if type(d_f_m) is float and math.isfinite(d_f_m) else check.finite("d_f_m", d_f_m, "m")
        command = FocusCommand.clipped(d, self.focus_range_m, self.config.on_unreachable)
        self._target = command.accepted_m
        self._saturations += int(command.saturated)
        return command

    def command_tip_xy(self, xy_m: Any, velocity_m_per_s: Any = (0.0, 0.0)) -> None:
        """Refused: the surrogate moves along the beam axis only."""
        raise ParameterError("xy_m", xy_m, "no lateral command (the kinematic arm moves d_f only; use fidelity 'full')")

    def apply_force(self, force_n: Any) -> None:
        """Refused unless zero: the surrogate has no dynamics to push."""
        f = check.array("force_n", force_n, (3,), unit="N")
        if np.any(f != 0.0):
            raise ParameterError("force_n", f.tolist(), "(0, 0, 0): a push needs the MuJoCo arm (fidelity 'full')")

    def step(self, duration_s: float) -> None:
        """Advance by ``duration_s`` (a multiple of the timestep) [s]."""
        c = self.config
        if duration_s == self._period and self._seg_left == 0 and type(duration_s) is float:  # a bench's tick
            self._x, self._v, self._d = arm_step(self._x, self._v, self._target, self._d, c.max_accel_m_per_s2,
                                                 c.max_speed_m_per_s, self._period, self.servo_lag_s, self._decay)
            self._steps += self._seg_steps
            return
        dur = check.non_negative("duration_s", duration_s, "s")
        dt = c.timestep_s
        n = int(round(dur / dt))
        if abs(n * dt - dur) > 1e-9 * max(1.0, dur):
            raise ParameterError("duration_s", duration_s, f"a multiple of timestep_s={dt:g} [s]")
        while n > 0:
            if self._seg_left == 0:  # a new segment
                self._x_start, self._d_start = self._x, self._d
                self._x, self._v = reference_step(self._x, self._v, self._target, c.max_accel_m_per_s2,
                                                  c.max_speed_m_per_s, self._period)
                self._seg_left = self._seg_steps
            k = min(n, self._seg_left)
            self._seg_left -= k
            n -= k
            self._steps += k
            self._d = servo_follow(self._x_start, self._x, self._d_start, self._period, self.servo_lag_s, self._decay,
                                   (self._seg_steps - self._seg_left) * dt)

    # -- what a loop that continues the arm reads and restores ------------------------------------
    @property
    def servo_decay(self) -> float:
        """exp(-IK period / servo lag): the lag's decay over one period (0 without lag)."""
        return self._decay

    @property
    def ticks_whole(self) -> bool:
        """True when the arm sits at a segment's end (a loop of whole IK periods can continue it)."""
        return self._seg_left == 0

    def motion_state(self) -> dict[str, float]:
        """The arm's motion at a segment's end: the reference ``reference_m`` [m] and its speed
        ``speed_m_per_s``, the commanded ``target_m`` [m], the measured ``measured_m`` [m], the
        time ``steps`` and the ``saturations`` (clipped commands) so far."""
        return {"reference_m": self._x, "speed_m_per_s": self._v, "target_m": self._target, "measured_m": self._d,
                "steps": float(self._steps), "saturations": float(self._saturations)}

    def set_motion_state(self, reference_m: float, speed_m_per_s: float, target_m: float, measured_m: float,
                         steps: float, saturations: float) -> None:
        """Continue from a motion (:meth:`motion_state`'s names) reached at a segment's end."""
        values = check.array("motion", [reference_m, speed_m_per_s, target_m, measured_m, steps, saturations], (6,))
        self._x, self._v, self._target, self._d = (float(v) for v in values[:4])
        self._steps, self._saturations = int(values[4]), int(values[5])
        self._seg_left = 0

    # -- measurements --------------------------------------------------------------------------
    def focus_distance_m(self) -> float:
        """Measured d_f [m]."""
        return self._d

    def fibre_tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position [m] (3,), rotation (3, 3)) in the world: vertical over the target."""
        z = self.tissue_plane.origin_m[2] + self._d
        return np.array([self._xy[0], self._xy[1], z]), _TIP_ROTATION.copy()

    def spot_position_m(self) -> np.ndarray:
        """Where the beam axis meets the tissue plane (world) [m]."""
        return np.array([self._xy[0], self._xy[1], self.tissue_plane.origin_m[2]])

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The thermal camera's pose (position [m], rotation), MuJoCo convention (the config's layout)."""
        return self.config.layout.camera_pose()


def identify_servo_lag(config: RobotConfig = RobotConfig(), moves_m: tuple[float, ...] = (0.08, 0.30, 0.31, 0.25),
                       hold_s: float = 1.5, twin: Any = None) -> dict[str, float]:
    """Identify the first-order servo lag of the MuJoCo arm: step a :class:`PandaTwin` through
    d_f commands (each held ``hold_s`` [s]; from a rest at the first), record the measured d_f
    at every 10 ms tick, and fit the surrogate's lag tau by least squares on the whole trace
    (the same commands through :class:`KinematicArm`).  ``twin``: a PandaTwin of ``config`` to
    reuse (it is reset), else one is built.

    Returns:
        lag_s, rms_error_m (fitted surrogate against MuJoCo), max_error_m, and the rms and max of
        the MuJoCo arm's own distance from its reference (what the lag explains).
    """
    from scipy.optimize import minimize_scalar

    from lasertwin.physics.robot import PandaTwin

    if twin is None:
        twin = PandaTwin(config)
    elif twin.config != config:
        raise ParameterError("twin", "a PandaTwin of another RobotConfig", "a PandaTwin of config")
    twin.reset()
    period = 0.01
    twin.command_focus_distance(moves_m[0])
    while abs(twin.focus_distance_m() - moves_m[0]) > 1e-6 or twin.focus_reference_m != moves_m[0]:
        twin.step(period)
    n = int(round(hold_s / period))
    commands = [d for d in moves_m[1:] for _ in range(n)]
    measured, reference = [], []
    for d in commands:
        twin.command_focus_distance(d)
        twin.step(period)
        measured.append(twin.focus_distance_m())
        reference.append(twin.focus_reference_m)
    measured_a, reference_a = np.array(measured), np.array(reference)

    def trace(lag: float) -> np.ndarray:
        arm = KinematicArm(config, servo_lag_s=lag)
        arm.command_focus_distance(moves_m[0])
        arm.step(2.0)
        out = []
        for d in commands:
            arm.command_focus_distance(d)
            arm.step(period)
            out.append(arm.focus_distance_m())
        return np.array(out)

    fit = minimize_scalar(lambda lag: float(np.sum((trace(lag) - measured_a) ** 2)), bounds=(0.0, 0.05),
                          method="bounded", options={"xatol": 1e-5})
    err = trace(float(fit.x)) - measured_a
    own = measured_a - reference_a
    return {
        "lag_s": float(fit.x),
        "rms_error_m": float(np.sqrt(np.mean(err**2))),
        "max_error_m": float(np.abs(err).max()),
        "mujoco_rms_lag_m": float(np.sqrt(np.mean(own**2))),
        "mujoco_max_lag_m": float(np.abs(own).max()),
    }

