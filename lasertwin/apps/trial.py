"""One trial of the study: the spot task on a bench, under a controller.

:class:`TrialConfig` is everything one trial needs (physics and goal), frozen, so that a result
can carry the config that made it and a trial can be rerun from its metadata.  :func:`run_trial`
builds the bench (:mod:`lasertwin.bench.full`), the spot task (:mod:`lasertwin.tasks.spot`) and the
controller, and runs them with the one loop of :mod:`lasertwin.loop.runner`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from lasertwin.common import validate as check
from lasertwin.control import plugins
from lasertwin.bench.full import FIDELITIES, VALIDITY_LIMIT_C, BenchConfig, Snapshot
from lasertwin.bench.fidelity import make_bench
from lasertwin.physics.bioheat import Boundary, Grid
from lasertwin.physics.camera import CameraConfig
from lasertwin.control.builtin import AdaptiveConfig, Controller, PIConfig
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.optics.focus import FocusMap
from lasertwin.physics.optics import GaussianBeam
from lasertwin.physics.robot import PandaTwin, RobotConfig
from lasertwin.loop.runner import run
from lasertwin.physics.safety import SafetyConfig
from lasertwin.tasks.spot import Profile, SpotTask, spot_metrics
from lasertwin.physics.tissue import Tissue, get_tissue

__all__ = [
    "CONTROLLERS",
    "Profile",
    "TrialConfig",
    "TrialResult",
    "Snapshot",
    "FocusMap",
    "Trial",
    "run_trial",
    "trial_metrics",
    "warm_up",
    "RUNAWAY_C",
]

CONTROLLERS = ("adaptive", "pi", "fixed")
#: A trial whose true surface temperature passes this [degC] is ended as "runaway": beyond it the
#: model (no boiling, ablation or charring) no longer describes tissue.
RUNAWAY_C = VALIDITY_LIMIT_C
#: The spot task's metrics (see :func:`lasertwin.tasks.spot.spot_metrics`).
trial_metrics = spot_metrics


@dataclass(frozen=True)
class TrialConfig:
    """Everything one trial needs; frozen, so that a result can carry the config that made it.

    Attributes:
        specimen: the tissue block's properties (one draw of :func:`lasertwin.physics.tissue.sample_specimen`).
        controller: "adaptive", "pi", "fixed", or a plug-in "path/to/file.py:Class" or
            "package.module:Class" (lasertwin.control.plugins; a class given here becomes its spec).
        controller_params: the controller's parameters, sorted (key, value) pairs (built-ins:
            overrides of their config's fields; plug-ins: keywords of the class).
        controller_sha256: the plug-in's source-file SHA-256 when it was resolved (the study
            fills it in); a trial refuses to run a file whose hash differs.
        faults: faults injected into this trial (lasertwin.physics.faults; default none).
        safety: the interlock's limits (lasertwin.physics.safety; default on at 60 degC).
        seed: seeds the camera's noise, bias and drops, and the faults' own stream.
        fidelity: "full" (MuJoCo arm, 3-D solver) or "fast" (the reduced twin of
            :mod:`lasertwin.bench.fast.bench`, for the normal beam on the axis).
        fixed_intensity_w_per_m2: the open-loop request of the "fixed" controller, in [W/m^2]:
            12.1 kW/m^2 (d_f ~ 0.33 m) ends a nominal-gelatin trial at the 50 degC target
            (experiments/tune_controllers.py).
    """

    specimen: Tissue = field(default_factory=lambda: get_tissue("gelatin"))
    controller: str = "adaptive"
    controller_params: tuple[tuple[str, Any], ...] = ()
    controller_sha256: str | None = None
    profile: Profile = Profile()
    adaptive: AdaptiveConfig = AdaptiveConfig()
    pi: PIConfig = PIConfig()
    fixed_intensity_w_per_m2: float = 12.1e3
    beam: GaussianBeam = GaussianBeam()
    camera: CameraConfig = CameraConfig()
    robot: RobotConfig = RobotConfig()
    grid: Grid | None = None
    boundary: Boundary | None = None
    faults: FaultConfig = FaultConfig()
    safety: SafetyConfig = SafetyConfig()
    seed: int = 0
    fidelity: str = "full"

    def __post_init__(self) -> None:
        ctrl = plugins.ControllerSpec.of(self.controller, self.controller_params, self.controller_sha256)
        object.__setattr__(self, "controller", ctrl.spec)
        object.__setattr__(self, "controller_params", ctrl.params)
        if not isinstance(self.specimen, Tissue):
            raise ParameterError("specimen", self.specimen, "a lasertwin.physics.tissue.Tissue")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")
        check.positive("fixed_intensity_w_per_m2", self.fixed_intensity_w_per_m2, "W/m^2")
        check.choice("fidelity", self.fidelity, FIDELITIES)

    def bench_config(self) -> BenchConfig:
        """The physics of this trial, for :func:`lasertwin.bench.fidelity.make_bench`."""
        return BenchConfig(
            specimen=self.specimen, beam=self.beam, camera=self.camera, robot=self.robot, grid=self.grid,
            boundary=self.boundary, faults=self.faults, safety=self.safety, seed=self.seed, fidelity=self.fidelity,
        )

    def make_task(self) -> SpotTask:
        """The spot task of this trial."""
        return SpotTask(self.profile, self.specimen.initial_temperature_c, self.safety.max_temperature_c)

    def make_controller(self) -> Controller:
        """A new controller (lasertwin.control.plugins.build; ControllerLoadError if a plug-in cannot be
        loaded or its file changed since ``controller_sha256`` was recorded)."""
        return plugins.build(self.controller, self.controller_params, self.controller_sha256, adaptive=self.adaptive,
                             pi=self.pi, fixed_intensity_w_per_m2=self.fixed_intensity_w_per_m2)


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
    status: str  # "ok", "interlock" (the safety layer gated the laser off) or "runaway" (past validity)
    timings_s: dict[str, float]
    snapshots: list[Snapshot] = field(default_factory=list)
    interlock: dict[str, Any] | None = None  # time_s, reason, value of the trip, if it tripped
    energy: Any = None  # the solver's energy ledger at the end (lasertwin.physics.bioheat.EnergyLedger)



class Trial:
    """One closed-loop trial of the spot task: its bench, task and controller, built once.

    Attributes: ``bench`` (:class:`lasertwin.bench.full.Bench` or the fast one), ``task``,
    ``controller``; after :meth:`run`, ``bench.solver`` etc. hold the end state.
    """

    def __init__(self, config: TrialConfig, robot: PandaTwin | None = None, controller: Controller | None = None) -> None:
        if not isinstance(config, TrialConfig):
            raise ParameterError("config", config, "a lasertwin.apps.trial.TrialConfig")
        self.config = config
        self.bench = make_bench(config.bench_config(), robot)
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
    ) -> TrialResult:
        """Run to the end of the profile (keywords: see :func:`lasertwin.loop.runner.run`)."""
        out = run(self.bench, self.task, self.controller, progress=progress, snapshot_period_s=snapshot_period_s,
                  on_snapshot=on_snapshot, keep_snapshots=keep_snapshots, snapshot_frames=snapshot_frames,
                  on_series=on_series, compiled=compiled)
        return TrialResult(self.config, out.series, out.metrics, out.wall_time_s, out.status, out.timings_s,
                           out.snapshots, out.interlock, out.energy)


def warm_up(fidelity: str) -> None:
    """Build once in this process what the first trial of ``fidelity`` builds once per process:
    at the fast level, the compiled loop (from numba's cache, or compiled into it), the camera's
    radiometric tables and its ray mapping.  Call it before forking workers, which then share
    them instead of each loading them (the first fast trial of a process costs about a second
    more than the next).  The full level has nothing worth it: no-op."""
    if fidelity == "fast":
        Trial(TrialConfig(fidelity="fast", profile=Profile(ramp_s=0.0, hold_s=0.02))).run()


def run_trial(
    config: TrialConfig, robot: PandaTwin | None = None, snapshot_period_s: float | None = None, **run_kwargs: Any
) -> TrialResult:
    """Build and run one trial (keywords: see :meth:`Trial.run`)."""
    return Trial(config, robot).run(snapshot_period_s=snapshot_period_s, **run_kwargs)
