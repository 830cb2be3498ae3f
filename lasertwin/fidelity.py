"""Fidelity levels: which bench a configuration gets.

* ``"full"``: :class:`lasertwin.bench.Bench`, the MuJoCo Panda, the 3-D modal solver and the
  whole camera model;
* ``"fast"``: :class:`lasertwin.fast_bench.FastBench`, the reduced twin for the paper's set-up (a
  normal beam on the specimen's axis where only d_f moves): an axisymmetric solver, a kinematic
  arm and the camera reduced to the pixels the controller reads.  It refuses what it cannot
  represent.

Both have the same public API, so :func:`lasertwin.runner.run` runs either.
"""

from __future__ import annotations

from typing import Any

from .bench import FIDELITIES, Bench, BenchConfig
from .exceptions import ParameterError

__all__ = ["FIDELITIES", "make_bench", "warm_up"]


def make_bench(config: BenchConfig, robot: Any = None) -> Any:
    """The bench of ``config.fidelity`` (``robot``: a PandaTwin to reuse, full level only)."""
    if not isinstance(config, BenchConfig):
        raise ParameterError("config", config, "a lasertwin.bench.BenchConfig")
    if config.fidelity == "fast":
        from .fast_bench import FastBench

        return FastBench(config)
    return Bench(config, robot)


def warm_up(fidelity: str) -> None:
    """Build once in this process what the first trial of ``fidelity`` builds once per process:
    at the fast level, the compiled loop (from numba's cache, or compiled into it), the camera's
    radiometric tables and its ray mapping.  Call it before forking workers, which then share
    them instead of each loading them (the first fast trial of a process costs about a second
    more than the next).  The full level has nothing worth it: no-op."""
    if fidelity != "fast":
        return
    from .tasks import Profile
    from .twin import Trial, TrialConfig

    Trial(TrialConfig(fidelity="fast", profile=Profile(ramp_s=0.0, hold_s=0.02))).run()
