"""Tasks: the goal of a trial, apart from its physics.

A task owns what the bench does not: the reference profile r(t), what it measures from a camera
frame, how a controller's request becomes a bench :class:`lasertwin.bench.signals.Command`, the series
it logs and the metrics it reports.  :func:`lasertwin.loop.runner.run` steps a bench under a task and
a controller; the region-of-interest task lives in :mod:`lasertwin.tasks.region`.

The task protocol is :class:`lasertwin.tasks.protocol.Task` (:class:`SpotTask` is the reference).
What the spot task gives its controller at each fresh frame is a :class:`ControllerInput`; what it
needs of the controller is :class:`Controller` (``SpotTask.controller_type``), checked when the
task starts.  The laws that satisfy it live in :mod:`lasertwin.control.builtin`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.jit import law
from lasertwin.physics.camera import surface_laplacian
from lasertwin.physics.optics.focus import IntensityLimits
from lasertwin.bench.signals import Command, Observation, TickTruth
from .protocol import check_controller, checked_request
from .errors import error_structure

__all__ = ["check_reachable", "Profile", "ControllerInput", "Controller", "SpotTask", "SPOT_COLUMNS", "spot_metrics", "rmse", "reference_c"]


@law
def reference_c(time_s: float, initial_c: float, target_c: float, ramp_s: float) -> float:
    """r(t) [degC]: a linear ramp from ``initial_c`` at t = 0 to ``target_c`` at ``ramp_s`` [s],
    then the hold at ``target_c`` (before t = 0: ``initial_c``; ``ramp_s`` 0: the target at once)."""
    if ramp_s == 0.0:
        return target_c
    frac = min(max(time_s / ramp_s, 0.0), 1.0)
    return initial_c + (target_c - initial_c) * frac


@dataclass(frozen=True)
class ControllerInput:
    """What one camera frame gives the controller.

    Attributes:
        time_s: exposure time of the frame, in [s].
        t_peak_c: measured temperature at the spot, in [degC].
        laplacian_k_per_m2: measured surface Laplacian at the spot, in [K/m^2].
        reference_c: r(t) at the frame's time, in [degC].
    """

    time_s: float
    t_peak_c: float
    laplacian_k_per_m2: float
    reference_c: float


@runtime_checkable
class Controller(Protocol):
    """A spot-temperature controller: one call per camera frame (what :class:`SpotTask` needs)."""

    def reset(self) -> None: ...

    def update(self, measurement: ControllerInput, limits: IntensityLimits) -> float:
        """Requested I_peak in [W/m^2] (may lie outside ``limits``; the caller saturates)."""
        ...

    def state(self) -> dict[str, float]: ...


@dataclass(frozen=True)
class Profile:
    """r(t): a linear ramp from the specimen's initial temperature to ``target_c``, then a hold.

    The paper gives the target (50 degC) and the hold (70 s), not the ramp's length; we take 20 s,
    so that a trial lasts the 90 s of heating the study is sized for, a ramp of ~1.5 K/s.
    """

    target_c: float = 50.0
    ramp_s: float = 20.0
    hold_s: float = 70.0

    def __post_init__(self) -> None:
        check.in_range("target_c", self.target_c, 0.0, 100.0, "degC")
        check.in_range("ramp_s", self.ramp_s, 0.0, 3600.0, "s")
        check.in_range("hold_s", self.hold_s, 0.0, 3600.0, "s", lo_open=True)

    @property
    def duration_s(self) -> float:
        return self.ramp_s + self.hold_s

    def reference_c(self, time_s: float | np.ndarray, initial_c: float) -> float | np.ndarray:
        """r(t) in [degC] (:func:`reference_c`), at one time or at each of an array's."""
        if type(time_s) is float or np.ndim(time_s) == 0:  # the loop's case, twice per tick: no array machinery
            return reference_c(float(time_s), initial_c, self.target_c, self.ramp_s)
        times = np.asarray(time_s, dtype=float)
        return np.array([reference_c(t, initial_c, self.target_c, self.ramp_s) for t in times.ravel().tolist()],
                        dtype=float).reshape(times.shape)


#: The spot task's series, in the order the study's CSVs hold them (all SI; see TrialResult).
def check_reachable(profile: Profile, initial_c: float, name: str = "task.profile.target_c") -> None:
    """ParameterError unless heating can meet ``profile``'s target: above the specimen's initial
    temperature ``initial_c`` (the rig has a laser and no cooling: a target at or below the start
    is never reached, and such a trial would run to its end kelvins off).  A target above the
    interlock's limit stays allowed: the interlock stops that trial, which is how it is tested."""
    from lasertwin.exceptions import ParameterError

    if not initial_c < profile.target_c:
        raise ParameterError(name, profile.target_c, f"({initial_c:g}, 100] degC",
                             "above the specimen's initial temperature: the rig only heats")


SPOT_COLUMNS = tuple(
    "time_s reference_c reference_measured_c t_measured_c t_true_c laplacian_k_per_m2 i_request_w_per_m2 "
    "i_delivered_w_per_m2 d_f_command_m d_f_actual_m spot_radius_m spot_offset_m frame_age_s saturation "
    "laser_on a_T a_f a_r q1 q2 q3 q4 q5 q6 q7".split()
)


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """RMS of a - b over the entries where both are finite (NaN if none)."""
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2))) if ok.any() else float("nan")


