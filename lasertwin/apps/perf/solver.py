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
    averages) and the surface map read every step, timed in CPU time (a loaded machine's wall
    time is not the solver's); the loop again with the state in float32 (``precision``).  Prints
    and returns the figures."""
    from lasertwin.common.blas import one_blas_thread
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
    # Time again without tracemalloc (it slows numpy allocation down), BLAS on one thread as the
    # bench holds it for a tick (lasertwin.common.blas.one_blas_thread).
    solver.reset()
    solver32 = BioheatSolver(get_tissue("gelatin"), precision="float32")
    with one_blas_thread():
        loops_s = []
        for s in (solver, solver32):
            t0 = time.process_time()
            for k in range(n):
                irr = gaussian_cell_average(g.x_edges_m, g.y_edges_m, (0.0, 0.0), float(radii[k]), power_w)
                s.step(dt, irr)
                s.surface_temperature_c()
            loops_s.append(time.process_time() - t0)
        loop_s = loops_s[0]
        (separable_ms, exchange_ms), (separable_first_ms, exchange_first_ms) = _loop_forms(radii, power_w, dt)
    ms, ms32 = 1e3 * loop_s / n, 1e3 * loops_s[1] / n
    peak32 = float(solver32.surface_temperature_c().max())
    rise_err32 = float(np.abs(solver32.surface_temperature_c() - solver.surface_temperature_c()).max()
                       / (solver.surface_temperature_c().max() - solver.reference_temperature_c))
    led = solver.energy
    figures = {
        "cells": g.n_cells,
        "grid_shape": list(g.shape),
        "steps": n,
        "dt_s": dt,
        "build_s": build_s,
        "ms_per_step": ms,
        "real_time_factor": dt * 1e3 / ms,
        "float32_ms_per_step": ms32,
        "float32_real_time_factor": dt * 1e3 / ms32,
        "float32_surface_error_rel": rise_err32,
        "peak_memory_mb": mem_peak / 1e6,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
        "peak_surface_c": peak,
        "energy_residual_rel": abs(led.residual_j) / max(led.absorbed_j, 1e-300),
        "separable_ms_per_step": separable_ms,
        "separable_real_time_factor": dt * 1e3 / separable_ms,
        "rig_exchange_ms_per_step": exchange_ms,
        "rig_exchange_real_time_factor": dt * 1e3 / exchange_ms,
        "separable_first_step_ms": separable_first_ms,
        "rig_exchange_first_step_ms": exchange_first_ms,
    }
    print(f"bioheat solver benchmark: {duration_s:g} s of heating, dt = {dt * 1e3:g} ms, "
          f"spot 1 -> 8 -> 1 mm, P = {power_w} W, gelatin")
    print(f"  grid {g.shape[0]} x {g.shape[1]} x {g.shape[2]} = {g.n_cells} cells, build {build_s:.2f} s")
    print(f"  {ms:.3f} ms per step (source from spot + step + surface map; BLAS on one thread), "
          f"{figures['real_time_factor']:.1f}x real time (CPU)")
    print(f"  state in float32: {ms32:.3f} ms per step, {figures['float32_real_time_factor']:.1f}x real time; "
          f"its surface map at the end off float64's by {rise_err32:.1e} of the peak rise (peak {peak32:.2f} degC)")
    print(f"  peak traced memory {figures['peak_memory_mb']:.1f} MB (process max RSS "
          f"{figures['max_rss_mb']:.0f} MB); peak surface {peak:.2f} degC; "
          f"energy residual {figures['energy_residual_rel']:.2e} of absorbed")
    print(f"  as the full bench steps it (CPU): the spot's separable form, the tick's trapezoid "
          f"{separable_ms:.3f} ms per step, {figures['separable_real_time_factor']:.1f}x real time; with the default "
          f"rig's evaporation and fluctuating air {exchange_ms:.3f} ms, {figures['rig_exchange_real_time_factor']:.1f}x "
          f"(the steps after a new solver's first; that one {separable_first_ms:.1f} and {exchange_first_ms:.1f} ms)")
    return figures


def _loop_forms(radii: np.ndarray, power_w: float, dt: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """CPU ms per step of the same heating as the full bench steps it: the footprint's separable
    form, the trapezoid of the spots at a tick's two ends, the surface map read every step;
    without the top face's exchange (default tissue and boundary), and with the default rig's
    (its first gelatin specimen and boundary, evaporation and the air's fluctuation on).  Each
    form on a new solver, whose first step builds the step's coefficients and loads the compiled
    passes it has not run yet: a one-off, timed apart (a trial pays it once, a short benchmark
    would spread it over a few steps).  Returns ((per step, without, with the exchange), (their
    first steps)) [ms]."""
    from lasertwin.apps.study import load_rig
    from lasertwin.apps.study.plan import plan_trials
    from lasertwin.bench.exchange import air_process, set_exchange
    from lasertwin.physics.optics import CellEdges, SeparableIrradiance
    from lasertwin.physics.optics.cells import separable_factors
    from lasertwin.physics.tissue import get_tissue

    rig = plan_trials(load_rig().study_config(tissues=("gelatin",), trials=1))[0].config.bench
    out = []
    for solver, air in ((BioheatSolver(get_tissue("gelatin")), None),
                        (BioheatSolver(rig.specimen, rig.grid, rig.boundary), air_process(rig, dt))):
        if air is not None:
            set_exchange(solver, rig)
        g = solver.grid
        e = CellEdges(g.x_edges_m, g.y_edges_m)

        def spot(r: float) -> SeparableIrradiance:
            fx, fy = separable_factors(e.x_edges_m, e.y_edges_m, e.x_widths_m, e.y_widths_m, (0.0, 0.0), r, power_w)
            return SeparableIrradiance(fx[None, :], fy[None, :])

        t0 = time.process_time()
        prev = spot(float(radii[0]))
        for k in range(radii.size):
            if k == 1:
                t1 = time.process_time()
            now = spot(float(radii[k]))
            if air is not None:
                solver.dh_w_per_m2_k = air.value(k)
            solver.step(dt, 0.5 * (prev + now))
            solver.surface_temperature_c()
            prev = now
        t2 = time.process_time()
        out.append((1e3 * (t2 - t1) / (radii.size - 1), 1e3 * (t1 - t0)))
    return (out[0][0], out[1][0]), (out[0][1], out[1][1])
