"""``lasertwin bench faults``: speed figures of :mod:`lasertwin.faults` (never a pass/fail)."""

from __future__ import annotations

from typing import Any
import numpy as np
from ..faults import FAULT_SCENARIOS, FaultConfig


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """The fault matrix: each fault on nominal gelatin, max true temperature, RMSE, time over the
    interlock's limit, whether (and why) the interlock fired."""
    from dataclasses import replace

    from ..study import TrialSpec, run_trials
    from ..tissue import get_tissue
    from ..twin import Profile, TrialConfig

    profile = Profile(ramp_s=20.0, hold_s=20.0 if quick else 70.0)
    base = TrialConfig(specimen=get_tissue("gelatin"), profile=profile)
    specs = [TrialSpec(name, k, replace(base, faults=FaultConfig(**kw))) for k, (name, kw) in enumerate(FAULT_SCENARIOS.items())]
    results = run_trials(specs)
    limit = base.safety.max_temperature_c
    rows = {}
    print(f"fault matrix on nominal gelatin, {profile.duration_s:g} s trials, interlock limit {limit:g} degC")
    head = f"{'fault':<36} {'max true':>9} {'RMSE':>7} {'over limit':>10} {'NaN':>4}  interlock"
    print(head)
    print("-" * (len(head) + 20))
    for spec, res in results:
        m = res.metrics
        nan = any(np.isnan(v).any() for k, v in res.series.items() if k.startswith("t_true"))
        rows[spec.tissue] = {**m, "status": res.status, "interlock": res.interlock, "nan": bool(nan)}
        il = f"{res.interlock['reason']} at {res.interlock['time_s']:.2f} s" if res.interlock else "-"
        print(f"{spec.tissue:<36} {m['max_true_c']:>7.2f} C {m['rmse_measured_k']:>5.2f} K {m['time_over_limit_s']:>8.2f} s {str(nan):>4}  {il}")
    worst = max(r["max_true_c"] for r in rows.values())
    print(f"hottest true spot under any fault: {worst:.2f} degC (goal: <= {limit + 2:g} degC)")
    return {"rows": rows, "worst_max_true_c": worst, "limit_c": limit}
