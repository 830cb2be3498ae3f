"""``lasertwin/SpotHeating-v0``: the paper's spot task as a Gymnasium environment on the bench.

One step is one camera frame period (10 ms at the paper's 100 fps).  The environment is the twin,
not a look-alike: it builds the study's trial (:func:`lasertwin.apps.specimens.plan_specimens`) and steps its
bench (:mod:`lasertwin.bench.full`) exactly as :func:`lasertwin.loop.runner.run` does under the spot task,
with the policy's action in place of the controller's d_f command.

Episodes and seeds.  ``reset(seed=s)`` builds trial ``<tissue>_0`` of a study with seed ``s``:
the specimen is drawn, and the camera's noise seeded, as ``lasertwin run --tissue T --seed s``
does; with ``tissue=None`` the tissue is drawn from the environment's generator first.  A reset
without a seed draws the next study seed from that generator.  The fibre is pre-positioned, laser
off, where a controller would ask on the untouched specimen: the paper's adaptive law by default,
or ``options={"preposition": controller}`` (any :class:`lasertwin.tasks.spot.Controller`; a copy is
asked, the object is not advanced), or ``options={"d_f_m": d}``.

Action (``action=``), one command per frame, a ``Box`` of shape (1,), float64:

* ``"d_f"`` (default): a in [-1, 1] -> d_f = lo + (a + 1)/2 (hi - lo) over the robot's reach
  [lo, hi] (:attr:`lasertwin.physics.robot.PandaTwin.focus_range_m`);
* ``"intensity"``: a in [-1, 1] -> I_peak = I_lo (I_hi / I_lo)^((a + 1)/2), log-spaced over the
  intensities the reach gives (:attr:`lasertwin.physics.optics.focus.FocusMap.limits`), then Eq. 2 to d_f;
* ``"d_f_m"``: d_f itself [m], Box [lo, hi]: what replays a controller's commands bit for bit
  (a float64 round trip through a normalised map loses last bits).

A finite action outside the Box is clipped into it (documented clip; ``info["action_clipped"]``
says so); NaN or inf raises :class:`lasertwin.exceptions.ParameterError` and leaves the episode
as it was.  After an interlock trip the bench holds the fibre retracted whatever the action.

Observation (a ``Dict`` of float64 ``Box`` es of shape (1,), SI units; ``image=True`` adds the
camera's window around the spot, (n, n) float32 [degC]): ``t_peak_c`` (T_peak of the newest fresh
frame), ``laplacian_k_per_m2`` (f of Eq. 3 on it), ``reference_c`` (r at that frame's exposure),
``reference_slope_k_per_s`` (dr/dt there), ``reference_now_c`` (r at the current tick),
``exposure_time_s``, ``frame_age_s``, ``d_f_m`` (measured), ``fresh`` (1: a new frame arrived this
tick), ``laser_on``.  Before the first frame arrives the readings hold the untouched specimen
(T_peak = r(0), f = 0).  Values are clipped into the space's bounds.

Reward: -(T_peak - r)^2 [K^2] on the newest fresh frame (``reward_on="measured"``, the paper's
error; held between frames) or -(T_true - r(t))^2 at the tick (``"true"``); minus
``trip_penalty`` [K^2, default 100: 10 K off] for every frame left in the profile on the step the
interlock trips or the trial runs away, so that ending an episode early never pays (a fixed
penalty would make an early trip cheaper than tracking badly to the end).  ``terminated`` on
a trip or a runaway (true surface past the bench's validity limit), ``truncated`` at the
profile's end.  ``info`` carries the true temperature and the series columns of the step (a
reading not taken this tick is None).
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lasertwin.physics.camera import surface_laplacian
from lasertwin.control.builtin import AdaptiveController, ControllerInput
from lasertwin.exceptions import ParameterError
from lasertwin.bench.signals import Command, runaway as past_validity
from lasertwin.apps.specimens import plan_specimens
from lasertwin.tasks.protocol import check_controller
from lasertwin.tasks.spot import Controller, Profile
from lasertwin.physics.tissue import TISSUE_NAMES
from lasertwin.apps.trial import TrialConfig
from .episode import end_of_step
from .view import EpisodeView

__all__ = ["ACTION_MODES", "SpotHeatingEnv", "ControllerPolicy"]

ACTION_MODES = ("d_f", "intensity", "d_f_m")
_BIG = 1.0e12


def _opt(value: float) -> float | None:
    """None for a reading not taken this tick (NaN would make two equal infos compare unequal)."""
    return None if math.isnan(value) else value


def _box(lo: float, hi: float) -> spaces.Box:
    return spaces.Box(lo, hi, shape=(1,), dtype=np.float64)


class SpotHeatingEnv(gym.Env):
    """The spot task (module docstring).

    Args:
        tissue: one of TISSUE_NAMES, or None for a tissue drawn at each reset.
        profile: r(t) (default the study's 20 s ramp to 50 degC and 70 s hold).
        template: every other trial setting (the bench's beam, camera, faults, safety, grid; the
            gains of the default pre-positioning controller); its specimen, seed, fidelity and
            profile are replaced.
        fidelity: "full" (the MuJoCo arm and the 3-D solver) or "fast" (the reduced bench).
        action: one of ACTION_MODES.
        image: add the camera window to the observation.
        reward_on: "measured" or "true".
        trip_penalty: [K^2] per frame left, subtracted on an interlock trip or a runaway.
        render_mode: None or "rgb_array" (the MuJoCo scene, headless, beside the camera window).
        record: path of a Rerun .rrd file that each episode is recorded into (one file per
            episode: ``name.rrd``, ``name-1.rrd``, ...), or None.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, tissue: str | None = "gelatin", profile: Profile | None = None,
                 template: TrialConfig | None = None, fidelity: str = "full", action: str = "d_f",
                 image: bool = False, reward_on: str = "measured", trip_penalty: float = 100.0,
                 render_mode: str | None = None, record: str | None = None) -> None:
        if tissue is not None and tissue not in TISSUE_NAMES:
            raise ParameterError("tissue", tissue, "None or one of " + ", ".join(TISSUE_NAMES))
        if action not in ACTION_MODES:
            raise ParameterError("action", action, "one of " + ", ".join(ACTION_MODES))
        if reward_on not in ("measured", "true"):
            raise ParameterError("reward_on", reward_on, "'measured' or 'true'")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ParameterError("render_mode", render_mode, "None or 'rgb_array'")
        if not (isinstance(trip_penalty, (int, float)) and math.isfinite(trip_penalty) and trip_penalty >= 0):
            raise ParameterError("trip_penalty", trip_penalty, "a finite number >= 0 [K^2]")
        template = template if template is not None else TrialConfig()
        if not isinstance(template, TrialConfig):
            raise ParameterError("template", template, "a lasertwin.apps.trial.TrialConfig")
        task = template.task if profile is None else replace(template.task, profile=profile)
        self.template = replace(template, bench=replace(template.bench, fidelity=fidelity), task=task)
        self.tissue = tissue
        self.action_mode = action
        self.image = bool(image)
        self.reward_on = reward_on
        self.trip_penalty = float(trip_penalty)
        self.render_mode = render_mode
        # The bench of the first trial, for the robot's reach and the focus map (the specimen
        # does not change either); later episodes reuse its robot.
        self.trial_config = self._trial_config(0, tissue or TISSUE_NAMES[0])
        from lasertwin.bench.fidelity import make_bench

        self._make_bench = make_bench
        self.bench = make_bench(self.trial_config.bench)
        self.focus = self.bench.focus
        lo, hi = self.focus.range_m
        self._d_range = (lo, hi)
        self._i_range = (self.focus.limits.low_w_per_m2, self.focus.limits.high_w_per_m2)
        self.action_space = _box(lo, hi) if action == "d_f_m" else _box(-1.0, 1.0)
        obs = {
            "t_peak_c": _box(-273.15, 2000.0),
            "laplacian_k_per_m2": _box(-_BIG, _BIG),
            "reference_c": _box(-273.15, 2000.0),
            "reference_slope_k_per_s": _box(-_BIG, _BIG),
            "reference_now_c": _box(-273.15, 2000.0),
            "exposure_time_s": _box(0.0, _BIG),
            "frame_age_s": _box(0.0, _BIG),
            "d_f_m": _box(0.0, 10.0),
            "fresh": _box(0.0, 1.0),
            "laser_on": _box(0.0, 1.0),
        }
        if self.image:
            n = self.template.bench.camera.roi_size_px
            obs["image"] = spaces.Box(-273.15, 2000.0, shape=(n, n), dtype=np.float32)
        self.observation_space = spaces.Dict(obs)
        self._bounds = {k: (float(sp.low[0]), float(sp.high[0])) for k, sp in obs.items() if k != "image"}
        self._view = EpisodeView(render_mode, record)
        self._ready = False

    # -- trial ---------------------------------------------------------------------------------
    def _trial_config(self, study_seed: int, tissue: str) -> TrialConfig:
        return plan_specimens((tissue,), 1, study_seed, self.template)[0].config

    @property
    def frame_period_s(self) -> float:
        return self.bench.frame_period_s

    def d_f_for_action(self, action: Any) -> tuple[float, bool]:
        """(d_f command [m], clipped) for an action; ParameterError on NaN or inf."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (1,):
            raise ParameterError("action", action, "an array of shape (1,)")
        x = float(a[0])
        if not math.isfinite(x):
            raise ParameterError("action", x, f"a finite number in [{self.action_space.low[0]:g}, {self.action_space.high[0]:g}]")
        lo_a, hi_a = float(self.action_space.low[0]), float(self.action_space.high[0])
        clipped = not lo_a <= x <= hi_a
        x = min(max(x, lo_a), hi_a)
        if self.action_mode == "d_f_m":
            return x, clipped
        u = 0.5 * (x + 1.0)
        if self.action_mode == "d_f":
            lo, hi = self._d_range
            return min(max(lo + u * (hi - lo), lo), hi), clipped
        i_lo, i_hi = self._i_range
        return self.focus.distance_m(i_lo * (i_hi / i_lo) ** u)[0], clipped

    def action_for_d_f(self, d_f_m: float) -> np.ndarray:
        """The action that asks for ``d_f_m`` (the inverse of the action map, to rounding)."""
        lo, hi = self._d_range
        d = min(max(float(d_f_m), lo), hi)
        if self.action_mode == "d_f_m":
            return np.array([d])
        if self.action_mode == "d_f":
            return np.array([2.0 * (d - lo) / (hi - lo) - 1.0])
        i = self.focus.beam.peak_intensity_w_per_m2(d)
        i_lo, i_hi = self._i_range
        return np.array([min(max(2.0 * math.log(i / i_lo) / math.log(i_hi / i_lo) - 1.0, -1.0), 1.0)])

    # -- gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"preposition", "d_f_m"})
        if unknown:
            raise ParameterError(f"options.{unknown[0]}", options[unknown[0]], "preposition or d_f_m")
        lo, hi = self._d_range
        d0 = options.get("d_f_m")
        if "d_f_m" in options and (isinstance(d0, bool) or not isinstance(d0, (int, float, np.floating))
                                   or not math.isfinite(d0)):
            raise ParameterError("options.d_f_m", d0, f"a finite distance [m] (clipped to [{lo:g}, {hi:g}])")
        pre = options.get("preposition")
        if pre is not None:
            check_controller(pre, Controller, "options.preposition")
        self._ready = False
        study_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31 - 1))
        tissue = self.tissue if self.tissue is not None else TISSUE_NAMES[int(self.np_random.integers(len(TISSUE_NAMES)))]
        cfg = self._trial_config(study_seed, tissue)
        self.trial_config = cfg
        robot = getattr(self.bench, "robot", None)
        self.bench = self._make_bench(cfg.bench, robot)
        self.task = cfg.make_task()
        bench, task = self.bench, self.task
        self.initial_c = task.initial_c
        self.profile = cfg.task.profile
        if "d_f_m" in options:
            first = Command(min(max(float(d0), lo), hi))
        else:
            controller = copy.deepcopy(pre) if pre is not None else AdaptiveController(cfg.controller.adaptive)
            first = task.start(bench, controller)
        self.first_d_f_m = first.d_f_m
        self._k = 0
        self._n = int(round(task.duration_s / bench.frame_period_s))
        self._reading = (0.0, self.initial_c, 0.0, self.profile.reference_c(0.0, self.initial_c))
        self._image = None
        self._error_k = 0.0
        obs = bench.reset(first)
        self._obs = obs
        self._ready = True
        self.episode = {"tissue": tissue, "study_seed": study_seed, "trial_seed": cfg.bench.seed,
                        "specimen": cfg.bench.specimen, "config": cfg}
        out = self._observation(obs)
        self._view.start(self, cfg)
        return out, {"tissue": tissue, "study_seed": study_seed, "specimen": cfg.bench.specimen.name,
                     "initial_c": self.initial_c, "d_f_first_m": first.d_f_m, "time_s": obs.time_s}

    def _observation(self, obs: Any) -> dict[str, np.ndarray]:
        """Measure a fresh frame as the spot task does and build the observation dict."""
        bench = self.bench
        t_meas = lap = r_frame = math.nan
        if obs.fresh and math.isfinite(obs.peak_c):
            frame = obs.frame
            t_exp = frame.exposure_time_s
            lap = surface_laplacian(frame, bench.aim_xy_m, bench.camera)
            r_frame = self.profile.reference_c(t_exp, self.initial_c)
            t_meas = obs.peak_c
            self._reading = (t_exp, t_meas, lap, r_frame)
            self._error_k = t_meas - r_frame
            if self.image:
                self._image = np.asarray(frame.image_c, dtype=np.float32)
        self._measured = (t_meas, lap, r_frame)
        t_exp, t_peak, f, r = self._reading
        prof = self.profile
        slope = 0.0 if prof.ramp_s == 0.0 or t_exp >= prof.ramp_s else (prof.target_c - self.initial_c) / prof.ramp_s
        out = {
            "t_peak_c": t_peak, "laplacian_k_per_m2": f, "reference_c": r, "reference_slope_k_per_s": slope,
            "reference_now_c": prof.reference_c(obs.time_s, self.initial_c), "exposure_time_s": t_exp,
            "frame_age_s": obs.time_s - t_exp, "d_f_m": obs.d_f_m, "fresh": float(obs.fresh),
            "laser_on": float(obs.laser_on),
        }
        bounds = self._bounds
        result = {}
        for key, value in out.items():
            lo, hi = bounds[key]
            result[key] = np.array([value if lo <= value <= hi else min(max(value, lo), hi)])
        if self.image:
            n = self.template.bench.camera.roi_size_px
            img = self._image if self._image is not None and self._image.shape == (n, n) else np.full((n, n), t_peak, np.float32)
            result["image"] = np.clip(img, -273.15, 2000.0).astype(np.float32)
        return result

    def step(self, action: Any):
        if not self._ready:
            raise ParameterError("env", "not reset (or episode over)", "reset() before step()")
        d_cmd, clipped = self.d_f_for_action(action)
        bench = self.bench
        t_meas, lap, r_frame = self._measured
        was_on = bench.laser_on
        obs_prev = self._obs
        obs = bench.step(Command(d_cmd))
        truth = bench.last_truth
        self._k += 1
        limit = bench.config.validity_limit_c
        runaway = past_validity(truth.t_true_c, truth.surface_max_c, limit)
        tripped = was_on and not obs.laser_on
        info = {
            "time_s": truth.time_s, "t_true_c": truth.t_true_c, "surface_max_c": truth.surface_max_c,
            "reference_c": self.profile.reference_c(truth.time_s, self.initial_c),
            "t_measured_c": _opt(t_meas), "reference_measured_c": _opt(r_frame), "laplacian_k_per_m2": _opt(lap),
            "frame_age_s": obs_prev.time_s - obs_prev.frame.exposure_time_s if obs_prev.fresh else None,
            "d_f_command_m": truth.d_f_command_m, "d_f_actual_m": truth.d_f_actual_m,
            "i_delivered_w_per_m2": truth.delivered_peak_w_per_m2, "spot_radius_m": truth.spot_radius_m,
            "laser_on": truth.laser_on, "action_clipped": clipped, "tripped": tripped, "runaway": runaway,
        }
        self._obs = obs
        out = self._observation(obs)
        if self.reward_on == "measured":
            reward = -self._error_k**2
        else:
            reward = -(truth.t_true_c - info["reference_c"]) ** 2 if math.isfinite(truth.t_true_c) else -self.trip_penalty
        reward, terminated, truncated = end_of_step(bench, info, reward, tripped=tripped, runaway=runaway,
                                                    frames_left=self._n - self._k + 1,
                                                    trip_penalty=self.trip_penalty, at_end=self._k >= self._n)
        if terminated or truncated:
            self._ready = False
        self._view.step(self, info, terminated or truncated)
        return out, float(reward), bool(terminated), bool(truncated), info

    def render(self):
        return self._view.render(self)

    def close(self) -> None:
        self._view.close()


class ControllerPolicy:
    """A :class:`lasertwin.tasks.spot.Controller` as a policy over :class:`SpotHeatingEnv`: on a
    fresh frame with the laser on it updates the controller on the observation's reading and asks
    for the d_f its I_peak needs (Eq. 2, the bench's focus map); otherwise it holds the command.
    With ``action="d_f_m"`` this is the study's trial, bit for bit.

    Use: ``obs, info = env.reset(seed=s, options=policy.reset_options())``, then
    ``env.step(policy(obs))`` until the episode ends.
    """

    def __init__(self, controller: Any, env: SpotHeatingEnv) -> None:
        self.controller = check_controller(controller, Controller)
        self.env = env.unwrapped

    def reset_options(self) -> dict[str, Any]:
        """Reset options that pre-position the fibre as this controller would (and reset it)."""
        self.controller.reset()
        self._d_cmd: float | None = None
        return {"preposition": self.controller}

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        env = self.env
        if self._d_cmd is None:
            self._d_cmd = env.first_d_f_m
        if obs["fresh"][0] == 1.0 and obs["laser_on"][0] == 1.0:
            m = ControllerInput(float(obs["exposure_time_s"][0]), float(obs["t_peak_c"][0]),
                                float(obs["laplacian_k_per_m2"][0]), float(obs["reference_c"][0]))
            request = self.controller.update(m, env.focus.limits)
            self._d_cmd, _ = env.focus.distance_m(request)
        return env.action_for_d_f(self._d_cmd)
