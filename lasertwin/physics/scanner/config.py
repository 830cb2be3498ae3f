"""The two-axis galvanometer scanner as data: :class:`AxisConfig` (one mirror's servo) and
:class:`ScannerConfig` (two axes and where their mirrors stand on the beam).

Angles are the mirrors' *mechanical* angles [rad]; the beam turns by twice the mechanical angle
(the optical angle).  The defaults are a Thorlabs GVS011-class galvanometer (10 mm beam, moving
magnet, capacitive position detector): small-angle bandwidth 1 kHz, +-20 deg mechanical travel;
docs/parameters.md gives the datasheet figures and how the servo's figures follow from them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = ["SPOT_MODELS", "REFERENCE_HOLDS", "AxisConfig", "ScannerConfig"]

#: How a sub-step's spot is cell-averaged: ``"footprint"`` (the exact tilted footprint of the
#: deflected pose, :meth:`lasertwin.physics.optics.Footprint.cell_average_on`) or ``"circular"``
#: (the exact erf average of the circular spot of the footprint's centre radius and transmitted
#: power; faster, and in error by the footprint's ``fast_path_error_bound``).
SPOT_MODELS = ("footprint", "circular")

#: How the scan head feeds a frame's reference samples to the servos at ``servo_step_s``:
#: ``"zero"`` (each sample held over its part of the frame, a staircase) or ``"linear"`` (a
#: first-order hold: the reference ramps from the previous sample to this one over the sample's
#: part, reaching it at the part's end, as a scan card's vector interpolation does).
REFERENCE_HOLDS = ("zero", "linear")


@dataclass(frozen=True)
class AxisConfig:
    """One mirror's closed-loop servo: theta'' = w_n^2 (theta_ref - theta) - 2 zeta w_n theta',
    with its velocity and angle clamped (:func:`lasertwin.physics.scanner.servo.servo_step`).

    Attributes:
        natural_frequency_hz: f_n = w_n / (2 pi) [Hz] (0.05-100 kHz).  Default 1 kHz: the
            GVS011's small-angle (+-0.2 deg) bandwidth (at zeta = 0.707 the -3 dB bandwidth is f_n).
        damping_ratio: zeta [1], in [0.05, 0.99] (an underdamped tuning, as galvo servos are).
            Default 0.7 (an estimate fitting the datasheet's bandwidth and 400 us step response).
        max_angle_rad: mechanical angle limit [rad] (the mirror's stop), in (0, pi/4].
            Default 20 deg (the GVS011's +-20 deg mechanical travel).
        max_rate_rad_per_s: mechanical angular velocity limit [rad/s] (the servo's slew limiter),
            > 0.  Default 140 rad/s: the GVS011's 130 Hz full-speed sine at half travel
            (2 pi x 130 Hz x 10 deg = 143 rad/s peak).
    """

    natural_frequency_hz: float = 1000.0
    damping_ratio: float = 0.7
    max_angle_rad: float = math.radians(20.0)
    max_rate_rad_per_s: float = 140.0

    def __post_init__(self) -> None:
        check.in_range("natural_frequency_hz", self.natural_frequency_hz, 50.0, 1.0e5, "Hz")
        check.in_range("damping_ratio", self.damping_ratio, 0.05, 0.99)
        check.in_range("max_angle_rad", self.max_angle_rad, 0.0, math.pi / 4.0, "rad", lo_open=True)
        check.in_range("max_rate_rad_per_s", self.max_rate_rad_per_s, 0.0, 1.0e5, "rad/s", lo_open=True)
        for name in ("natural_frequency_hz", "damping_ratio", "max_angle_rad", "max_rate_rad_per_s"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def omega_n_rad_per_s(self) -> float:
        """w_n = 2 pi f_n [rad/s]."""
        return 2.0 * math.pi * self.natural_frequency_hz


@dataclass(frozen=True)
class ScannerConfig:
    """A two-axis galvanometer scan head on the fibre tip (the handpiece's exit).

    The beam leaves along the tip's z axis and meets the X mirror first, then the Y mirror.  In
    the unfolded picture used here (each fixed fold mirror removed) the X mirror turns the beam
    by 2 theta_x about an axis parallel to the tip's y axis through its pivot, the Y mirror by
    2 theta_y about an axis parallel to the tip's x axis through its pivot
    (:mod:`lasertwin.physics.scanner.geometry`).

    Attributes:
        x_axis, y_axis: the two mirrors' servos.
        x_mirror_position_m, y_mirror_position_m: the pivots' signed positions along the
            undeflected beam from the tip [m] (negative: upstream of the exit, inside the
            handpiece), each in [-0.5, 0.5] m, the Y pivot downstream of the X pivot.  Defaults
            -30 mm and -18 mm: a compact head for a 10 mm beam (12 mm between the pivots) just
            behind the exit (the twin's choice).
        servo_step_s: the longest servo sub-step [s], in [1e-7, 1e-3]; the servo and the mirrors'
            watchdog run at this rate or finer.  Default 10 us: the XY2-100 scan-head protocol's
            100 kHz position rate.
        substeps_per_sample: heat sub-steps per sample of a frame's scan reference (>= 1); each
            sub-step sources the trapezoidal mean of the spot at its two ends.
        spot_model: one of :data:`SPOT_MODELS`.
        reference_hold: one of :data:`REFERENCE_HOLDS`.  Default ``"zero"``: the staircase the
            head has always fed (it keeps earlier runs' numbers bit for bit); ``"linear"`` is the
            scan card's interpolation between the frame's samples, the realistic drive.
        watchdog_tolerance_rad: the mirrors' position watchdog trips when a measured angle leaves
            the nominal servo's response to its reference by more than this [rad, mechanical],
            in (0, 0.1].  Default 1 mrad (0.06 deg; the GVS011's repeatability is 15 urad).
        watchdog_hold_s: ... for longer than this [s], in [0, 0.01].  Default 100 us (ten
            samples of the XY2-100 rate): a few samples of a glitch never trip it.
    """

    x_axis: AxisConfig = AxisConfig()
    y_axis: AxisConfig = AxisConfig()
    x_mirror_position_m: float = -0.030
    y_mirror_position_m: float = -0.018
    servo_step_s: float = 1.0e-5
    substeps_per_sample: int = 1
    spot_model: str = "footprint"
    reference_hold: str = "zero"
    watchdog_tolerance_rad: float = 1.0e-3
    watchdog_hold_s: float = 1.0e-4

    def __post_init__(self) -> None:
        for name in ("x_axis", "y_axis"):
            if not isinstance(getattr(self, name), AxisConfig):
                raise ParameterError(name, getattr(self, name), "a lasertwin.physics.scanner.AxisConfig")
        zx = check.in_range("x_mirror_position_m", self.x_mirror_position_m, -0.5, 0.5, "m")
        zy = check.in_range("y_mirror_position_m", self.y_mirror_position_m, -0.5, 0.5, "m")
        if not zy > zx:
            raise ParameterError("y_mirror_position_m", zy, f"> x_mirror_position_m = {zx:g} m (the Y mirror follows the X mirror)")
        object.__setattr__(self, "x_mirror_position_m", zx)
        object.__setattr__(self, "y_mirror_position_m", zy)
        object.__setattr__(self, "servo_step_s", check.in_range("servo_step_s", self.servo_step_s, 1.0e-7, 1.0e-3, "s"))
        object.__setattr__(self, "substeps_per_sample", check.integer("substeps_per_sample", self.substeps_per_sample, 1))
        check.choice("spot_model", self.spot_model, SPOT_MODELS)
        check.choice("reference_hold", self.reference_hold, REFERENCE_HOLDS)
        object.__setattr__(self, "watchdog_tolerance_rad",
                           check.in_range("watchdog_tolerance_rad", self.watchdog_tolerance_rad, 0.0, 0.1, "rad", lo_open=True))
        object.__setattr__(self, "watchdog_hold_s", check.in_range("watchdog_hold_s", self.watchdog_hold_s, 0.0, 0.01, "s"))

    @property
    def axes(self) -> tuple[AxisConfig, AxisConfig]:
        """(x_axis, y_axis)."""
        return self.x_axis, self.y_axis

    @property
    def mirror_separation_m(self) -> float:
        """Y pivot minus X pivot along the undeflected beam [m]."""
        return self.y_mirror_position_m - self.x_mirror_position_m
