"""Temperature controllers of the spot: the paper's adaptive law (Eq. 3), a PI and a fixed focus.

Every controller maps what the camera measured at one frame to a requested peak intensity
``I_peak`` in [W/m^2]; :class:`FocusMap` turns that into the fibre-to-tissue distance d_f through
Eq. 2 and the robot's reachable range.  Each satisfies the spot task's controller protocol,
:class:`lasertwin.tasks.spot.Controller` (the task owns that contract and the
:class:`~lasertwin.tasks.spot.ControllerInput` it hands over; both are re-exported here).

Eq. 3 and its units
-------------------
``I_peak = a_T * T_peak + a_f * f(T_surf) + a_r * r(t)``.  The paper gives the initial values
a_T = 0.152, a_f = -0.288, a_r = 1 (tuned on gelatin) but no units.  We read them with

* ``T_peak`` and ``r`` in [degC],
* ``f`` (the surface Laplacian) in [K/mm^2]  (1 K/mm^2 = 1e6 K/m^2),
* ``I_peak`` in [kW/m^2]  (= 0.1 W/cm^2 = 1 mW/mm^2),

so a_T and a_r are in [kW/m^2 per K] and a_f in [kW/m^2 per K/mm^2].  With these units the initial
values ask for ~24 kW/m^2 at 21 degC, which a 0.88 W beam gives at d_f ~ 0.24 m and which heats
gelatin by ~15 K in the first second before the adaptation pulls it back; in W/cm^2 the same
numbers would ask for ~200 kW/m^2 and boil the spot (docs/parameters.md).  The signs
agree with model matching (below): a_r > 0, a_f < 0 (conduction cools a hot spot, f < 0 there, so
the controller adds intensity), a_T either sign.  Inputs and outputs of the classes are SI
([degC], [K/m^2], [W/m^2]); the paper's units live only inside :class:`AdaptiveController`.

The update law (MRAC)
---------------------
The paper does not give it.  Near the spot the surface temperature obeys, to first order,
``dy/dt = -a_p (y - T_amb) + theta_f f + b u`` with b = mu_a/c_v-like gain, b > 0 (more light,
more heat).  The reference model is ``dy_m/dt = a_m (r - y_m)`` (or ``y_m = r`` when
``reference_time_constant_s = 0``); matching gives ideal coefficients a_r* = a_m/b,
a_f* = -theta_f/b, a_T* = (a_p - a_m)/b.  With e = y - y_m and the regressor phi = (y, f, r), the
Lyapunov function V = e^2/2 + (b/2) sum(a~_i^2/gamma_i) has dV/dt = -a_m e^2 under
``da_i/dt = -gamma_i * e * phi_i`` (sign of b known, its size not needed).  What a real
implementation adds, all here:

* **projection** of each coefficient onto bounds that hold the paper's initial values and the
  ideal values of all four tissues (coefficients cannot drift without limit on noise);
* **dead zone**: no adaptation while |e| is below the camera's noise level (default 0.1 K, about
  three times the A655sc's 30 mK NETD), so noise does not make the coefficients random-walk;
* **anti-windup**: when the requested intensity is outside what the optics and the robot can give
  (above the focus intensity at the closest d_f, below it at the farthest), the adaptation step
  that would push further into saturation is skipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from lasertwin.common import validate as check
from lasertwin.common.jit import law, nan_if_none
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics.focus import IntensityLimits, saturation_side
from lasertwin.tasks.spot import Controller, ControllerInput

__all__ = [
    "KW_PER_M2",
    "K_PER_MM2",
    "PAPER_INITIAL_COEFFICIENTS",
    "ControllerInput",
    "Controller",
    "AdaptiveConfig",
    "AdaptiveController",
    "PIConfig",
    "PIController",
    "FixedIntensityController",
    "IntensityLimits",
    "adaptive_law",
    "pi_law",
    "fixed_law",
]

#: [W/m^2] in one kW/m^2: the unit of I_peak in Eq. 3's coefficients.
KW_PER_M2 = 1.0e3
#: [K/m^2] in one K/mm^2: the unit of f(T_surf) in Eq. 3's coefficients.
K_PER_MM2 = 1.0e6
#: The paper's initial (a_T, a_f, a_r), tuned on gelatin; units as in the module docstring.
PAPER_INITIAL_COEFFICIENTS = (0.152, -0.288, 1.0)


def _check_measurement(m: ControllerInput) -> None:
    t, temp, lap, r = m.time_s, m.t_peak_c, m.laplacian_k_per_m2, m.reference_c
    if isinstance(t, float) and isinstance(temp, float) and isinstance(lap, float) and isinstance(r, float) and \
            math.isfinite(t + temp + lap + r):
        return  # the loop's case: four finite floats (a sum of finite floats may overflow: then the checks below)
    check.finite("time_s", m.time_s, "s")
    check.finite("t_peak_c", m.t_peak_c, "degC")
    check.finite("laplacian_k_per_m2", m.laplacian_k_per_m2, "K/m^2")
    check.finite("reference_c", m.reference_c, "degC")


def _check_frame(m: ControllerInput, last_time_s: float | None) -> None:
    """Validate a frame: finite readings, later than the previous frame (the laws take dt from
    the times themselves)."""
    _check_measurement(m)
    if last_time_s is not None and m.time_s <= last_time_s:
        raise ParameterError("time_s", m.time_s, f"> previous frame time {last_time_s:g} s")


@law
def adaptive_law(coefficients: np.ndarray, gains: np.ndarray, lower: np.ndarray, upper: np.ndarray, dead_zone_k: float,
                 time_constant_s: float, last_time_s: float, last_side: int, model_c: float, time_s: float,
                 t_peak_c: float, laplacian_k_per_m2: float, reference_c: float) -> tuple[float, float, float]:
    """Eq. 3 with its MRAC update for one frame (module docstring): the coefficients (a_T, a_f,
    a_r) move by -gamma_i e phi_i dt (e = T_peak - y_m beyond the dead zone, phi = (T_peak [degC],
    f [K/mm^2], r [degC])), projected onto [lower, upper], unless the step would push the last
    request (saturated on ``last_side``, +1 high, -1 low, 0 none) further into saturation; then
    I_peak = a . phi in [W/m^2].

    ``coefficients`` is updated in place; ``last_time_s`` and ``model_c`` are NaN before the
    first frame (no step then; y_m = r).  Returns (I_peak request [W/m^2], the reference model
    y_m [degC], the error e [K])."""
    dt = 0.0 if math.isnan(last_time_s) else time_s - last_time_s
    phi = np.array((t_peak_c, laplacian_k_per_m2 / K_PER_MM2, reference_c))
    if time_constant_s == 0.0 or math.isnan(model_c):
        model = reference_c
    else:  # exact discretisation of dy_m/dt = (r - y_m)/tau with r held over the frame
        model = reference_c + (model_c - reference_c) * math.exp(-dt / time_constant_s)
    e = t_peak_c - model
    if dt > 0.0 and abs(e) > dead_zone_k:
        e_eff = e - math.copysign(dead_zone_k, e)  # continuous at the dead zone's edge
        # anti-windup: d(u) of this step is -e * sum(gamma phi^2) * dt, i.e. the sign of -e
        pushes_up = e_eff < 0.0
        if not ((last_side > 0 and pushes_up) or (last_side < 0 and not pushes_up)):
            for i in range(3):
                step = -gains[i] * e_eff * phi[i] * dt
                coefficients[i] = min(max(coefficients[i] + step, lower[i]), upper[i])
    return np.dot(coefficients, phi) * KW_PER_M2, model, e


@law
def pi_law(integral_w_per_m2: float, last_time_s: float, kp_w_per_m2_k: float, ki_w_per_m2_k_s: float, time_s: float,
           t_peak_c: float, reference_c: float, low_w_per_m2: float, high_w_per_m2: float) -> tuple[float, float, float]:
    """PI on I_peak for one frame: I = integral + Kp e with e = r - T_peak; the integral grows
    by Ki e dt only when that does not drive the request further into saturation, and stays
    within [low, high] (``last_time_s`` NaN before the first frame: dt = 0).  Returns (I_peak
    request [W/m^2], the new integral [W/m^2], the error T_peak - r [K])."""
    dt = 0.0 if math.isnan(last_time_s) else time_s - last_time_s
    e = reference_c - t_peak_c
    candidate = integral_w_per_m2 + ki_w_per_m2_k_s * e * dt
    side = saturation_side(candidate + kp_w_per_m2_k * e, low_w_per_m2, high_w_per_m2)
    value = candidate if (side == 0 or (side > 0 and e < 0) or (side < 0 and e > 0)) else integral_w_per_m2
    integral = min(max(value, low_w_per_m2), high_w_per_m2)
    return integral + kp_w_per_m2_k * e, integral, -e


@law
def fixed_law(intensity_w_per_m2: float, t_peak_c: float, reference_c: float) -> tuple[float, float]:
    """Open loop: (the same I_peak request [W/m^2] whatever the frame, the error T_peak - r [K])."""
    return intensity_w_per_m2, t_peak_c - reference_c


#: :func:`adaptive_law` and :func:`pi_law` compiled for the controllers' per-frame call (the
#: compiled loop compiles the same functions; the numbers are the Python function's, bit for bit,
#: tests/control/test_control.py), where the Python law's numpy calls on 3-vectors cost more
#: than its arithmetic.  error_model "numpy": a division by zero gives inf or NaN, as numpy's.
_adaptive_law = njit(cache=True, nogil=True, error_model="numpy")(adaptive_law)
_pi_law = njit(cache=True, nogil=True, error_model="numpy")(pi_law)


@dataclass(frozen=True)
class AdaptiveConfig:
    """Settings of the adaptive controller; coefficient units as in the module docstring.

    Attributes:
        initial: (a_T, a_f, a_r) at t = 0; default the paper's values.
        gains: adaptation gains (gamma_T, gamma_f, gamma_r) in [coefficient unit / (K * phi unit * s)]
            (phi = (T [degC], f [K/mm^2], r [degC])).  Tuned on simulated nominal gelatin, as the
            paper tuned its initial values on gelatin (experiments/tune_controllers.py; its output
            is experiments/tuning_results.json): scaling this set by 2 lowers the study-profile
            RMSE from 1.12 to 0.91 K, by 4 or more destabilises a fast 3 s ramp (the interlock
            trips); we keep a gain margin of 2 below the last stable scale.
        lower, upper: projection bounds of (a_T, a_f, a_r).
        dead_zone_k: no adaptation while |e| is below this, in [K].
        reference_time_constant_s: time constant 1/a_m of the reference model in [s]; 0 means
            y_m = r (adapt on the tracking error itself).
    """

    initial: tuple[float, float, float] = PAPER_INITIAL_COEFFICIENTS
    gains: tuple[float, float, float] = (2.0e-3, 2.0e-2, 2.0e-3)
    lower: tuple[float, float, float] = (-2.0, -10.0, 0.0)
    upper: tuple[float, float, float] = (2.0, 0.0, 5.0)
    dead_zone_k: float = 0.1
    reference_time_constant_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("initial", "gains", "lower", "upper"):
            vec = check.array(name, getattr(self, name), (3,))
            object.__setattr__(self, name, tuple(float(v) for v in vec))
        if min(self.gains) < 0:
            raise ParameterError("gains", self.gains, "three values >= 0")
        for i, label in enumerate(("a_T", "a_f", "a_r")):
            if not self.lower[i] <= self.initial[i] <= self.upper[i]:
                raise ParameterError(
                    f"initial[{i}] ({label})", self.initial[i], f"[{self.lower[i]:g}, {self.upper[i]:g}] (lower..upper)"
                )
        check.non_negative("dead_zone_k", self.dead_zone_k, "K")
        check.non_negative("reference_time_constant_s", self.reference_time_constant_s, "s")


class AdaptiveController:
    """Eq. 3 with a projected, dead-zoned, anti-windup MRAC update (module docstring)."""

    def __init__(self, config: AdaptiveConfig = AdaptiveConfig()) -> None:
        self.config = config
        self._gains = np.array(config.gains)
        self._lo = np.array(config.lower)
        self._hi = np.array(config.upper)
        self.reset()

    def reset(self) -> None:
        self.coefficients = np.array(self.config.initial, dtype=np.float64)
        #: the previous frame's time [s] (None before the first) and the side its request
        #: saturated on (+1 high, -1 low, 0 none): :func:`adaptive_law`'s memory with the model
        self.last_time_s: float | None = None
        self.last_saturation = 0
        self.model_c: float | None = None
        self.error_k = 0.0

    def update(self, measurement: ControllerInput, limits: IntensityLimits) -> float:
        m = measurement
        _check_frame(m, self.last_time_s)
        c = self.config
        coefficients = self.coefficients.copy()
        request, self.model_c, self.error_k = _adaptive_law(  # floats: one compiled signature
            coefficients, self._gains, self._lo, self._hi, float(c.dead_zone_k), float(c.reference_time_constant_s),
            nan_if_none(self.last_time_s), int(self.last_saturation), nan_if_none(self.model_c), float(m.time_s),
            float(m.t_peak_c), float(m.laplacian_k_per_m2), float(m.reference_c))
        self.coefficients = coefficients
        self.last_time_s = m.time_s
        request = float(request)
        self.last_saturation = saturation_side(request, limits.low_w_per_m2, limits.high_w_per_m2)
        return request

    def state(self) -> dict[str, float]:
        a_t, a_f, a_r = self.coefficients.tolist()
        return {"a_T": a_t, "a_f": a_f, "a_r": a_r, "error_k": float(self.error_k)}


@dataclass(frozen=True)
class PIConfig:
    """PI on I_peak: I = I_0 + Kp e + Ki int(e) with e = r - T_peak, clamping anti-windup.

    Attributes:
        kp_w_per_m2_k: proportional gain in [W/m^2 per K].
        ki_w_per_m2_k_s: integral gain in [W/m^2 per (K s)].
        initial_w_per_m2: the integrator's value at t = 0 (a feed-forward guess) in [W/m^2].
    Defaults tuned on simulated nominal gelatin (experiments/tune_controllers.py; output in
    experiments/tuning_results.json): the lowest study-profile RMSE (0.33 K) among the gains that
    stay stable on 3, 20 and 40 s ramps with every gain doubled, and keep the arm calm (Kp sets
    the frame-to-frame d_f chatter: 0.3 mm at Kp = 1000, 4.3 mm at 8000).
    """

    kp_w_per_m2_k: float = 1.0e3
    ki_w_per_m2_k_s: float = 8.0e3
    initial_w_per_m2: float = 10.0e3

    def __post_init__(self) -> None:
        check.non_negative("kp_w_per_m2_k", self.kp_w_per_m2_k, "W/(m^2 K)")
        check.non_negative("ki_w_per_m2_k_s", self.ki_w_per_m2_k_s, "W/(m^2 K s)")
        check.non_negative("initial_w_per_m2", self.initial_w_per_m2, "W/m^2")


class PIController:
    """PI on the spot temperature with conditional-integration anti-windup."""

    def __init__(self, config: PIConfig = PIConfig()) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.integral_w_per_m2 = self.config.initial_w_per_m2
        self.last_time_s: float | None = None  # the previous frame's time [s]
        self.error_k = 0.0

    def update(self, measurement: ControllerInput, limits: IntensityLimits) -> float:
        m = measurement
        _check_frame(m, self.last_time_s)
        c = self.config
        request, integral, self.error_k = _pi_law(  # floats: one compiled signature
            float(self.integral_w_per_m2), nan_if_none(self.last_time_s), float(c.kp_w_per_m2_k),
            float(c.ki_w_per_m2_k_s), float(m.time_s), float(m.t_peak_c), float(m.reference_c),
            float(limits.low_w_per_m2), float(limits.high_w_per_m2))
        self.integral_w_per_m2 = float(integral)
        self.last_time_s = m.time_s
        return request

    def state(self) -> dict[str, float]:
        return {"integral_w_per_m2": self.integral_w_per_m2, "error_k": float(self.error_k)}


@dataclass
class FixedIntensityController:
    """Open loop: the same I_peak (so the same d_f) whatever the camera sees.

    Attributes:
        intensity_w_per_m2: the constant request in [W/m^2].
    """

    intensity_w_per_m2: float
    error_k: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        check.positive("intensity_w_per_m2", self.intensity_w_per_m2, "W/m^2")

    def reset(self) -> None:
        self.error_k = 0.0

    def update(self, measurement: ControllerInput, limits: IntensityLimits) -> float:
        _check_measurement(measurement)
        request, self.error_k = fixed_law(self.intensity_w_per_m2, measurement.t_peak_c, measurement.reference_c)
        return request

    def state(self) -> dict[str, float]:
        return {"error_k": float(self.error_k)}
