"""``lasertwin bench scanner``: the full bench with the galvanometer scanner, and the scanner's
rows of the fault matrix.

Cost: the full bench (MuJoCo arm, 85 x 85 x 35 solver, camera) holding the fibre while the
scanner runs a circular orbit of 2 mm radius at 30, 100 and 200 Hz around the aim, with as many
samples a frame as keep each sample's move within half the spot's radius; it prints the CPU time
per simulated second, for both spot models, and where it goes (robot, optics, solver, camera:
the bench's wall-clock split, the scan head's frame counted in the solver), with the CPU model
and the load average before and after (CPU time is the figure that survives a loaded machine).

Faults: each scanner fault of :data:`lasertwin.physics.faults.SCANNER_FAULT_SCENARIOS` injected
into the same bench under a 100 Hz orbit (no task: the region task's scanned form is built on
top of this bench); it prints when the watchdog tripped, the delay from the fault, the hottest
true surface over the run (at the ticks' starts), at the instant the watchdog blanked the laser,
and at the tick the shutter was closed.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from typing import Any

import numpy as np

__all__ = ["ORBIT_RADIUS_M", "orbit_reference", "samples_for", "machine", "scanner_run", "scanner_fault_rows", "run_benchmark"]

#: [m] The benchmark's orbit radius around the aim.
ORBIT_RADIUS_M = 2e-3
#: [m] The fibre's distance to the tissue during the runs (a 0.44 mm spot at the default beam).
D_F_M = 0.02


def orbit_reference(k: int, n_sub: int, f_hz: float, radius_m: float, frame_period_s: float) -> Any:
    """The :class:`lasertwin.bench.signals.ScanReference` of tick ``k``: a circle of ``radius_m``
    [m] at ``f_hz`` [Hz], ``n_sub`` samples."""
    from lasertwin.bench.signals import ScanReference

    t = (k + np.arange(n_sub) / n_sub) * frame_period_s
    phase = 2.0 * np.pi * f_hz * t
    return ScanReference(radius_m * np.stack([np.cos(phase), np.sin(phase)], axis=1))


def samples_for(f_hz: float, radius_m: float, spot_radius_m: float, frame_period_s: float) -> int:
    """Samples a frame so that the spot moves at most half its radius per sample."""
    return max(1, int(math.ceil(2.0 * np.pi * radius_m * f_hz * frame_period_s / (0.5 * spot_radius_m))))


def machine() -> dict[str, Any]:
    """The machine the figures come from: the CPU model, the cores and the load average now (1,
    5, 15 min; NaN where the platform has none)."""
    from .report import cpu_model

    load = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "load_average": [float(v) for v in load]}


def scanner_run(duration_s: float, f_hz: float, faults: Any = None, spot_model: str = "footprint",
                n_sub: int | None = None) -> dict[str, Any]:
    """One run of the full bench with the scanner (module docstring): its CPU per simulated
    second, the timings, the hottest true surface, and the watchdog's trip."""
    from lasertwin.bench.config import BenchConfig
    from lasertwin.bench.full import Bench
    from lasertwin.bench.signals import Command
    from lasertwin.physics.faults import FaultConfig
    from lasertwin.physics.scanner import ScannerConfig
    from lasertwin.physics.tissue import get_tissue

    cfg = BenchConfig(specimen=get_tissue("gelatin"), scanner=ScannerConfig(spot_model=spot_model),
                      faults=FaultConfig() if faults is None else faults)
    bench = Bench(cfg)
    obs = bench.reset(Command(d_f_m=D_F_M))
    dt = bench.frame_period_s
    w = float(cfg.beam.radius_m(D_F_M))
    n = samples_for(f_hz, ORBIT_RADIUS_M, w, dt) if n_sub is None else n_sub
    ticks = int(round(duration_s / dt))
    hottest, at_close = -math.inf, math.nan
    c0 = time.process_time()
    for k in range(ticks):
        obs = bench.step(Command(d_f_m=D_F_M, scan=orbit_reference(k, n, f_hz, ORBIT_RADIUS_M, dt)))
        truth = bench.last_truth
        hottest = max(hottest, truth.surface_max_c)
        if not obs.laser_on and math.isnan(at_close):
            at_close = float(bench.surface_temperature_c().max())
    cpu = time.process_time() - c0
    head = bench.scanhead
    event = bench.interlock.event
    return {"f_hz": f_hz, "samples_per_frame": n, "cpu_s_per_simulated_s": cpu / (ticks * dt),
            "wall_s_per_simulated_s": {k: v / (ticks * dt) for k, v in bench.timings_s.items()},
            "hottest_true_c": float(hottest), "surface_max_at_shutter_c": at_close,
            "trip_time_s": head.trip_time_s, "surface_max_at_trip_c": head.surface_max_at_trip_c, "interlock": None if event is None else event.as_dict(),
            "energy_residual_j": float(bench.energy.residual_j)}


