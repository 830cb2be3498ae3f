"""ABC-SMC run until it has converged, by a stated criterion, rather than for a fixed number of
generations.

ABC-SMC lowers its acceptance threshold epsilon from generation to generation.  Early on each
generation cuts epsilon sharply and moves the population; once the model's own scatter (five
specimens, camera noise, the random disturbances) is as large as what is left of the distance,
epsilon stalls, the acceptance rate falls and more generations cost many more trials for little.
:func:`run_until_converged` runs one generation at a time (each resumable from the sqlite
history, as :func:`lasertwin.apps.calibrate.smc.run_abc`) and stops when :class:`Convergence`
says so:

* at least ``min_trials`` model trials (trial simulations, not particles) have been spent, and
* the population has stopped moving: every unknown's weighted posterior median moved by less
  than ``median_shift`` times its 90 % credible width since the generation before, and that
  width changed by less than ``width_change`` of itself, and
* the population is not degenerate: its effective sample size (1 / sum of the squared normalised
  importance weights) is at least ``min_ess`` of the particles, so the medians and widths above
  are read off many particles, not two or three, and
* more generations would buy little: epsilon has stalled (the last one above ``eps_ratio`` times
  the one before) or the acceptance rate has fallen below ``min_acceptance`` (ABC keeps lowering
  epsilon by accepting the lucky draws of a noisy model, at an ever falling rate, without
  learning more about the parameters);

or at ``max_generations`` (then ``converged`` is False and the reason says which test failed).

pyabc runs on every unknown scaled to [0, 1] (:class:`Scaled`): its transition kernel is a
multivariate normal fitted to the population, and scipy treats a covariance whose eigenvalues span
more than ~1e10 as singular (a density of 0 off its subspace), which unknowns in their own units
(a waist of 1e-4 m beside an acceleration of 1 m/s^2) easily reach.  Posteriors and generations
are given back in the unknowns' own coordinates.  The kernel also has a floor on its spread
(:data:`KERNEL_FLOOR`, 2 % of each prior's width): with more unknowns than effective particles the
population's weighted covariance is singular, and pyabc's importance weights would be NaN.

The distance is the plain Euclidean one on the statistics (an adaptive distance rescales them each
generation, and its epsilons could not be compared from one generation to the next); the summary
target's statistics (a tissue's RMSE mean and SD) share one unit, K.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping

import numpy as np

from lasertwin.common import validate as check
from .smc import Posterior, run_abc

#: The transition kernel's least spread in every direction, as a share of each prior's width (the
#: unit cube's): 2 % keeps it a density over the whole prior when the population's weighted
#: covariance is singular (more unknowns than effective particles), and is far below the
#: posteriors' own widths.
KERNEL_FLOOR = 0.02

__all__ = ["KERNEL_FLOOR", "Convergence", "Generation", "Scaled", "convergence_test", "read_generations", "run_until_converged"]


@dataclass(frozen=True)
class Convergence:
    """When a run counts as converged (module docstring)."""

    min_trials: int = 2000
    eps_ratio: float = 0.9
    median_shift: float = 0.1
    width_change: float = 0.2
    min_acceptance: float = 0.05
    max_generations: int = 20
    min_ess: float = 0.25

    def __post_init__(self) -> None:
        check.integer("min_trials", self.min_trials, 1)
        check.in_range("eps_ratio", self.eps_ratio, 0.0, 1.0, lo_open=True, hi_open=True)
        check.in_range("median_shift", self.median_shift, 0.0, 1.0, lo_open=True)
        check.in_range("width_change", self.width_change, 0.0, 1.0, lo_open=True)
        check.in_range("min_acceptance", self.min_acceptance, 0.0, 1.0)
        check.integer("max_generations", self.max_generations, 2)
        check.in_range("min_ess", self.min_ess, 0.0, 1.0)


@dataclass(frozen=True)
class Generation:
    """One finished generation: its epsilon, the model runs and trials spent so far, the share of
    this generation's runs that were accepted, each unknown's weighted median and 90 % credible
    interval (prior coordinates), the number of particles and their effective sample size."""

    index: int
    epsilon: float
    simulations: int
    trials: int
    acceptance_rate: float
    median: tuple[float, ...]
    q05: tuple[float, ...]
    q95: tuple[float, ...]
    particles: int = 0
    ess: float = float("nan")

    def as_dict(self, names: tuple[str, ...]) -> dict[str, Any]:
        out: dict[str, Any] = {"generation": self.index, "epsilon": self.epsilon, "simulations": self.simulations,
                               "trials": self.trials, "acceptance_rate": self.acceptance_rate,
                               "particles": self.particles, "ess": self.ess}
        for j, n in enumerate(names):
            out[f"{n}_median"], out[f"{n}_q05"], out[f"{n}_q95"] = self.median[j], self.q05[j], self.q95[j]
        return out


def convergence_test(history: list[Generation], conv: Convergence) -> tuple[bool, str]:
    """(converged, why) after the generations of ``history`` (oldest first)."""
    if not history:
        return False, "no generation yet"
    last = history[-1]
    if last.trials < conv.min_trials:
        return False, f"{last.trials} model trials, fewer than {conv.min_trials}"
    if len(history) < 2:
        return False, "one generation: nothing to compare"
    if last.particles and not last.ess >= conv.min_ess * last.particles:
        return False, (f"weights degenerate (effective sample size {last.ess:.1f} of {last.particles} particles, "
                       f"below {conv.min_ess:g} of them)")
    prev = history[-2]
    width = np.maximum(np.subtract(last.q95, last.q05), 1e-300)
    prev_width = np.maximum(np.subtract(prev.q95, prev.q05), 1e-300)
    shift = np.abs(np.subtract(last.median, prev.median)) / width
    if np.any(shift >= conv.median_shift):
        j = int(np.argmax(shift))
        return False, f"posterior still moving (median of unknown {j} moved {shift[j]:.2f} of its 90 % width)"
    change = np.abs(width / prev_width - 1.0)
    if np.any(change >= conv.width_change):
        j = int(np.argmax(change))
        return False, f"posterior still narrowing (90 % width of unknown {j} changed {100 * change[j]:.0f} %)"
    ratio = last.epsilon / prev.epsilon if prev.epsilon > 0 else 1.0
    stalled = ratio > conv.eps_ratio
    starved = last.acceptance_rate < conv.min_acceptance
    if not (stalled or starved):
        return False, (f"epsilon still falling ({prev.epsilon:.4g} -> {last.epsilon:.4g}, ratio {ratio:.3f}) at acceptance "
                       f"{100 * last.acceptance_rate:.0f} %")
    return True, (f"posterior stable (medians moved < {conv.median_shift:g} of their 90 % widths, widths changed "
                  f"< {100 * conv.width_change:.0f} %) and " + (f"epsilon stalled (ratio {ratio:.3f})" if stalled else
                  f"acceptance {100 * last.acceptance_rate:.1f} % < {100 * conv.min_acceptance:.0f} %")
                  + f", after {last.trials} model trials")


class Scaled:
    """``model`` on the unit cube: parameter u in [0, 1] is ``low + u (high - low)`` of its bounds."""

    def __init__(self, model: Callable[[dict[str, float]], dict[str, float]], bounds: Mapping[str, tuple[float, float]]) -> None:
        self.model, self.bounds = model, dict(bounds)

    def to_model(self, params: Mapping[str, float]) -> dict[str, float]:
        return {k: lo + float(params[k]) * (hi - lo) for k, (lo, hi) in self.bounds.items()}

    def __call__(self, params: Mapping[str, float]) -> dict[str, float]:
        return self.model(self.to_model(params))

    def unscale(self, x: np.ndarray) -> np.ndarray:
        """(n, D) or (D,) unit coordinates -> the bounds' coordinates."""
        lo = np.array([b[0] for b in self.bounds.values()])
        hi = np.array([b[1] for b in self.bounds.values()])
        return lo + np.asarray(x, dtype=float) * (hi - lo)


