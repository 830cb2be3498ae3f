"""Planning: every trial of a sweep is a pure function of the sweep file and its name."""

from __future__ import annotations

import functools
import zlib
from dataclasses import dataclass
from typing import Any, Container, Iterator

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.serial import canonical_path, replace_path, strip_optional
from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import TISSUE_NAMES, Tissue, get_tissue, sample_specimen
from lasertwin.apps.trial import TrialConfig
from lasertwin.bench.config import BenchConfig
from .spec import SweepSpec, resolve_key

__all__ = [
    "FULL_CHECK_TRIALS", "SweepTrial", "plan_sweep", "iter_plan", "check_plan", "plan_trial", "find_trial",
    "trial_id_of",
]

# ----------------------------------------------------------------------------------------- plan
@dataclass(frozen=True)
class SweepTrial:
    """One planned trial: where it sits in the sweep, its swept values and its full config."""

    index: int
    tissue: str
    grid_index: int
    draw_index: int
    replicate: int
    values: tuple[tuple[str, Any], ...]
    config: TrialConfig

    @property
    def trial_id(self) -> str:
        return f"{self.tissue}/g{self.grid_index}/d{self.draw_index}/k{self.replicate}"

    @property
    def point_id(self) -> str:
        return f"{self.tissue}/g{self.grid_index}/d{self.draw_index}"


@functools.lru_cache(maxsize=1024)
def _path(key: str) -> tuple[str, ...]:
    """Today's path of a sweep key as written (an old one is rewritten; lasertwin.apps.sweep.spec)."""
    return tuple(canonical_path(TrialConfig, key).split("."))


def _apply(cfg: TrialConfig, section: str, key: str, value: Any) -> TrialConfig:
    try:
        return replace_path(cfg, _path(key), value)
    except ParameterError as err:
        raise ParameterError(f"[{section}] {key}", value, err.allowed, f"{err}") from None
    except (TypeError, ValueError) as err:
        raise ParameterError(f"[{section}] {key}", value, "a value its dataclass accepts", str(err)) from None


def _replicate_seeds(spec: SweepSpec, tissue: str, replicate: int) -> tuple[Tissue, int]:
    seq = np.random.SeedSequence(spec.seed, spawn_key=(0, TISSUE_NAMES.index(tissue), replicate))
    specimen_seq, camera_seq = seq.spawn(2)
    if spec.specimen == "sample":
        specimen = sample_specimen(tissue, np.random.default_rng(specimen_seq))
    else:
        specimen = get_tissue(tissue)
    return specimen, int(camera_seq.generate_state(1, dtype=np.uint32)[0])


def _draw(spec: SweepSpec, draw_index: int) -> list[tuple[str, Any]]:
    out = []
    for key, dist in spec.random:
        rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(1, draw_index, zlib.crc32(key.encode()))))
        integer = strip_optional(resolve_key(key, "random").hint)[0] is int
        out.append((key, dist.sample(rng, integer=integer)))
    return out


def _grid_values(spec: SweepSpec, grid_index: int) -> list[tuple[str, Any]]:
    idx = np.unravel_index(grid_index, spec.grid_shape) if spec.grid else ()
    return [(key, values[int(i)]) for (key, values), i in zip(spec.grid, idx)]


def _build(spec: SweepSpec, tissue: str, grid_index: int, draw_index: int, replicate: int, index: int,
           cache: dict | None = None) -> SweepTrial:
    specimen, camera_seed = _replicate_seeds(spec, tissue, replicate)
    cfg = TrialConfig(bench=BenchConfig(specimen=specimen, seed=camera_seed))
    for key, value in spec.base:
        cfg = _apply(cfg, "base", key, value)
    grid = _grid_values(spec, grid_index)
    drawn = cache[draw_index] if cache is not None and draw_index in cache else _draw(spec, draw_index)
    if cache is not None:
        cache[draw_index] = drawn
    for key, value in grid:
        cfg = _apply(cfg, "grid", key, value)
    for key, value in drawn:
        cfg = _apply(cfg, "random", key, value)
    return SweepTrial(index, tissue, grid_index, draw_index, replicate, tuple(grid + drawn), cfg)


#: Sweeps of at most this many trials have every config built before the first trial runs.
FULL_CHECK_TRIALS = 5_000
#: Draws cached while planning (a draw's values repeat at every grid point).
_DRAW_CACHE = 100_000


