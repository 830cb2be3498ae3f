"""The MuJoCo Panda twin holding the fibre (:class:`PandaTwin`) and the outcomes of its
commands (:class:`FocusCommand`, :class:`LateralCommand`); see :mod:`lasertwin.physics.robot`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from lasertwin.common import validate as check
from lasertwin.physics import layout
from lasertwin.exceptions import ParameterError, UnreachableError
from .config import RobotConfig
from .ik import IK, beam_rotation, home_and_range, tip_target
from .profile import clip_focus, trapezoid_advance
from .scene import load_model

__all__ = ["FocusCommand", "LateralCommand", "PandaTwin", "UnreachableError"]


@dataclass(frozen=True)
class FocusCommand:
    """Outcome of :meth:`PandaTwin.command_focus_distance`: what was asked, what the arm will
    follow [m], and whether it was clipped into the reachable range."""

    requested_m: float
    accepted_m: float
    saturated: bool

    @classmethod
    def clipped(cls, d_f_m: float, focus_range_m: tuple[float, float], on_unreachable: str) -> "FocusCommand":
        """A finite d_f command [m] clipped into ``focus_range_m`` and flagged, or rejected with
        :class:`UnreachableError` when ``on_unreachable`` is "raise" (never silently followed)."""
        accepted, saturated = clip_focus(d_f_m, focus_range_m[0], focus_range_m[1])
        lo, hi = focus_range_m
        if saturated and on_unreachable == "raise":
            raise UnreachableError(f"d_f={d_f_m:g} m is outside the reachable range [{lo:g}, {hi:g}] m")
        return cls(requested_m=d_f_m, accepted_m=accepted, saturated=saturated)


@dataclass(frozen=True)
class LateralCommand:
    """Outcome of :meth:`PandaTwin.command_tip_xy`: the point asked for (world x, y) [m], its path
    velocity [m/s], and whether it lies beyond the specimen's top face (then clipped onto it)."""

    requested_m: tuple[float, float]
    accepted_m: tuple[float, float]
    velocity_m_per_s: tuple[float, float]
    saturated: bool


@njit(cache=True, nogil=True)
def _servo_reference(q, q_prev, qdot_prev, act, period, ctrl):  # pragma: no cover - compiled
    """A segment's reference: joint velocity qdot = (q - q_prev) / T and acceleration qddot =
    (qdot - qdot_prev) / T to the IK target q; the servos' ctrl[:7] = (q - act[:7]) / T (their
    interpolated reference reaches q at the segment's end).  Returns (qdot, qddot)."""
    qdot = (q - q_prev) / period
    qddot = (qdot - qdot_prev) / period
    for i in range(7):
        ctrl[i] = (q[i] - act[i]) / period
    return qdot, qddot


@njit(cache=True, nogil=True)
def _damper_command(tau, qdot, qddot, damping, armature, kv, ctrl):  # pragma: no cover - compiled
    """The dampers' ctrl[7:14] = qdot + tau_ff / kv, tau_ff = tau + (damping qdot + armature
    qddot) (``tau``: the reference's inertial and Coriolis torque; updated in place)."""
    for i in range(7):
        tau[i] += damping[i] * qdot[i] + armature * qddot[i]
        ctrl[7 + i] = qdot[i] + tau[i] / kv[i]


