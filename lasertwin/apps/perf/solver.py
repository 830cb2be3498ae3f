"""``lasertwin bench solver``: speed figures of :mod:`lasertwin.physics.bioheat` (never a pass/fail)."""

from __future__ import annotations

from typing import Any
import numpy as np
import resource
import time
import tracemalloc
from lasertwin.physics.bioheat import BioheatSolver


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """90 s trial-like heating on the default grid: a Gaussian spot whose 1/e^2 radius changes
    every 10 ms step (1 mm -> 8 mm -> 1 mm), with the source built from the spot (exact cell
    averages) and the surface map read every step.  Prints and returns the figures."""
    from lasertwin.physics.optics import gaussian_cell_average
    from lasertwin.physics.tissue import get_tissue

    duration_s = 9.0 if quick else 90.0
    dt = 0.01
    n = int(round(duration_s / dt))
    power_w = 0.88
    tracemalloc.start()
    t0 = time.perf_counter()
    solver = BioheatSolver(get_tissue("gelatin"))
    build_s = time.perf_counter() - t0
    g = solver.grid
    radii = 1e-3 + 7e-3 * np.sin(np.linspace(0.0, np.pi, n)) ** 2
    peak = 0.0
    t0 = time.perf_counter()
    for k in range(n):
        irr = gaussian_cell_average(g.x_edges_m, g.y_edges_m, (0.0, 0.0), float(radii[k]), power_w)
        solver.step(dt, irr)
        peak = max(peak, float(solver.surface_temperature_c().max()))
    loop_s = time.perf_counter() - t0
    _, mem_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # Time again without tracemalloc (it slows numpy allocation down).
    solver.reset()
    t0 = time.perf_counter()
    for k in range(n):
        irr = gaussian_cell_average(g.x_edges_m, g.y_edges_m, (0.0, 0.0), float(radii[k]), power_w)
        solver.step(dt, irr)
        solver.surface_temperature_c()
    loop_s = time.perf_counter() - t0
    ms = 1e3 * loop_s / n
    led = solver.energy
    figures = {
        "cells": g.n_cells,
        "grid_shape": list(g.shape),
        "steps": n,
        "dt_s": dt,
        "build_s": build_s,
        "ms_per_step": ms,
        "real_time_factor": dt * 1e3 / ms,
        "peak_memory_mb": mem_peak / 1e6,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
        "peak_surface_c": peak,
        "energy_residual_rel": abs(led.residual_j) / max(led.absorbed_j, 1e-300),
    }
    print(f"bioheat solver benchmark: {duration_s:g} s of heating, dt = {dt * 1e3:g} ms, "
          f"spot 1 -> 8 -> 1 mm, P = {power_w} W, gelatin")
    print(f"  grid {g.shape[0]} x {g.shape[1]} x {g.shape[2]} = {g.n_cells} cells, build {build_s:.2f} s")
    print(f"  {ms:.3f} ms per step (source from spot + step + surface map), "
          f"{figures['real_time_factor']:.1f}x real time")
    print(f"  peak traced memory {figures['peak_memory_mb']:.1f} MB (process max RSS "
          f"{figures['max_rss_mb']:.0f} MB); peak surface {peak:.2f} degC; "
          f"energy residual {figures['energy_residual_rel']:.2e} of absorbed")
    return figures
