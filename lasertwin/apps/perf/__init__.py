"""Benchmarks: ``lasertwin bench NAME`` prints speed figures (never a pass/fail).

Each benchmark is a function ``run_benchmark(quick) -> dict`` that prints a human-readable report
and returns its figures, in a module of this package (never inside the physics it measures); this
module only names them, so that importing it does not import MuJoCo or Pinocchio.
"""

from __future__ import annotations

import importlib
import json
from typing import Any, Callable

__all__ = ["BENCHMARKS", "get_benchmark"]

#: benchmark name -> "module:function"
BENCHMARKS: dict[str, str] = {
    "solver": "lasertwin.apps.perf.solver:run_benchmark",
    "optics": "lasertwin.apps.perf.optics:run_benchmark",
    "robot": "lasertwin.apps.perf.robot:run_benchmark",
    "camera": "lasertwin.apps.perf.camera:run_benchmark",
    "viz": "lasertwin.apps.viz.benchmark:run_benchmark",
    "faults": "lasertwin.apps.perf.faults:run_benchmark",
    "sweep": "lasertwin.apps.sweep.benchmark:run_benchmark",
    "region": "lasertwin.apps.region.cli:run_benchmark",
    "grid": "lasertwin.apps.perf.grid:run_benchmark",
    "fast": "lasertwin.apps.perf.fast:run_benchmark",
    "gym": "lasertwin.apps.envs.benchmark:run_benchmark",
    "scanner": "lasertwin.apps.perf.scanner:run_benchmark",
}


def get_benchmark(name: str) -> Callable[..., dict[str, Any]]:
    """The benchmark function registered as ``name``."""
    from lasertwin.common import validate as check

    check.choice("benchmark", name, tuple(BENCHMARKS))
    module, func = BENCHMARKS[name].split(":")
    return getattr(importlib.import_module(module), func)


def dump(figures: dict[str, Any]) -> str:
    return json.dumps(figures, indent=2, sort_keys=True, default=float)