def spot_metrics(series: dict[str, np.ndarray], profile: Profile) -> dict[str, float]:
    """RMSE (measured, as the paper, and true), overshoot, settling time, d_f range and the error
    structure of :func:`lasertwin.tasks.errors.error_structure`."""
    t = series["time_s"]
    r = series["reference_c"]
    hold = t >= profile.ramp_s
    true_err = series["t_true_c"] - r
    # Settled once the true error stays within +-1 K for the rest of the hold (NaN: never).
    band = 1.0  # [K]
    settle = float("nan")
    if hold.any():
        outside = np.nonzero(hold & ~(np.abs(true_err) <= band))[0]
        first_in = outside[-1] + 1 if outside.size else int(np.argmax(hold))
        if first_in < len(t):
            settle = float(t[first_in] - profile.ramp_s)
    d = series["d_f_actual_m"]
    return {
        "rmse_measured_k": rmse(series["t_measured_c"], series["reference_measured_c"]),
        "rmse_true_k": rmse(series["t_true_c"], r),
        "overshoot_k": float(max(0.0, np.nanmax(series["t_true_c"]) - profile.target_c)),
        "max_true_c": float(np.nanmax(series["t_true_c"])),
        "settling_time_s": settle,
        "d_f_min_m": float(np.nanmin(d)),
        "d_f_max_m": float(np.nanmax(d)),
        "hold_rmse_true_k": rmse(series["t_true_c"][hold], r[hold]),
        **error_structure(series, profile.ramp_s),
    }


class SpotTask:
    """The paper's task: the spot's temperature follows r(t), through d_f alone (Eq. 2, 3).

    Measures T_peak (the bench's fit at the aim point) and the surface Laplacian f of Eq. 3 from
    each fresh frame; the controller's I_peak request goes through the bench's
    :class:`lasertwin.physics.optics.focus.FocusMap` to a d_f command.

    Args:
        profile: r(t).
        initial_c: the specimen's initial temperature [degC] (where r(t) starts).
        max_temperature_c: the interlock's limit [degC], for the time-over-limit metric.
    """

    columns = SPOT_COLUMNS
    #: what the controller given to :meth:`start` must provide
    controller_type = Controller

    def __init__(self, profile: Profile, initial_c: float, max_temperature_c: float = 60.0) -> None:
        if not isinstance(profile, Profile):
            from lasertwin.exceptions import ParameterError

            raise ParameterError("profile", profile, "a lasertwin.tasks.spot.Profile")
        self.profile = profile
        self.initial_c = check.finite("initial_c", initial_c, "degC")
        self.max_temperature_c = float(max_temperature_c)
        self.duration_s = profile.duration_s

    def start(self, bench: Any, controller: Any) -> Command:
        check_controller(controller, self.controller_type)
        t0_c = self.initial_c
        self._bench = bench
        self._limits = bench.focus.limits
        probe = copy.deepcopy(controller)
        first = probe.update(ControllerInput(0.0, t0_c, 0.0, self.profile.reference_c(0.0, t0_c)), self._limits)
        self._d_cmd, _ = bench.focus.distance_m(first)
        self._request = math.nan
        return Command(self._d_cmd)

    def act(self, k: int, obs: Observation, controller: Any, series: dict[str, np.ndarray]) -> Command:
        saturation = 0
        if obs.fresh:
            frame = obs.frame
            bench = self._bench
            t_exp = frame.exposure_time_s
            lap = surface_laplacian(frame, bench.aim_xy_m, bench.camera)
            r_frame = self.profile.reference_c(t_exp, self.initial_c)
            if obs.laser_on:
                self._request = checked_request(controller.update, k, obs.time_s,
                                                ControllerInput(t_exp, obs.peak_c, lap, r_frame), self._limits)
                self._d_cmd, saturation = bench.focus.distance_m(self._request)
            series["t_measured_c"][k] = obs.peak_c
            series["reference_measured_c"][k] = r_frame
            series["laplacian_k_per_m2"][k] = lap
            series["frame_age_s"][k] = obs.time_s - t_exp
        series["i_request_w_per_m2"][k] = self._request
        series["saturation"][k] = saturation
        return Command(self._d_cmd)

    @property
    def command_m(self) -> float:
        """The d_f the task commands now [m] (after :meth:`start`)."""
        return self._d_cmd

    @property
    def request_w_per_m2(self) -> float:
        """The controller's last I_peak request [W/m^2] (NaN before the first)."""
        return self._request

    def after_step(self, k: int, truth: TickTruth, bench: Any, series: dict[str, np.ndarray]) -> None:
        """Nothing beyond the truth columns the runner fills."""

    def finish(self, series: dict[str, np.ndarray], dt: float) -> dict[str, float]:
        series["time_s"] = np.arange(len(series["time_s"])) * dt
        series["reference_c"] = self.profile.reference_c(series["time_s"], self.initial_c)
        metrics = spot_metrics(series, self.profile)
        metrics["time_over_limit_s"] = float(np.count_nonzero(series["t_true_c"] > self.max_temperature_c) * dt)
        return metrics