def scanner_fault_rows(duration_s: float, start_s: float) -> dict[str, Any]:
    """The scanner's rows of the fault matrix (module docstring), each fault from ``start_s`` [s]."""
    from lasertwin.physics.faults import SCANNER_FAULT_SCENARIOS, FaultConfig

    print(f"\nscanner (bench level): a 100 Hz, {ORBIT_RADIUS_M * 1e3:g} mm orbit on nominal gelatin, {duration_s:g} s, "
          f"faults from {start_s:g} s")
    head = f"{'fault':<28} {'hottest':>9} {'at trip':>9} {'next tick':>10} {'trip delay':>11}  interlock"
    print(head)
    print("-" * (len(head) + 20))
    rows = {}
    for name, kw in {"none": {}, **SCANNER_FAULT_SCENARIOS}.items():
        kw = {k: (start_s if k.endswith("_start_s") else v) for k, v in kw.items()}
        r = scanner_run(duration_s, 100.0, FaultConfig(**kw), spot_model="circular")
        delay = math.nan if r["trip_time_s"] is None else r["trip_time_s"] - start_s
        rows[name] = {"hottest_true_c": r["hottest_true_c"], "surface_max_at_trip_c": r["surface_max_at_trip_c"],
                      "surface_max_at_shutter_c": r["surface_max_at_shutter_c"],
                      "trip_delay_s": delay, "interlock": r["interlock"]}
        ev = r["interlock"]
        text = f"{ev['reason']} at {ev['time_s']:.5f} s" if ev else "-"
        print(f"{name:<28} {r['hottest_true_c']:>7.2f} C {r['surface_max_at_trip_c']:>7.2f} C {r['surface_max_at_shutter_c']:>8.2f} C "
              f"{delay * 1e3:>8.3f} ms  {text}")
    return rows


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """The cost at 30, 100 and 200 Hz (both spot models; ``quick``: 0.2 s runs, 100 Hz only for
    the exact model) and the scanner's fault rows."""
    from lasertwin.common.blas import one_blas_thread

    duration = 0.2 if quick else 1.0
    before = machine()
    figures: dict[str, Any] = {"cost": {}, "machine": before}
    print(f"scanner benchmark: full bench, 2 mm orbit, {duration:g} s runs, CPU per simulated second at each pattern "
          f"rate; {before['cpu']}, {before['cores']} cores, load average {before['load_average'][0]:.2f}")
    with one_blas_thread():
        for model in ("circular", "footprint"):
            for f in ((30.0, 100.0, 200.0) if (model == "circular" or not quick) else (100.0,)):
                r = scanner_run(duration, f, spot_model=model)
                t = r["wall_s_per_simulated_s"]
                figures["cost"][f"{model}_{f:g}hz"] = r
                print(f"  {model:<9} {f:>5g} Hz  {r['samples_per_frame']:>4d} samples/frame  "
                      f"{r['cpu_s_per_simulated_s']:>6.2f} s CPU/s  (wall: solver and scan head {t['solver']:.2f}, "
                      f"optics {t['optics']:.2f}, "
                      f"robot {t['robot']:.2f}, camera {t['camera']:.2f})")
        figures["faults"] = scanner_fault_rows(0.1 if quick else 0.3, 0.0503 if quick else 0.1503)
    figures["load_average_after"] = machine()["load_average"]
    print(f"load average after: {figures['load_average_after'][0]:.2f}")
    return figures
