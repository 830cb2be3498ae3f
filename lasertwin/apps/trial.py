"""One trial of the study: the spot task on a bench, under a controller.

:class:`TrialConfig` is everything one trial needs, frozen, so that a result can carry the config
that made it and a trial can be rerun from its metadata.  It is three parts, one per layer:

* ``bench``: the physics (:class:`lasertwin.bench.config.BenchConfig`: specimen, beam, laser,
  camera, arm, grid, interlock, faults, noise seed, and ``fidelity``, which picks the backend);
* ``task``: the goal (:class:`SpotTaskConfig`: the reference profile r(t));
* ``controller``: the law (:class:`lasertwin.control.config.ControllerConfig`: spec, parameters,
  plug-in hash and the built-ins' settings).

:func:`run_trial` builds the bench (:func:`lasertwin.bench.fidelity.make_bench`), the spot task
(:mod:`lasertwin.tasks.spot`) and the controller, and runs them with the one loop of
:mod:`lasertwin.loop.runner`.

Old paths: the config's fields once sat side by side (``beam``, ``profile``, ``adaptive``,
``seed``, ...).  :data:`LEGACY_PATHS` maps each old name to its path today, and
:mod:`lasertwin.common.serial` applies it, so the old dotted paths of sweeps, unknowns,
calibration and sensitivity files (``beam.power_w``, ``adaptive.gains``, ``controller``) and the
metadata of trials saved in the old layout keep working.  Either spelling names the same field;
what the package writes (metadata, recordings, summaries) is today's layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

from lasertwin.bench.config import FIDELITIES, VALIDITY_LIMIT_C, BenchConfig
from lasertwin.bench.fidelity import make_bench
from lasertwin.bench.full import Snapshot
from lasertwin.control.builtin import Controller
from lasertwin.control.config import ControllerConfig
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics.focus import FocusMap
from lasertwin.physics.robot import PandaTwin
from lasertwin.loop.runner import run
from lasertwin.tasks.spot import Profile, SpotTask, check_reachable, spot_metrics

__all__ = [
    "CONTROLLERS",
    "FIDELITIES",
    "LEGACY_PATHS",
    "Profile",
    "SpotTaskConfig",
    "TrialConfig",
    "TrialResult",
    "Snapshot",
    "FocusMap",
    "Trial",
    "run_trial",
    "trial_metrics",
    "warm_up",
    "RUNAWAY_C",
    "TRIAL_TIMEOUT_S",
]

CONTROLLERS = ("adaptive", "pi", "fixed")
#: A trial whose true surface temperature passes this [degC] is ended as "runaway": beyond it the
#: model (no boiling, ablation or charring) no longer describes tissue.
RUNAWAY_C = VALIDITY_LIMIT_C
#: Default wall-clock limit of one trial [s], the watchdog of the study and the sweep
#: (``--trial-timeout``): a 90 s trial takes well under a minute at the full level on one core,
#: so an hour is only ever reached by a trial that is stuck (a controller that never returns).
TRIAL_TIMEOUT_S = 3600.0
#: The spot task's metrics (see :func:`lasertwin.tasks.spot.spot_metrics`).
trial_metrics = spot_metrics

#: The fields of the old, flat TrialConfig -> their dotted paths today (module docstring).
LEGACY_PATHS: Mapping[str, str] = MappingProxyType({
    "specimen": "bench.specimen",
    "beam": "bench.beam",
    "camera": "bench.camera",
    "robot": "bench.robot",
    "grid": "bench.grid",
    "boundary": "bench.boundary",
    "faults": "bench.faults",
    "safety": "bench.safety",
    "seed": "bench.seed",
    "fidelity": "bench.fidelity",
    "profile": "task.profile",
    "controller": "controller.spec",
    "controller_params": "controller.params",
    "controller_sha256": "controller.sha256",
    "adaptive": "controller.adaptive",
    "pi": "controller.pi",
    "fixed_intensity_w_per_m2": "controller.fixed_intensity_w_per_m2",
})


@dataclass(frozen=True)
class SpotTaskConfig:
    """The spot task's settings (:class:`lasertwin.tasks.spot.SpotTask`).

    Attributes:
        profile: r(t), the reference the spot's temperature follows (it starts at the
            specimen's initial temperature; the time-over-limit metric uses the interlock's
            limit, ``bench.safety.max_temperature_c``).
    """

    profile: Profile = Profile()

    def __post_init__(self) -> None:
        if not isinstance(self.profile, Profile):
            raise ParameterError("profile", self.profile, "a lasertwin.tasks.spot.Profile")


@dataclass(frozen=True)
class TrialConfig:
    """Everything one trial needs; frozen, so that a result can carry the config that made it.

    Attributes:
        bench: the physics, with the camera's noise seed and the fidelity level
            (lasertwin.bench.config.BenchConfig).
        task: the spot task's settings (:class:`SpotTaskConfig`).
        controller: the controller (lasertwin.control.config.ControllerConfig); a spec string
            or a controller class is taken as ``ControllerConfig(spec)``.
    """

    __legacy_paths__ = LEGACY_PATHS

    bench: BenchConfig = BenchConfig()
    task: SpotTaskConfig = SpotTaskConfig()
    controller: ControllerConfig = ControllerConfig()

    def __post_init__(self) -> None:
        if isinstance(self.controller, str) or isinstance(self.controller, type):
            object.__setattr__(self, "controller", ControllerConfig(self.controller))
        if not isinstance(self.bench, BenchConfig):
            raise ParameterError("bench", self.bench, "a lasertwin.bench.config.BenchConfig")
        if not isinstance(self.task, SpotTaskConfig):
            raise ParameterError("task", self.task, "a lasertwin.apps.trial.SpotTaskConfig")
        if not isinstance(self.controller, ControllerConfig):
            raise ParameterError("controller", self.controller,
                                 "a lasertwin.control.config.ControllerConfig, a spec string or a controller class")
        check_reachable(self.task.profile, self.bench.specimen.initial_temperature_c)

    def make_task(self) -> SpotTask:
        """The spot task of this trial."""
        b = self.bench
        return SpotTask(self.task.profile, b.specimen.initial_temperature_c, b.safety.max_temperature_c)

    def make_controller(self) -> Controller:
        """A new controller (:meth:`lasertwin.control.config.ControllerConfig.build`)."""
        return self.controller.build()


@dataclass
class TrialResult:
    """Time series (one row per tick), snapshots and summary figures of one trial.

    ``series`` columns (all SI): time_s, reference_c (r at the tick), reference_measured_c (r at
    the exposure time of the frame used, NaN where no frame arrived), t_measured_c, t_true_c,
    laplacian_k_per_m2, i_request_w_per_m2, i_delivered_w_per_m2 (peak irradiance into the
    tissue), d_f_command_m, d_f_actual_m, spot_radius_m, frame_age_s, saturation (-1, 0, +1),
    a_T, a_f, a_r (adaptive only; the paper's units), q1..q7 [rad].
    """

    config: TrialConfig
    series: dict[str, np.ndarray]
    metrics: dict[str, float]
    wall_time_s: float
    status: str  # "ok", "interlock" (the laser gated off), "runaway" (past validity), "failed" or "timeout"
    timings_s: dict[str, float]
    snapshots: list[Snapshot] = field(default_factory=list)
    interlock: dict[str, Any] | None = None  # time_s, reason, value of the trip, if it tripped
    energy: Any = None  # the solver's energy ledger at the end (lasertwin.physics.bioheat.EnergyLedger)
    failure: dict[str, Any] | None = None  # why a "failed" or "timeout" trial ended (reason, tick, time_s, detail)



class Trial:
    """One closed-loop trial of the spot task: its bench, task and controller, built once.

    Attributes: ``bench`` (:class:`lasertwin.bench.full.Bench` or the fast one), ``task``,
    ``controller``; after :meth:`run`, ``bench.solver`` etc. hold the end state.
    """

    def __init__(self, config: TrialConfig, robot: PandaTwin | None = None, controller: Controller | None = None) -> None:
        if not isinstance(config, TrialConfig):
            raise ParameterError("config", config, "a lasertwin.apps.trial.TrialConfig")
        self.config = config
        self.bench = make_bench(config.bench, robot)
        self.task = config.make_task()
        self.controller = controller if controller is not None else config.make_controller()

    @property
    def solver(self) -> Any:
        """The bench's solver (after :meth:`run`: its end state and energy ledger)."""
        return self.bench.solver

    @property
    def robot(self) -> Any:
        return self.bench.robot

    @property
    def camera(self) -> Any:
        return self.bench.camera

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        snapshot_period_s: float | None = None,
        on_snapshot: Callable[[Snapshot], Any] | None = None,
        keep_snapshots: bool = True,
        snapshot_frames: bool = True,
        on_series: Callable[[dict[str, np.ndarray], int], Any] | None = None,
        compiled: bool | None = None,
        wall_limit_s: float | None = None,
    ) -> TrialResult:
        """Run to the end of the profile (keywords: see :func:`lasertwin.loop.runner.run`)."""
        out = run(self.bench, self.task, self.controller, progress=progress, snapshot_period_s=snapshot_period_s,
                  on_snapshot=on_snapshot, keep_snapshots=keep_snapshots, snapshot_frames=snapshot_frames,
                  on_series=on_series, compiled=compiled, wall_limit_s=wall_limit_s)
        return TrialResult(self.config, out.series, out.metrics, out.wall_time_s, out.status, out.timings_s,
                           out.snapshots, out.interlock, out.energy, out.failure)


def warm_up(fidelity: str) -> None:
    """Build once in this process what the first trial of ``fidelity`` builds once per process:
    at the fast level, the compiled loop (from numba's cache, or compiled into it), the camera's
    radiometric tables and its ray mapping.  Call it before forking workers, which then share
    them instead of each loading them (the first fast trial of a process costs about a second
    more than the next).  The full level has nothing worth it: no-op."""
    if fidelity == "fast":
        Trial(TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(Profile(ramp_s=0.0, hold_s=0.02)))).run()


def run_trial(
    config: TrialConfig, robot: PandaTwin | None = None, snapshot_period_s: float | None = None, **run_kwargs: Any
) -> TrialResult:
    """Build and run one trial (keywords: see :meth:`Trial.run`)."""
    return Trial(config, robot).run(snapshot_period_s=snapshot_period_s, **run_kwargs)
