"""Sobol machinery against the Ishigami function's closed-form indices, and the study's plan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.apps.sensitivity import SensitivitySpec, parse_sensitivity, plan_points, plot_indices, sobol_of_function
from lasertwin.apps.unknowns import DEFAULT_UNKNOWNS, UNKNOWNS, apply_unknowns, get_unknowns

A, B = 7.0, 0.1


def ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_exact() -> tuple[np.ndarray, np.ndarray]:
    """Closed forms for x ~ U(-pi, pi)^3 (Ishigami & Homma 1990; Sobol' & Levitan 1999)."""
    pi = math.pi
    v = A**2 / 8 + B * pi**4 / 5 + B**2 * pi**8 / 18 + 0.5
    v1 = 0.5 * (1 + B * pi**4 / 5) ** 2
    v2 = A**2 / 8
    v13 = B**2 * pi**8 * (1 / 18 - 1 / 50)
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def test_ishigami_indices_match_closed_form():
    s1, st = ishigami_exact()
    bounds = [(-math.pi, math.pi)] * 3
    res = sobol_of_function(ishigami, ["x1", "x2", "x3"], bounds, n=2**13, seed=1, bootstrap=100)
    assert np.all(np.abs(res.s1 - s1) < 0.02), (res.s1, s1)
    assert np.all(np.abs(res.st - st) < 0.02), (res.st, st)
    # the bootstrap CIs are honest: each exact value lies within 1.5 of its half-widths (+ a floor)
    assert np.all(np.abs(res.s1 - s1) <= 1.5 * res.s1_conf + 0.005)
    assert np.all(np.abs(res.st - st) <= 1.5 * res.st_conf + 0.005)
    assert res.variance == pytest.approx(A**2 / 8 + B * math.pi**4 / 5 + B**2 * math.pi**8 / 18 + 0.5, rel=0.02)


def test_a_function_of_one_input_puts_all_variance_there():
    res = sobol_of_function(lambda x: 3.0 * x[:, 1], ["a", "b"], [(0, 1), (0, 1)], n=256, seed=0, bootstrap=50)
    assert res.s1[0] == pytest.approx(0.0, abs=1e-9) and res.st[0] == pytest.approx(0.0, abs=1e-9)
    assert res.s1[1] == pytest.approx(1.0, abs=0.02) and res.st[1] == pytest.approx(1.0, abs=0.02)


def test_plan_maps_every_unknown_onto_the_config():
    spec = parse_sensitivity({"sensitivity": {"tissues": ["bone"], "samples": 2, "fidelity": "full"},
                              "base": {"profile": {"hold_s": 1.0}}})
    trials = plan_points(spec)
    assert len(trials) == 2 * (len(DEFAULT_UNKNOWNS) + 2)
    for t in trials:
        values = dict(t.values)
        cfg = t.config
        assert cfg.task.profile.hold_s == 1.0
        assert cfg.bench.beam.power_w == values["laser_power"]
        assert cfg.bench.boundary.top.h_w_per_m2_k == values["surface_h"]
        assert cfg.bench.specimen.conductivity_w_per_m_k == values["conductivity"]
        assert cfg.controller.adaptive.gains[1] == pytest.approx(2.0e-2 * values["gain_scale"], rel=1e-12)
        for u in get_unknowns():
            lo, hi = u.bounds("bone")
            assert lo * (1 - 1e-9) <= values[u.name] <= hi * (1 + 1e-9) or lo == hi


def test_two_unknowns_that_set_one_field_are_refused():
    with pytest.raises(ParameterError, match="surface_h and convective_h both set bench.boundary.top.h_w_per_m2_k"):
        get_unknowns(["surface_h", "convective_h"])
    assert "convective_h" in UNKNOWNS and "convective_h" not in DEFAULT_UNKNOWNS


def test_bad_study_names_the_key():
    with pytest.raises(ParameterError, match="unknown"):
        parse_sensitivity({"sensitivity": {"unknowns": ["laser_powr"]}})
    with pytest.raises(ParameterError, match="samples"):
        SensitivitySpec(samples=12)
    with pytest.raises(ParameterError, match=r"\[base\] beam.powr_w"):
        parse_sensitivity({"sensitivity": {}, "base": {"beam.powr_w": 1.0}})
    with pytest.raises(ParameterError, match="laser_power"):
        apply_unknowns(SensitivitySpec().template("gelatin"), {"laser_power": math.nan})


def test_plot_writes_a_png(tmp_path):
    rows = [{"tissue": t, "output": "rmse_measured_k", "unknown": u, "S1": 0.2, "S1_conf": 0.05, "ST": 0.3, "ST_conf": 0.05}
            for t in ("gelatin", "liver") for u in ("a", "b")]
    path = plot_indices(rows, tmp_path / "s.png", title="t")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
