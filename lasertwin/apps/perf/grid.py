"""``lasertwin bench grid``: each task's default grid, its estimated error where the task reads
(Richardson extrapolation, :mod:`lasertwin.apps.gridcheck`), and the depth contract against an
independent solver (:mod:`lasertwin.apps.gridref`)."""

from __future__ import annotations

from typing import Any

__all__ = ["run_benchmark"]


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    from lasertwin.apps.gridcheck import report
    from lasertwin.apps.gridref import report as depth_report

    rows = report(quick)
    rows["depth against the axisymmetric reference"] = depth_report(quick)
    return rows
