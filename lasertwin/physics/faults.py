"""Fault injection: what goes wrong in a real trial, scheduled per trial and usable in sweeps.

A :class:`FaultConfig` is part of :class:`lasertwin.bench.config.BenchConfig`; its default injects
nothing.  Every random draw of a fault comes from the trial's own fault stream
(``numpy.random.default_rng([seed, 2])``), so adding a fault never changes the camera's noise.

Faults, each off by default (times in the trial's clock, [s]):

* camera: a burst of dropped frames (``drop_burst_start_s`` for ``drop_burst_s``); extra random
  drops (``extra_drop_probability``); a latency spike (``latency_spike_start_s`` for
  ``latency_spike_s``, frames arrive ``latency_spike_extra_s`` later); noise beyond spec
  (``extra_noise_k``, white, per pixel) and a bias beyond spec (``bias_k`` from ``bias_start_s``);
  a frozen camera (from ``freeze_start_s`` for ``freeze_s``, frames keep arriving with new
  timestamps and the image of the moment it froze, as a hung driver delivers).
* specimen: a step of its properties at ``property_step_s`` (a vessel or a dry patch under the
  spot): mu_a and kappa multiplied by ``absorption_scale`` and ``conductivity_scale``.
* robot: a push on the hand (``push_force_n`` [N], world frame, from ``push_start_s`` for
  ``push_s``); a commanded d_f outside the workspace (``bad_command_m`` from
  ``bad_command_start_s`` for ``bad_command_s``, in place of the controller's command).
* laser: power drift, P(t) = P0 (1 + ``power_drift_per_s`` t) (clipped at 0).
* scanner (a bench with ``BenchConfig.scanner``): a mirror that sticks from
  ``mirror_stuck_start_s`` (it stays where it is, at rest), and a servo that fails from
  ``servo_failure_start_s`` (its reference is lost: the mirror returns to its rest angle 0 along
  the servo's response), each on ``mirror_stuck_axis`` / ``servo_failure_axis`` (``"x"``, ``"y"``
  or ``"both"``).  Both last to the end of the trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.jit import law
from lasertwin.exceptions import ParameterError

__all__ = ["FaultConfig", "FaultInjector", "FAULT_SCENARIOS", "SCANNER_FAULT_SCENARIOS", "MIRROR_AXES", "power_drift_scale"]

#: The scanner faults' axes: one mirror or both.
MIRROR_AXES = ("x", "y", "both")


@law
def power_drift_scale(drift_per_s: float, t_s: float) -> float:
    """The laser's output at ``t_s`` [s] as a fraction of nominal under a linear drift of
    ``drift_per_s`` [1/s] (never below 0)."""
    return max(0.0, 1.0 + drift_per_s * t_s)

_INF = math.inf


@dataclass(frozen=True)
class FaultConfig:
    """Faults of one trial (module docstring); the default injects none."""

    drop_burst_start_s: float = _INF
    drop_burst_s: float = 0.0
    extra_drop_probability: float = 0.0
    latency_spike_start_s: float = _INF
    latency_spike_s: float = 0.0
    latency_spike_extra_s: float = 0.0
    extra_noise_k: float = 0.0
    bias_k: float = 0.0
    bias_start_s: float = 0.0
    freeze_start_s: float = _INF
    freeze_s: float = 0.0
    property_step_s: float = _INF
    absorption_scale: float = 1.0
    conductivity_scale: float = 1.0
    push_start_s: float = _INF
    push_s: float = 0.0
    push_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bad_command_start_s: float = _INF
    bad_command_s: float = 0.0
    bad_command_m: float = 0.0
    power_drift_per_s: float = 0.0
    mirror_stuck_start_s: float = _INF
    mirror_stuck_axis: str = "x"
    servo_failure_start_s: float = _INF
    servo_failure_axis: str = "x"

    def __post_init__(self) -> None:
        for f in fields(self):
            name = f.name
            value = getattr(self, name)
            if name == "push_force_n":
                vec = check.array(name, value, (3,), unit="N")
                if np.abs(vec).max() > 1e3:
                    raise ParameterError(name, vec.tolist(), "|components| <= 1000 N")
                object.__setattr__(self, name, tuple(float(v) for v in vec))
            elif name.endswith("_start_s"):
                if not (isinstance(value, (int, float)) and not isinstance(value, bool)) or math.isnan(value) or value < 0:
                    raise ParameterError(name, value, "a time >= 0 [s] (inf: never)")
                object.__setattr__(self, name, float(value))
            elif name in ("drop_burst_s", "latency_spike_s", "freeze_s", "push_s", "bad_command_s", "latency_spike_extra_s", "extra_noise_k"):
                object.__setattr__(self, name, check.non_negative(name, value, "s" if name.endswith("_s") else "K"))
            elif name == "property_step_s":
                if not (isinstance(value, (int, float)) and not isinstance(value, bool)) or math.isnan(value) or value < 0:
                    raise ParameterError(name, value, "a time >= 0 [s] (inf: never)")
                object.__setattr__(self, name, float(value))
            elif name == "extra_drop_probability":
                object.__setattr__(self, name, check.in_range(name, value, 0.0, 1.0))
            elif name in ("absorption_scale", "conductivity_scale"):
                object.__setattr__(self, name, check.in_range(name, value, 0.01, 100.0))
            elif name in ("bias_k", "bad_command_m"):
                object.__setattr__(self, name, check.in_range(name, value, -100.0, 100.0, "K" if name == "bias_k" else "m"))
            elif name in ("mirror_stuck_axis", "servo_failure_axis"):
                check.choice(name, value, MIRROR_AXES)
            elif name == "power_drift_per_s":
                object.__setattr__(self, name, check.in_range(name, value, -1.0, 1.0, "1/s"))

    @property
    def active(self) -> bool:
        return self != FaultConfig()


def _within(t: float, start: float, duration: float) -> bool:
    return start <= t < start + duration


class FaultInjector:
    """Applies a :class:`FaultConfig` inside the closed loop (see lasertwin.apps.trial)."""

    def __init__(self, config: FaultConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        self._frozen_image: np.ndarray | None = None
        self.property_step_done = False

    def frame(self, frame: Any, t: float) -> Any:
        """The frame as the faulty camera delivers it (None: lost)."""
        c = self.config
        if frame is None:
            return None
        if _within(t, c.drop_burst_start_s, c.drop_burst_s):
            return None
        if c.extra_drop_probability > 0.0 and self.rng.random() < c.extra_drop_probability:
            return None
        image = frame.image_c
        changed = False
        if _within(t, c.freeze_start_s, c.freeze_s):
            if self._frozen_image is None:
                self._frozen_image = image.copy()
            if self._frozen_image.shape == image.shape:
                image, changed = self._frozen_image, True
        else:
            self._frozen_image = None
            if c.extra_noise_k > 0.0:
                image = image + c.extra_noise_k * self.rng.standard_normal(image.shape)
                changed = True
            if c.bias_k != 0.0 and t >= c.bias_start_s:
                image = image + c.bias_k
                changed = True
        arrival = frame.arrival_time_s
        if _within(t, c.latency_spike_start_s, c.latency_spike_s):
            arrival += c.latency_spike_extra_s
        if changed or arrival != frame.arrival_time_s:
            from dataclasses import replace

            frame = replace(frame, image_c=image, arrival_time_s=arrival)
        return frame

    def power_scale(self, t: float) -> float:
        return power_drift_scale(self.config.power_drift_per_s, t)

    def push_force_n(self, t: float) -> np.ndarray | None:
        c = self.config
        return np.array(c.push_force_n) if _within(t, c.push_start_s, c.push_s) else None

    def command_override_m(self, t: float) -> float | None:
        c = self.config
        return c.bad_command_m if _within(t, c.bad_command_start_s, c.bad_command_s) else None

    def mirror_fault_times_s(self, axis: int) -> tuple[float, float]:
        """(when mirror ``axis`` (0: x, 1: y) sticks, when its servo fails) [s] (inf: never)."""
        c = self.config
        name = "xy"[axis]
        stuck = c.mirror_stuck_start_s if c.mirror_stuck_axis in (name, "both") else _INF
        failed = c.servo_failure_start_s if c.servo_failure_axis in (name, "both") else _INF
        return stuck, failed

    def step_properties(self, solver: Any, t: float) -> None:
        """Apply the specimen's property step to ``solver`` (``tissue``/``set_tissue``) once,
        at the first call with ``t`` at or past ``property_step_s``."""
        if self.property_step_due(t):
            c = self.config
            sp = solver.tissue
            solver.set_tissue(sp.with_(
                absorption_per_m=sp.absorption_per_m * c.absorption_scale,
                conductivity_w_per_m_k=sp.conductivity_w_per_m_k * c.conductivity_scale,
            ))

    def property_step_due(self, t: float) -> bool:
        if not self.property_step_done and t >= self.config.property_step_s:
            self.property_step_done = True
            return True
        return False


#: The fault matrix of ``lasertwin bench faults``: name -> FaultConfig keyword arguments.
FAULT_SCENARIOS: dict[str, dict[str, Any]] = {
    "none": {},
    "drop burst 0.5 s": dict(drop_burst_start_s=30.0, drop_burst_s=0.5),
    "random drops 20 %": dict(extra_drop_probability=0.2),
    "latency spike +0.2 s": dict(latency_spike_start_s=30.0, latency_spike_s=2.0, latency_spike_extra_s=0.2),
    "noise 10x spec": dict(extra_noise_k=0.3),
    "bias -5 K": dict(bias_k=-5.0, bias_start_s=30.0),
    "frozen camera": dict(freeze_start_s=30.0, freeze_s=5.0),
    "dry patch (mu_a x0.5, kappa x0.5)": dict(property_step_s=30.0, absorption_scale=0.5, conductivity_scale=0.5),
    "vessel (kappa x3)": dict(property_step_s=30.0, conductivity_scale=3.0),
    "push 30 N": dict(push_start_s=30.0, push_s=0.3, push_force_n=(30.0, 0.0, 0.0)),
    "d_f command 2 m": dict(bad_command_start_s=30.0, bad_command_s=1.0, bad_command_m=2.0),
    "d_f command -5 cm": dict(bad_command_start_s=30.0, bad_command_s=1.0, bad_command_m=-0.05),
    "d_f command 2 cm (in range)": dict(bad_command_start_s=30.0, bad_command_s=1.0, bad_command_m=0.02),
    "power drift +1 %/s": dict(power_drift_per_s=0.01),
}

#: The scanner's rows of the fault matrix (a bench with ``BenchConfig.scanner`` only).
SCANNER_FAULT_SCENARIOS: dict[str, dict[str, Any]] = {
    "stuck mirror (both)": dict(mirror_stuck_start_s=30.0, mirror_stuck_axis="both"),
    "stuck mirror (x)": dict(mirror_stuck_start_s=30.0, mirror_stuck_axis="x"),
    "servo failure (y)": dict(servo_failure_start_s=30.0, servo_failure_axis="y"),
}
