"""``lasertwin bench grid``: each task's default grid, its estimated error where the task reads
(Richardson extrapolation, :mod:`lasertwin.apps.gridcheck`)."""

from __future__ import annotations

from typing import Any

__all__ = ["run_benchmark"]


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    from lasertwin.apps.gridcheck import report

    return report(quick)
