"""BioheatSolver.step_path: n sub-steps of a moving spot in one modal update against n calls of
step (the state, the field and the ledger to rounding, with and without the Robin faces' forcing
by an ambient off T_ref; the explicit corrections held over the path as one step of n h holds
them), and the detector lag it returns in closed form against the per-sub-step first-order
filter (its limit as the filter's step shrinks, at the filter's second order; continuous through
a mode decaying at the lag's own rate, where the closed form's split is replaced by quadrature)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.air import AirConfig
from lasertwin.physics.bioheat import BioheatSolver, Boundary
from lasertwin.physics.bioheat.modes import modal_basis
from lasertwin.physics.camera import lag_coefficients, lag_step
from lasertwin.physics.evaporation import EvaporationConfig
from lasertwin.physics.exchange import exchange_parameters
from lasertwin.physics.optics import CellEdges, gaussian_cell_average
from lasertwin.physics.optics.separable import SeparableStack
from lasertwin.physics.optics.spots import circular_factors
from lasertwin.physics.tissue import get_tissue

FRAME_S = 0.01
RADIUS_M, SPOT_M, POWER_W = 2e-3, 0.22e-3, 2.0


def _centres(n, frame, f_hz=100.0):
    t = (frame + (np.arange(n + 1)) / n) * FRAME_S
    return RADIUS_M * np.stack([np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t)], axis=1)


def _orbit(grid, n, frame):
    """Sub-step k: the trapezoidal mean of the spot at its two ends on a 100 Hz orbit (maps)."""
    maps = [gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, tuple(c), SPOT_M, POWER_W) for c in _centres(n, frame)]
    return [0.5 * (maps[k] + maps[k + 1]) for k in range(n)]


def _orbit_stack(grid, n, frame):
    """The same sources as one separable stack of rank 2."""
    fx, fy = circular_factors(CellEdges(grid.x_edges_m, grid.y_edges_m), _centres(n, frame), np.full(n + 1, SPOT_M),
                              np.full(n + 1, POWER_W))
    return SeparableStack(np.stack((fx[:-1], fx[1:]), axis=1), 0.5 * np.stack((fy[:-1], fy[1:]), axis=1))


@pytest.mark.parametrize("ambient_c", [None, 26.0])
def test_a_path_is_n_steps_to_rounding_and_its_ledger_closes(ambient_c):
    """Three frames of 12 sub-steps (maps, then a separable stack) against 36 steps: the top map,
    the whole field, every face's loss and the stored energy agree to 1e-12 of the rise (rounding;
    the rise is ~100 K).  An ambient off T_ref forces the Robin faces, held over the path exactly."""
    boundary = Boundary(ambient_c=ambient_c)
    steps, path = (BioheatSolver(get_tissue("gelatin"), boundary=boundary) for _ in range(2))
    assert not path.explicit_corrections
    n, h = 12, FRAME_S / 12
    for frame in range(3):
        for q in _orbit(steps.grid, n, frame):
            steps.step(h, q)
        sources = _orbit(path.grid, n, frame) if frame < 2 else _orbit_stack(path.grid, n, frame)
        assert path.step_path(h, sources) is None
    a, b = steps.surface_temperature_c(), path.surface_temperature_c()
    rise = float(a.max() - 20.0)
    assert rise > 50.0
    assert np.abs(a - b).max() <= 1e-12 * rise
    assert np.abs(steps.temperature_c() - path.temperature_c()).max() <= 1e-12 * rise
    assert path.time_s == pytest.approx(3 * FRAME_S, rel=1e-15)
    la, lb = steps.energy, path.energy
    scale = la.absorbed_j
    assert lb.absorbed_j == pytest.approx(la.absorbed_j, rel=1e-13)
    assert lb.stored_j == pytest.approx(la.stored_j, abs=1e-12 * scale)
    for face, lost in la.lost_j.items():
        assert lb.lost_j[face] == pytest.approx(lost, abs=1e-12 * scale)
    assert abs(lb.residual_j) <= 1e-12 * scale
    # a step after the path starts from the same state (the stored sub-step scaling carries on)
    q = _orbit(steps.grid, 1, 3)[0]
    steps.step(FRAME_S, q)
    path.step(FRAME_S, q)
    assert np.abs(steps.surface_temperature_c() - path.surface_temperature_c()).max() <= 1e-12 * rise


@pytest.mark.parametrize("beta", [0.0, 0.0025])
def test_with_explicit_corrections_a_path_holds_them_as_one_step_of_n_h(beta):
    """The bench's exchange (evaporation and the air's fluctuation, dh 3 W/m^2 K) and kappa(T):
    a path of n equal sources is one step of n h to rounding (both evaluate the corrections once,
    at the start), and its ledger closes.  The solver says so (explicit_corrections), which is how
    the scan head knows to step such a frame sub-step by sub-step instead."""
    tissue = replace(get_tissue("gelatin"), conductivity_per_k=beta)
    exchange = exchange_parameters(EvaporationConfig(enabled=True), AirConfig(h_rms_w_per_m2_k=4.0), 1.0, 20.0)
    one, path = (BioheatSolver(tissue) for _ in range(2))
    for s in (one, path):
        s.set_exchange(exchange)
        s.dh_w_per_m2_k = 3.0
        assert s.explicit_corrections
    g = one.grid
    q = gaussian_cell_average(g.x_edges_m, g.y_edges_m, (0.0, 0.0), 0.5e-3, 2.0)
    n = 10
    for _ in range(3):
        one.step(FRAME_S, q)
        path.step_path(FRAME_S / n, [q] * n)
    a, b = one.surface_temperature_c(), path.surface_temperature_c()
    rise = float(a.max() - 20.0)
    assert np.abs(a - b).max() <= 1e-12 * rise
    la, lb = one.energy, path.energy
    assert lb.lost_j["evaporation"] == pytest.approx(la.lost_j["evaporation"], rel=1e-12)
    assert lb.lost_j["evaporation"] > 1e-3 * lb.absorbed_j  # the sink is on
    assert abs(lb.residual_j) <= 1e-12 * lb.absorbed_j


def _lag_by_substeps(m, tau_s, n=10, frames=3):
    """The per-sub-step filter with every sub-step split into m steps of the same source."""
    s = BioheatSolver(get_tissue("gelatin"))
    h = FRAME_S / n
    reading = s.surface_temperature_c()
    scene = reading.copy()
    co = lag_coefficients(h / m, tau_s)
    for frame in range(frames):
        for q in _orbit(s.grid, n, frame):
            for _ in range(m):
                s.step(h / m, q)
                now = s.surface_temperature_c()
                reading = lag_step(reading, scene, now, *co)
                scene = now
    return reading, s


def _lag_by_path(tau_s, n=10, frames=3):
    s = BioheatSolver(get_tissue("gelatin"))
    reading = s.surface_temperature_c()
    for frame in range(frames):
        reading = math.exp(-FRAME_S / tau_s) * reading + s.step_path(FRAME_S / n, _orbit(s.grid, n, frame), tau_s)
    return reading, s


@pytest.mark.parametrize("tau_s", [0.010, 0.003])
def test_the_lag_over_a_path_is_the_limit_of_the_per_sub_step_filter(tau_s):
    """The per-sub-step filter takes each step's surface linear within it, an error of second
    order in its step: with the sub-steps split m = 1, 2, 4, 8 times its distance to the closed
    form shrinks ~4x per halving (at least 3x), so the closed form is the filter's limit."""
    closed, path = _lag_by_path(tau_s)
    rise = float(path.surface_temperature_c().max() - 20.0)
    errors = []
    for m in (1, 2, 4, 8):
        reading, steps = _lag_by_substeps(m, tau_s)
        assert np.abs(steps.surface_temperature_c() - path.surface_temperature_c()).max() <= 1e-12 * rise
        errors.append(float(np.abs(reading - closed).max()))
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    assert all(r > 3.0 for r in ratios), (errors, ratios)
    assert errors[0] < 0.02 * rise  # and the filter at the bench's sub-step is already close