def _coordinates(spec: SweepSpec, index: int) -> tuple[str, int, int, int]:
    rest, k = divmod(index, spec.trials_per_point)
    rest, d = divmod(rest, max(spec.draws, 1))
    t, g = divmod(rest, spec.n_grid)
    return spec.tissues[t], g, d, k


def trial_id_of(spec: SweepSpec, index: int) -> str:
    """The name of trial ``index`` (plan order), computed without building its config."""
    tissue, g, d, k = _coordinates(spec, index)
    return f"{tissue}/g{g}/d{d}/k{k}"


def iter_plan(spec: SweepSpec, skip: Container[int] = ()) -> Iterator[SweepTrial]:
    """The trials of the sweep in plan order, each built (and so validated) only when reached;
    the indices in ``skip`` are passed over without building them."""
    cache: dict[int, list] | None = {} if max(spec.draws, 1) <= _DRAW_CACHE else None
    for index in range(spec.n_trials):
        if index in skip:
            continue
        tissue, g, d, k = _coordinates(spec, index)
        yield _build(spec, tissue, g, d, k, index, cache)


def plan_sweep(spec: SweepSpec) -> list[SweepTrial]:
    """Every trial of the sweep, in plan order (tissue, grid point, draw, replicate), each config
    built and so validated: ParameterError naming the key before anything runs.  Holds every
    config in memory: for a large sweep use :func:`iter_plan` and :func:`check_plan`."""
    return list(iter_plan(spec))


#: Replicates built by the check of a large sweep (specimens are drawn inside valid ranges).
_CHECK_REPLICATES = 100


def check_plan(spec: SweepSpec, full: int = FULL_CHECK_TRIALS) -> int:
    """Validate the sweep by building trial configs; ParameterError naming the key on a bad one.
    Returns the number of configs built or values checked.

    A sweep of at most ``full`` trials has every config built.  A larger one is checked at a
    cost that does not grow with the product of its lists: the first trial of every tissue and
    the first :data:`_CHECK_REPLICATES` replicates are built, and every value of every grid key,
    both ends of every uniform or loguniform range and every choice is applied alone to the
    first trial's config (so each dataclass validates it).  A combination of values that is
    invalid only together stops the run when its trial is reached, naming the key; the rows
    finished by then are kept."""
    if spec.n_trials <= full:
        return sum(1 for _ in iter_plan(spec))
    draws = max(spec.draws, 1)
    checked = 0
    first = None
    for t, tissue in enumerate(spec.tissues):
        trial = _build(spec, tissue, 0, 0, 0, t * spec.n_grid * draws * spec.trials_per_point)
        first = first or trial
        checked += 1
    assert first is not None
    for k in range(1, min(spec.trials_per_point, _CHECK_REPLICATES)):
        _build(spec, first.tissue, 0, 0, k, k)
        checked += 1
    for key, values in spec.grid:
        for value in values:
            _apply(first.config, "grid", key, value)
            checked += 1
    for key, dist in spec.random:
        for value in dist.args:
            _apply(first.config, "random", key, value)
            checked += 1
    return checked


def plan_trial(spec: SweepSpec, tissue: str, grid_index: int, draw_index: int, replicate: int) -> SweepTrial:
    """One trial of the sweep, built alone (equal to its entry in :func:`plan_sweep`)."""
    check.choice("tissue", tissue, spec.tissues)
    for name, value, n in (("grid_index", grid_index, spec.n_grid), ("draw_index", draw_index, max(spec.draws, 1)),
                           ("replicate", replicate, spec.trials_per_point)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < n:
            raise ParameterError(name, value, f"an integer in [0, {n - 1}]")
    draws = max(spec.draws, 1)
    index = ((spec.tissues.index(tissue) * spec.n_grid + grid_index) * draws + draw_index) * spec.trials_per_point + replicate
    return _build(spec, tissue, int(grid_index), int(draw_index), int(replicate), int(index))


def find_trial(spec: SweepSpec, trial_id: str) -> SweepTrial:
    """The trial named ``<tissue>/g<i>/d<j>/k<r>``."""
    try:
        tissue, g, d, k = trial_id.split("/")
        if g[0] != "g" or d[0] != "d" or k[0] != "k":
            raise ValueError
        gi, di, ki = int(g[1:]), int(d[1:]), int(k[1:])
    except (ValueError, IndexError, AttributeError):
        raise ParameterError("trial", trial_id, "a trial name <tissue>/g<grid>/d<draw>/k<replicate>") from None
    return plan_trial(spec, tissue, gi, di, ki)