def read_generations(db_path: str | os.PathLike, names: tuple[str, ...], trials_per_run: int,
                     scaled: Scaled | None = None) -> list[Generation]:
    """The finished generations of the pyabc history at ``db_path`` (oldest first; [] if none),
    in the bounds' coordinates when the run was ``scaled``."""
    import pyabc

    from .smc import weighted_quantile

    if not os.path.exists(db_path):
        return []
    h = pyabc.History(f"sqlite:///{os.path.abspath(db_path)}")
    pops = h.get_all_populations()
    pops = pops[pops["t"] >= 0].sort_values("t")
    out: list[Generation] = []
    spent = 0
    for _, row in pops.iterrows():
        t = int(row["t"])
        frame, w = h.get_distribution(m=0, t=t)
        x = frame[list(names)].to_numpy(dtype=float)
        if scaled is not None:
            x = scaled.unscale(x)
        w = np.asarray(w, dtype=float) / np.sum(w)
        sims = int(row["samples"])
        spent += sims
        q = [[weighted_quantile(x[:, j], w, p) for j in range(len(names))] for p in (0.5, 0.05, 0.95)]
        out.append(Generation(t, float(row["epsilon"]), spent, spent * trials_per_run,
                              float(int(row["particles"]) / sims) if sims > 0 else float("nan"),
                              tuple(q[0]), tuple(q[1]), tuple(q[2]), int(len(w)), float(1.0 / np.sum(w ** 2))))
    return out