def test_the_lag_is_continuous_through_a_mode_at_the_lag_rate():
    """tau = 1 / Lambda of a slow, well-excited mode (the uniform lateral mode's depth mode nearest
    100 /s: its depth scale is the CO2 line's absorption depth, its share of the reading ~3e-4):
    the closed form's split divides by a - Lambda there, so that mode is integrated by quadrature
    instead, while at tau (1 +- 1e-3) it is split ((a - Lambda) T = 1e-3, past the switch at
    1e-4).  The reading at tau is the mean of the two to 2e-6 of the rise: their second
    difference, ~(1e-3)^2 of the reading, far below the mode's share were it lost or doubled."""
    tissue = get_tissue("gelatin")
    probe = BioheatSolver(tissue)
    lam = modal_basis(tissue, probe.grid, Boundary(), 20.0, 20.0).lam[0, 0, :]
    tau = 1.0 / float(lam[np.argmin(np.abs(lam - 100.0))])
    assert 0.005 < tau < 0.02
    readings = [_lag_by_path(t, frames=2)[0] for t in (tau * (1 - 1e-3), tau, tau * (1 + 1e-3))]
    rise = float(readings[1].max() - 20.0)
    assert rise > 50.0
    assert np.abs(readings[1] - 0.5 * (readings[0] + readings[2])).max() <= 2e-6 * rise


