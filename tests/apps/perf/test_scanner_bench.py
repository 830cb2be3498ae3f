"""``lasertwin bench scanner``'s pieces: the orbit it runs, the samples it picks, and one short run's
figures (its rows go into the fault matrix)."""

from __future__ import annotations

import math

import numpy as np

from lasertwin.apps.perf.scanner import orbit_reference, samples_for, scanner_run
from lasertwin.physics.faults import FaultConfig


def test_the_orbit_and_its_samples():
    ref = orbit_reference(3, 8, 100.0, 2e-3, 0.01)
    np.testing.assert_allclose(np.hypot(*ref.offsets_m.T), 2e-3, rtol=1e-12)
    np.testing.assert_allclose(ref.offsets_m[0], [2e-3, 0.0], atol=1e-15)  # 3 whole turns by t = 30 ms
    # a 100 Hz, 2 mm orbit moves 12.6 mm a frame: 58 samples keep each within half of a 0.44 mm spot
    n = samples_for(100.0, 2e-3, 0.435e-3, 0.01)
    assert 2 * math.pi * 2e-3 * 100.0 * 0.01 / n <= 0.5 * 0.435e-3 < 2 * math.pi * 2e-3 * 100.0 * 0.01 / (n - 1)


def test_a_short_run_reports_its_cost_and_the_watchdogs_trip():
    ok = scanner_run(0.03, 100.0, spot_model="circular", n_sub=10)
    assert ok["trip_time_s"] is None and ok["interlock"] is None and ok["cpu_s_per_simulated_s"] > 0.0
    assert abs(ok["energy_residual_j"]) < 1e-9
    bad = scanner_run(0.04, 100.0, FaultConfig(mirror_stuck_start_s=0.0153, mirror_stuck_axis="both"),
                      spot_model="circular", n_sub=10)
    assert 0.0 < bad["trip_time_s"] - 0.0153 < 1e-3
    assert bad["interlock"]["reason"] == "scanner following error"
    assert math.isfinite(bad["surface_max_at_trip_c"]) and math.isfinite(bad["surface_max_at_shutter_c"])


def test_the_report_names_the_machine_and_each_rates_cpu_per_simulated_second(monkeypatch, capsys):
    """The printed report (the runs stubbed): the CPU model and the load average before and after,
    and every pattern rate's CPU seconds per simulated second, as in the figures."""
    import lasertwin.apps.perf.scanner as bench
    from lasertwin.apps.perf.report import cpu_model

    rates = []

    def run(duration_s, f_hz, faults=None, spot_model="footprint", n_sub=None):
        rates.append((spot_model, f_hz))
        return {"samples_per_frame": 7, "cpu_s_per_simulated_s": 0.25 * len(rates),
                "wall_s_per_simulated_s": dict.fromkeys(("solver", "optics", "robot", "camera"), 0.0)}

    monkeypatch.setattr(bench, "scanner_run", run)
    monkeypatch.setattr(bench, "scanner_fault_rows", lambda duration_s, start_s: {})
    figures = bench.run_benchmark(quick=True)
    out = capsys.readouterr().out
    assert cpu_model() in out and figures["machine"]["cpu"] == cpu_model()
    assert "load average" in out and "load average after" in out and len(figures["load_average_after"]) == 3
    assert rates == [("circular", 30.0), ("circular", 100.0), ("circular", 200.0), ("footprint", 100.0)]
    for k, (model, f) in enumerate(rates):
        assert f"{model:<9} {f:>5g} Hz" in out and f"{0.25 * (k + 1):>6.2f} s CPU/s" in out
        assert figures["cost"][f"{model}_{f:g}hz"]["cpu_s_per_simulated_s"] == 0.25 * (k + 1)
