"""Benchmarks: ``lasertwin bench NAME`` prints speed figures (never a pass/fail).

Each benchmark lives beside the code it measures, as a function ``run_benchmark(args) -> dict``
that prints a human-readable report and returns its figures; this module only names them, so that
importing it does not import MuJoCo or Pinocchio.
"""

from __future__ import annotations

import importlib
import json
from typing import Any, Callable

__all__ = ["BENCHMARKS", "get_benchmark"]

#: benchmark name -> "module:function"
BENCHMARKS: dict[str, str] = {
    "solver": "lasertwin.bioheat:run_benchmark",
    "optics": "lasertwin.optics:run_benchmark",
    "robot": "lasertwin.robot:run_benchmark",
    "camera": "lasertwin.camera:run_benchmark",
    "viz": "lasertwin.viz:run_benchmark",
    "faults": "lasertwin.faults:run_benchmark",
    "sweep": "lasertwin.sweep:run_benchmark",
    "roi": "lasertwin.roi:run_benchmark",
}


def get_benchmark(name: str) -> Callable[..., dict[str, Any]]:
    """The benchmark function registered as ``name``."""
    from .. import _validate as check

    check.choice("benchmark", name, tuple(BENCHMARKS))
    module, func = BENCHMARKS[name].split(":")
    return getattr(importlib.import_module(module), func)


def dump(figures: dict[str, Any]) -> str:
    return json.dumps(figures, indent=2, sort_keys=True, default=float)