def test_bad_arguments_are_refused_and_leave_the_state_unchanged():
    s = BioheatSolver(get_tissue("gelatin"))
    g = s.grid
    q = gaussian_cell_average(g.x_edges_m, g.y_edges_m, (0.0, 0.0), 0.5e-3, 2.0)
    s.step(FRAME_S, q)
    before = s.surface_temperature_c()
    for h, sources, tau, match in ((0.0, [q], 0.0, "substep_s"), (1e-3, [], 0.0, "sources"),
                                   (1e-3, [q], -1.0, "detector_time_constant_s"), (1e-3, [q, -q], 0.0, "irradiance"),
                                   (1e-3, SeparableStack(np.ones((2, 1, 3)), np.ones((2, 1, 4))), 0.0, "sources")):
        with pytest.raises(ParameterError, match=match):
            s.step_path(h, sources, tau)
    assert np.array_equal(s.surface_temperature_c(), before)
    assert s.time_s == FRAME_S


def test_the_lag_reads_the_start_in_its_stored_form_as_the_built_state():
    """The lag's part from the state at the start, read from the solver's stored form (the slow
    modes scaled for h, the memoryless ones the last sources, the rest of the state apart) is
    the one from the state built mode by mode, K(T) c_0, to rounding (1e-12 of its size),
    including the modes integrated directly (tau = 1 / Lambda of one slow mode) and the exchange's
    last source; without the exchange and the rest, the same."""
    from lasertwin.physics.bioheat.path import PathKernel

    rng = np.random.default_rng(7)
    nx, ny, nz, k = 6, 5, 9, 6
    lam = (np.linspace(0.0, 40.0, nx)[:, None, None] + np.linspace(0.0, 30.0, ny)[None, :, None]
           + np.geomspace(20.0, 1e6, nz)[None, None, :])
    gz, ez, pz = rng.normal(size=nz), rng.normal(size=nz), rng.normal(size=nz)
    kernel = PathKernel(lam, gz, ez, pz)
    h, n = 1e-3, 10
    gain = lambda dt: -np.expm1(-lam * dt) / lam
    tau = 1.0 / float(lam[1, 2, 1])
    w = kernel.lag_weights(h, n, k, tau, gain(h), gain(n * h), gain(n * h)[:, :, :k] / gain(h)[:, :, :k])
    assert w.degenerate[0].size >= 1 and np.any(w.degenerate[2] < k)
    y, q, me, other = rng.normal(size=(nx, ny, k)), rng.normal(size=(nx, ny)), rng.normal(size=(nx, ny)), \
        rng.normal(size=(nx, ny, nz))
    for me_last, rest in ((me, other), (None, None)):
        full = np.concatenate([y, q[:, :, None] * gz[k:] + (0.0 if me_last is None else me_last[:, :, None] * ez[k:])], axis=2)
        c0 = gain(h) * full + (0.0 if rest is None else rest)
        want = kernel.initial_top(w, c0)
        got = kernel.initial_top_stored(w, y, q, me_last, rest)
        assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
        # and the modes integrated directly count: dropping their part moves it beyond rounding
        i, j, c = w.degenerate
        assert np.abs(w.direct_initial * c0[i, j, c]).max() > 1e-6 * np.abs(want).max()
