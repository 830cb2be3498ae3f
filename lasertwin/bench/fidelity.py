"""Fidelity levels: which bench a configuration gets.

* ``"full"``: :class:`lasertwin.bench.full.Bench`, the MuJoCo Panda, the 3-D modal solver and the
  whole camera model;
* ``"fast"``: :class:`lasertwin.bench.fast.bench.FastBench`, the reduced twin for the paper's set-up (a
  normal beam on the specimen's axis where only d_f moves): an axisymmetric solver, a kinematic
  arm and the camera reduced to the pixels the controller reads.  It refuses what it cannot
  represent.

Both have the same public API, so :func:`lasertwin.loop.runner.run` runs either.
"""

from __future__ import annotations

from typing import Any

from .config import FIDELITIES, BenchConfig
from .full import Bench
from lasertwin.exceptions import ParameterError

__all__ = ["FIDELITIES", "make_bench"]


def make_bench(config: BenchConfig, robot: Any = None) -> Any:
    """The bench of ``config.fidelity`` (``robot``: a PandaTwin to reuse, full level only)."""
    if not isinstance(config, BenchConfig):
        raise ParameterError("config", config, "a lasertwin.bench.config.BenchConfig")
    if config.fidelity == "fast":
        from .fast.bench import FastBench

        return FastBench(config)
    return Bench(config, robot)