class PandaTwin:
    """MuJoCo Panda holding the fibre, Cartesian-controlled along the beam axis.

    ``command_focus_distance`` sets the target d_f; ``step`` advances physics; the pose that
    reaches the optics is the measured one (``fibre_tip_pose``, ``focus_distance_m``).
    """

    def __init__(self, config: RobotConfig = RobotConfig()) -> None:
        import mujoco

        if not isinstance(config, RobotConfig):
            raise ParameterError("config", config, "a RobotConfig")
        self._mj = mujoco
        self.config = config
        q_home, d_min, d_max = home_and_range(config)
        self._q_home = np.array(q_home)
        self.focus_range_m: tuple[float, float] = (d_min, d_max)
        self.model = load_model(config)
        self.data = mujoco.MjData(self.model)
        self._ik = IK(config)
        self._r_des = beam_rotation()
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "fibre_tip")
        self._cam = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "thermal_camera")
        plane_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tissue_plane")
        self._key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self._seg_steps = int(round(config.ik_period_s / config.timestep_s))
        self._last_duration_s, self._last_steps = math.nan, 0  # step's last checked duration [s], its steps
        self._plane_z = float(tip_target(config, 0.0)[2])
        self._normal = config.layout.tissue_plane().normal.copy()
        self._null_gain = config.nullspace_gain_per_s * config.ik_period_s
        self._kv = self.model.actuator_gainprm[7:14, 0].copy()
        self._damping = self.model.dof_damping[:7].copy()
        self._pin = self._ik.pin
        # A copy of the Pinocchio model without gravity: rnea then gives the inertial and
        # Coriolis torque only (MuJoCo's gravcomp handles gravity).
        self._pin_model = self._ik.model.copy()
        self._pin_model.gravity.linear[:] = 0.0
        self._pin_data = self._pin_model.createData()
        mujoco.mj_forward(self.model, self.data)
        self.tissue_plane = layout.TissuePlane(
            self.data.site_xpos[plane_site].copy(), self.data.site_xmat[plane_site].reshape(3, 3).copy()
        )
        self.reset()

    # -- state ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the `home` keyframe: fibre vertical over the target at home_focus_distance_m."""
        mj = self._mj
        mj.mj_resetDataKeyframe(self.model, self.data, self._key)
        mj.mj_forward(self.model, self.data)
        self._x = float(self.config.home_focus_distance_m)  # profile position (d_f reference) [m]
        self._v = 0.0  # profile velocity [m/s]
        self._target = self._x
        self._q_des = self._q_home.copy()
        self._qdot_des = np.zeros(7)
        self._seg_left = 0
        self._saturations = 0
        # Lateral reference of the beam's spot (world x, y): position, velocity, and the streamed
        # command (point and path velocity); at rest over the configured target.
        self._xy = self.config.target_xy.copy()
        self._vxy = np.zeros(2)
        self._xy_cmd = self._xy.copy()
        self._vxy_cmd = np.zeros(2)
        self._spot = np.array([self._xy[0], self._xy[1], self._plane_z])
        self._lateral_still = True  # at rest on the command (the reference then keeps its bits)
        self.lateral_limited_periods = 0

    @property
    def time_s(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def focus_target_m(self) -> float:
        """The d_f the profile is heading for [m] (the last accepted command)."""
        return self._target

    @property
    def focus_reference_m(self) -> float:
        """The d_f of the speed/acceleration-limited reference at the current segment [m]."""
        return self._x

    # -- commands ------------------------------------------------------------------------------
    def command_focus_distance(self, d_f_m: float) -> FocusCommand:
        """Set the d_f the fibre moves to [m], within the reachable range (see ``focus_range_m``).

        Outside the range the command is clipped and flagged (``on_unreachable="saturate"``) or
        rejected with :class:`UnreachableError` (``"raise"``), never silently followed.
        """
        d = d_f_m if type(d_f_m) is float and math.isfinite(d_f_m) else check.finite("d_f_m", d_f_m, "m")
        command = FocusCommand.clipped(d, self.focus_range_m, self.config.on_unreachable)
        self._target = command.accepted_m
        self._saturations += int(command.saturated)
        return command

    def command_tip_xy(self, xy_m: Any, velocity_m_per_s: Any = (0.0, 0.0)) -> LateralCommand:
        """Set where the beam's spot should be (world x, y) [m] at the end of the next IK period,
        moving at ``velocity_m_per_s`` (the path's velocity there; (0, 0) for a point to stop at).

        The fibre stays vertical: the tip moves over the point at the current d_f.  The lateral
        reference follows with the same Cartesian limits as the axis, applied to the lateral path
        (|v| <= max_speed, |dv/dt| <= max_accel in the plane; the axial profile keeps its own):
        per period, v = v_path + e_hat min(|e|/T, sqrt(a |e|)) with e the point's distance
        beyond where the path velocity alone leads, limited in speed and acceleration.  A
        command sampled from a path within the limits is followed exactly (chord by chord); a
        jump is approached at the limits and braked in time (the sqrt term brakes at half the
        limit, so the first-order hold of the reference stops on the point without ringing).
        ``lateral_limited_periods`` counts the periods where a limit acted.  Points beyond the
        specimen's top face are clipped onto it and flagged (``on_unreachable="raise"``:
        UnreachableError, state unchanged).
        """
        xy = check.array("xy_m", xy_m, (2,), unit="m")
        vel = check.array("velocity_m_per_s", velocity_m_per_s, (2,), unit="m/s")
        if float(np.hypot(*vel)) > self.config.max_speed_m_per_s * (1.0 + 1e-9):
            raise ParameterError("velocity_m_per_s", vel.tolist(),
                                 f"|v| <= max_speed_m_per_s = {self.config.max_speed_m_per_s:g} [m/s]")
        centre = np.array(self.config.layout.specimen_centre_m[:2])
        half = np.array(layout.SPECIMEN_SIZE_M[:2]) / 2
        accepted = np.clip(xy, centre - half, centre + half)
        saturated = bool(np.any(accepted != xy))
        if saturated and self.config.on_unreachable == "raise":
            raise UnreachableError(f"tip xy {xy.tolist()} m is beyond the specimen's top face")
        self._xy_cmd = accepted
        self._vxy_cmd = vel
        self._lateral_still = False
        return LateralCommand((float(xy[0]), float(xy[1])), (float(accepted[0]), float(accepted[1])),
                              (float(vel[0]), float(vel[1])), saturated)

    @property
    def tip_xy_reference_m(self) -> np.ndarray:
        """The lateral reference (world x, y) [m] of the current segment's end."""
        return self._xy.copy()

    @property
    def tip_xy_velocity_m_per_s(self) -> np.ndarray:
        """The lateral reference velocity [m/s] of the current segment."""
        return self._vxy.copy()

    def _advance_lateral(self, period: float) -> None:
        if self._lateral_still:
            return  # at rest on the command since the last look: nothing to test again
        a, vmax = self.config.max_accel_m_per_s2, self.config.max_speed_m_per_s
        # ndarray.any, not np.any: the same test without the dispatch
        if not (self._vxy.any() or self._vxy_cmd.any() or (self._xy_cmd != self._xy).any()):
            self._lateral_still = True
            return  # at rest on the command: keep the reference bit for bit
        e = self._xy_cmd - self._xy - self._vxy_cmd * period
        dist = float(np.hypot(*e))
        v_des = self._vxy_cmd.copy()
        if dist > 0.0:
            v_des += e / dist * min(dist / period, math.sqrt(a * dist))
        dv = v_des - self._vxy
        limited = False
        n_dv = float(np.hypot(*dv))
        if n_dv > a * period * (1.0 + 1e-12):
            dv *= a * period / n_dv
            limited = True
        v_new = self._vxy + dv
        speed = float(np.hypot(*v_new))
        if speed > vmax * (1.0 + 1e-12):
            v_new *= vmax / speed
            limited = True
        self.lateral_limited_periods += int(limited)
        self._xy = self._xy + v_new * period
        self._vxy = v_new
        if not limited and not np.any(self._vxy_cmd) and float(np.hypot(*(self._xy_cmd - self._xy))) < 1e-12:
            self._xy = self._xy_cmd.copy()
            self._vxy = np.zeros(2)
        self._spot = np.array([self._xy[0], self._xy[1], self._plane_z])

    def step(self, duration_s: float) -> None:
        """Advance physics by ``duration_s`` (a multiple of the timestep) [s]."""
        if type(duration_s) is float and duration_s == self._last_duration_s:
            n = self._last_steps  # a bench's tick: the duration checked at its first call
        else:
            dur = check.non_negative("duration_s", duration_s, "s")
            dt = self.config.timestep_s
            n = int(round(dur / dt))
            if abs(n * dt - dur) > 1e-9 * max(1.0, dur):
                raise ParameterError("duration_s", duration_s, f"a multiple of timestep_s={dt:g} [s]")
            self._last_duration_s, self._last_steps = dur, n
        mj = self._mj
        while n > 0:
            if self._seg_left == 0:
                self._start_segment()
            k = min(n, self._seg_left)
            mj.mj_step(self.model, self.data, nstep=k)
            n -= k
            self._seg_left -= k

    def _advance_profile(self, period: float) -> None:
        """Advance the d_f reference by ``period`` along the time-optimal trapezoidal profile
        from its current state to rest at the target (replanned each period, so a new command
        takes effect at the next period)."""
        e = self._target - self._x
        sign = 1.0 if e >= 0.0 else -1.0
        dist, u = trapezoid_advance(
            abs(e), sign * self._v, self.config.max_accel_m_per_s2, self.config.max_speed_m_per_s, period
        )
        self._x += sign * dist
        self._v = sign * u
        if self._v == 0.0 and abs(self._target - self._x) < 1e-12:
            self._x = self._target

    def _start_segment(self) -> None:
        """Next IK target at the segment's end; the servos interpolate to it over the segment."""
        period = self.config.ik_period_s
        self._advance_profile(period)
        self._advance_lateral(period)
        p_des = self._spot + self._x * self._normal
        q_prev = self._q_des
        # One Newton step per segment from the last solution: its residual is second order in the
        # 3 mm step and is corrected at the next segment, so it never accumulates.
        q = self._ik.next_q(q_prev, p_des, self._r_des, self._q_home, self._null_gain)
        data = self.data
        qdot, qddot = _servo_reference(q, q_prev, self._qdot_des, data.act, period, data.ctrl)
        self._q_des, self._qdot_des = q, qdot
        # Feedforward torque: the joint's own damping and the inertial and Coriolis torque of the
        # reference motion (gravity is compensated by gravcomp), passed through the damper.
        tau = self._pin.rnea(self._pin_model, self._pin_data, q, qdot, qddot)
        _damper_command(tau, qdot, qddot, self._damping, self.config.armature_kg_m2, self._kv, data.ctrl)
        self._seg_left = self._seg_steps

    # -- measurements --------------------------------------------------------------------------
    def fibre_tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured fibre-tip pose in the world: (position [m] (3,), rotation (3, 3)); the
        rotation's third column is the beam axis."""
        return self.data.site_xpos[self._site].copy(), self.data.site_xmat[self._site].reshape(3, 3).copy()

    def focus_distance_m(self) -> float:
        """Measured d_f [m]: distance from the tip along the beam axis to the tissue plane."""
        p, r = self.fibre_tip_pose()
        n = self.tissue_plane.normal
        cos = -float(n @ r[:, 2])
        if cos <= 1e-6:
            return float("inf")
        return float(n @ (p - self.tissue_plane.origin_m)) / cos

    def spot_position_m(self) -> np.ndarray:
        """Where the beam axis meets the tissue plane (world) [m]."""
        p, r = self.fibre_tip_pose()
        return p + self.focus_distance_m() * r[:, 2]

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Pose of `thermal_camera` from MuJoCo: (position [m], rotation), MuJoCo convention."""
        return self.data.cam_xpos[self._cam].copy(), self.data.cam_xmat[self._cam].reshape(3, 3).copy()

    @property
    def home_posture(self) -> np.ndarray:
        """Joint angles of the `home` keyframe [rad]."""
        return self._q_home.copy()