def run_until_converged(model: Callable[[dict[str, float]], dict[str, float]], bounds: Mapping[str, tuple[float, float]],
                        observed: Mapping[str, float], db_path: str | os.PathLike, population: int, trials_per_run: int,
                        conv: Convergence = Convergence(), seed: int = 0, workers: int = 1, progress: bool = True,
                        label: str = "abc", on_generation: Callable[[Generation], Any] | None = None
                        ) -> tuple[Posterior, list[Generation], bool, str]:
    """ABC-SMC of ``model`` against ``observed``, a generation at a time, until ``conv`` says it
    has converged (module docstring).  ``trials_per_run`` is the number of trial simulations in
    one model run (five specimens of one tissue: 5).  Returns (posterior, the generations, whether
    it converged, why it stopped).  An interrupted run resumes from ``db_path``: the generations
    it finished count, and the test is applied to them first."""
    trials_per_run = check.integer("trials_per_run", trials_per_run, 1)
    names = tuple(bounds)
    scaled = Scaled(model, bounds)
    unit = {n: (0.0, 1.0) for n in names}
    history = read_generations(db_path, names, trials_per_run, scaled)
    post: Posterior | None = None

    def step(generations: int) -> Posterior:
        return run_abc(scaled, unit, observed, db_path, population=population, generations=generations, seed=seed,
                       workers=workers, adaptive_distance=False, progress=progress, label=label,
                       kernel_floor=KERNEL_FLOOR)

    while True:
        done, why = convergence_test(history, conv)
        if done or len(history) >= conv.max_generations:
            break
        post = step(len(history) + 1)
        new = read_generations(db_path, names, trials_per_run, scaled)
        if len(new) <= len(history):  # pyabc could not finish a generation
            why = "pyabc finished no further generation"
            break
        history = new
        if on_generation is not None:
            on_generation(history[-1])
    if post is None:
        post = step(max(1, len(history)))
    post = replace(post, samples=scaled.unscale(post.samples))
    converged, why = convergence_test(history, conv)
    if not converged:
        why = f"stopped at {len(history)} generations without converging: {why}"
    return post, history, converged, why
