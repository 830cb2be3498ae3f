"""Configuration of the Panda twin (:class:`RobotConfig`, SI units) and Franka's hardware
Cartesian limits that bound it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lasertwin.common import validate as check
from lasertwin.physics import layout
from lasertwin.physics.layout import Layout
from lasertwin.exceptions import ParameterError

__all__ = ["RobotConfig", "FRANKA_MAX_SPEED_M_PER_S", "FRANKA_MAX_ACCEL_M_PER_S2"]

#: Franka hardware Cartesian limits (Franka control parameters documentation).
FRANKA_MAX_SPEED_M_PER_S = 1.7
FRANKA_MAX_ACCEL_M_PER_S2 = 13.0


@dataclass(frozen=True)
class RobotConfig:
    """Configuration of :class:`PandaTwin` (SI units)."""

    #: physics step [s] (Franka's 1 kHz loop)
    timestep_s: float = 0.001
    #: period at which the focus controller commands d_f [s] (used by the benchmark)
    control_period_s: float = 0.01
    #: period of the IK update: joint targets are interpolated linearly in between [s]
    ik_period_s: float = 0.01
    #: Cartesian speed limit of the fibre along its axis [m/s] (the lab's own limit)
    max_speed_m_per_s: float = 0.3
    #: Cartesian acceleration limit [m/s^2] (the lab's own limit)
    max_accel_m_per_s2: float = 2.4
    #: spot on the specimen (world x, y) [m]; None: the specimen centre
    target_xy_m: tuple[float, float] | None = None
    #: d_f of the `home` keyframe [m]
    home_focus_distance_m: float = 0.15
    #: smallest d_f: clearance of the holder tip above the tissue [m]
    min_clearance_m: float = 0.01
    #: margin kept from every joint limit [rad]
    joint_limit_margin_rad: float = 0.1
    #: servo bandwidth [Hz] and damping ratio of the joint position servos
    servo_bandwidth_hz: float = 20.0
    servo_damping_ratio: float = 1.0
    #: joint armature [kg m^2] and viscous damping [N m s/rad] (menagerie Panda)
    armature_kg_m2: float = 0.1
    joint_damping_n_m_s_per_rad: float = 1.0
    #: "saturate": clip d_f into the reachable range and flag it; "raise": UnreachableError
    on_unreachable: str = "saturate"
    #: gain of the nullspace pull toward the home posture [1/s]
    nullspace_gain_per_s: float = 2.0
    #: delay of the d_f command path from the bench to the arm [s] (0: the same tick)
    command_latency_s: float = 0.0
    #: spread of that delay: a uniform draw on [0, command_jitter_s] is added per command [s]
    command_jitter_s: float = 0.0
    #: where the specimen and the camera stand relative to the arm's base (sets the d_f reach)
    layout: Layout = Layout()
    #: d_f the bench pre-positions the fibre to before the laser opens [m]; None: the task's
    #: first command (the controller's first request)
    start_focus_distance_m: float | None = None
    #: MuJoCo's contact detection (False: off).  A trial never relies on contacts: the holder
    #: stays at least ``min_clearance_m`` above the tissue, the IK keeps the arm within its joint
    #: limits (constraints of their own, which stay on) and no part of the arm reaches the table,
    #: the specimen or the camera within the reachable d_f range (tests/physics/test_robot.py
    #: runs the focus range with contacts on: no contact, the same joint angles bit for bit).
    #: Off, a step skips the collision pass over the arm's meshes (~20 % of the arm's CPU).
    contacts: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.contacts, bool):
            raise ParameterError("contacts", self.contacts, "True or False")
        dt = check.positive("timestep_s", self.timestep_s, "s")
        check.in_range("timestep_s", dt, 1e-5, 0.01, "s")
        for name in ("control_period_s", "ik_period_s"):
            period = check.positive(name, getattr(self, name), "s")
            ratio = period / dt
            if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
                raise ParameterError(name, period, f"a positive multiple of timestep_s={dt:g} [s]")
        if self.ik_period_s > self.control_period_s + 1e-12:
            raise ParameterError("ik_period_s", self.ik_period_s, f"<= control_period_s={self.control_period_s:g} [s]")
        check.in_range("max_speed_m_per_s", self.max_speed_m_per_s, 0.0, FRANKA_MAX_SPEED_M_PER_S, "m/s", lo_open=True)
        check.in_range("max_accel_m_per_s2", self.max_accel_m_per_s2, 0.0, FRANKA_MAX_ACCEL_M_PER_S2, "m/s^2", lo_open=True)
        if not isinstance(self.layout, Layout):
            raise ParameterError("layout", self.layout, "a lasertwin.physics.layout.Layout")
        if self.target_xy_m is not None:
            xy = check.array("target_xy_m", self.target_xy_m, (2,), unit="m")
            centre = np.array(self.layout.specimen_centre_m[:2])
            half = np.array(layout.SPECIMEN_SIZE_M[:2]) / 2
            if np.any(np.abs(xy - centre) > half):
                raise ParameterError(
                    "target_xy_m", xy.tolist(), f"a point on the specimen's top face, |xy - {centre.tolist()}| <= {half.tolist()} [m]"
                )
            object.__setattr__(self, "target_xy_m", (float(xy[0]), float(xy[1])))
        check.in_range("min_clearance_m", self.min_clearance_m, 0.002, 0.1, "m")
        check.in_range("home_focus_distance_m", self.home_focus_distance_m, self.min_clearance_m, 0.4, "m")
        check.in_range("joint_limit_margin_rad", self.joint_limit_margin_rad, 0.0, 0.5, "rad")
        check.in_range("servo_bandwidth_hz", self.servo_bandwidth_hz, 0.5, 0.1 / self.timestep_s, "Hz")
        check.in_range("servo_damping_ratio", self.servo_damping_ratio, 0.1, 5.0)
        check.in_range("armature_kg_m2", self.armature_kg_m2, 0.0, 10.0, "kg m^2")
        check.in_range("joint_damping_n_m_s_per_rad", self.joint_damping_n_m_s_per_rad, 0.0, 100.0, "N m s/rad")
        check.choice("on_unreachable", self.on_unreachable, ("saturate", "raise"))
        check.in_range("nullspace_gain_per_s", self.nullspace_gain_per_s, 0.0, 50.0, "1/s")
        check.in_range("command_latency_s", self.command_latency_s, 0.0, 0.5, "s")
        check.in_range("command_jitter_s", self.command_jitter_s, 0.0, 0.5, "s")
        if self.start_focus_distance_m is not None:
            start = check.in_range("start_focus_distance_m", self.start_focus_distance_m, self.min_clearance_m, 1.5, "m")
            object.__setattr__(self, "start_focus_distance_m", start)
        for name in _FLOAT_FIELDS:  # store plain floats (validated above)
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def target_xy(self) -> np.ndarray:
        """The target spot (world x, y) [m]."""
        if self.target_xy_m is None:
            return np.array(self.layout.specimen_centre_m[:2], dtype=np.float64)
        return np.array(self.target_xy_m, dtype=np.float64)

    @property
    def command_delayed(self) -> bool:
        """Whether d_f commands take time to reach the arm."""
        return self.command_latency_s > 0.0 or self.command_jitter_s > 0.0


_FLOAT_FIELDS = (
    "timestep_s", "control_period_s", "ik_period_s", "max_speed_m_per_s", "max_accel_m_per_s2",
    "home_focus_distance_m", "min_clearance_m", "joint_limit_margin_rad", "servo_bandwidth_hz",
    "servo_damping_ratio", "armature_kg_m2", "joint_damping_n_m_s_per_rad", "nullspace_gain_per_s",
    "command_latency_s", "command_jitter_s",
)

