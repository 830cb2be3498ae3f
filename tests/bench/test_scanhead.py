"""The scanner on the bench: a frame's sub-stepped heat against its limits (a still spot is
today's step bit for bit, the energy is int P dt, the ledger closes, the sub-stepping converges
at its stated order), the camera's sub-step lag (a 100 Hz orbit looks still at 100 fps, a 101 Hz
one beats at 1 Hz), the frame in one modal update against the frame sub-step by sub-step (the
state to rounding, the lag within the per-sub-step filter's error; the exchange with the room and
a watchdog trip keep the per-sub-step path), and the mirrors' watchdog (a stuck mirror: light off
within the stated time, the interlock latched)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.bench.scanhead import ScanHead
from lasertwin.bench.signals import Command, ScanReference
from lasertwin.exceptions import ParameterError
from lasertwin.physics.bioheat import BioheatSolver
from lasertwin.physics.faults import FaultConfig, FaultInjector
from lasertwin.physics.layout import TissuePlane
from lasertwin.physics.optics import CellEdges, GaussianBeam
from lasertwin.physics.safety import Interlock, SafetyConfig
from lasertwin.physics.scanner import REASON, ScannerConfig, deflected_poses, mirror_angles_rad
from lasertwin.physics.tissue import get_tissue

DT = 0.01
PLANE = TissuePlane(np.zeros(3), np.eye(3))
DOWN = np.diag([1.0, -1.0, -1.0])
TIP = np.array([0.0, 0.0, 0.02])
BEAM = GaussianBeam()


def _rig(scanner=ScannerConfig(), faults=FaultConfig(), tau_s=0.0):
    solver = BioheatSolver(get_tissue("gelatin"))
    g = solver.grid
    head = ScanHead(scanner, BEAM, PLANE, CellEdges(g.x_edges_m, g.y_edges_m), DT, tau_s)
    return solver, head, FaultInjector(faults, np.random.default_rng(0)), Interlock(SafetyConfig())


def _orbit(k, n, f_hz=100.0, radius_m=2e-3):
    t = (k + np.arange(n) / n) * DT
    return ScanReference(radius_m * np.stack([np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t)], axis=1))


def test_a_still_scanner_is_todays_step_bit_for_bit():
    solver, head, faults, lock = _rig()
    ref = BioheatSolver(get_tissue("gelatin"))
    q = BEAM.footprint(TIP, DOWN, PLANE).cell_average_on(head.edges)
    for k in range(3):
        head.frame(solver, k * DT, TIP, DOWN, ScanReference(np.zeros((1, 2))), 1.0, 1.0, faults, lock)
        ref.step(DT, q)
    assert np.array_equal(solver.surface_temperature_c(), ref.surface_temperature_c())


def test_energy_is_int_p_dt_and_the_ledger_closes():
    solver, head, faults, lock = _rig()
    n = 40
    fractions = np.where(np.arange(n) % 4 == 0, 0.0, 0.75)  # a gated pattern
    expected = 0.0
    for k in range(3):
        reference = ScanReference(_orbit(k, n).offsets_m, fractions)
        head.frame(solver, k * DT, TIP, DOWN, reference, 1.0, 1.0, faults, lock)
        s = head.samples_rad
        m = (s.shape[1] - 1) // n
        p, r = deflected_poses(TIP, DOWN, s[0, ::m], s[1, ::m], head.config)
        power = np.array([BEAM.footprint(p[i], r[i], PLANE).transmitted_power_w for i in range(n + 1)])
        expected += float(np.sum(DT / n * fractions * 0.5 * (power[:-1] + power[1:])))
    led = solver.energy
    # the tilted spots' Gauss-Legendre panels hold each cell to ~1e-9 of the peak: ~1e-7 of the power
    assert led.absorbed_j / solver.absorbed_fraction == pytest.approx(expected, rel=1e-6)
    assert expected == pytest.approx(3 * DT * 0.75 * 0.75 * BEAM.power_w, rel=0.05)  # ~ P t, less Fresnel
    assert abs(led.residual_j) <= 1e-9 * led.absorbed_j


def test_the_sub_stepping_converges_at_second_order():
    """One frame of a 100 Hz, 2 mm orbit (20 samples) with 1, 2, 4, 8 heat sub-steps per sample:
    successive differences of the surface shrink at least ~4x per halving (the trapezoid's second
    order; a pulse the spot has fully passed over converges faster once h resolves it, as the
    trapezoid rule does on a smooth pulse, so the order can only rise with finer steps)."""
    surfaces = []
    for per in (1, 2, 4, 8):
        solver, head, faults, lock = _rig(ScannerConfig(substeps_per_sample=per, spot_model="circular"))
        head.frame(solver, 0.0, TIP, DOWN, _orbit(0, 20), 1.0, 1.0, faults, lock)
        surfaces.append(solver.surface_temperature_c())
    diffs = [float(np.abs(a - b).max()) for a, b in zip(surfaces, surfaces[1:])]
    orders = [math.log2(a / b) for a, b in zip(diffs, diffs[1:])]
    assert all(p > 1.8 for p in orders), (diffs, orders)
    assert diffs[-1] < 0.1 * float(surfaces[-1].max() - 20.0)


def _opposite_pixels(f_hz, frames=105, n=10):
    """What the camera's pixels read (the sub-step lagged scene, tau 10 ms) at the two points of
    the orbit's x diameter, their difference once a frame: the orbit's symmetric build-up cancels."""
    solver, head, faults, lock = _rig(ScannerConfig(spot_model="circular"), tau_s=0.010)
    g = solver.grid
    i0, i1 = np.argmin(np.abs(g.x_centres_m - 2e-3)), np.argmin(np.abs(g.x_centres_m + 2e-3))
    j = np.argmin(np.abs(g.y_centres_m))
    head.scene(solver.surface_temperature_c())
    out = []
    for k in range(frames):
        head.frame(solver, k * DT, TIP, DOWN, _orbit(k, n, f_hz), 1.0, 1.0, faults, lock)
        scene = head.scene(solver.surface_temperature_c())
        out.append(scene[i0, j] - scene[i1, j])
    return np.array(out)


def test_an_orbit_at_the_frame_rate_looks_still_and_one_hertz_off_beats():
    """A 100 Hz orbit is sampled at the same phase every frame: past its thermal transient the
    camera sees it still.  At 101 Hz the phase slips 3.6 deg a frame: the camera sees the spot
    creep round at 1 Hz (the beat), found here as the best-fitting frequency of the difference."""
    still = _opposite_pixels(100.0)
    beat = _opposite_pixels(101.0)
    k = np.arange(10, still.size)
    d = (beat - still)[10:]
    fits = []
    for f in np.arange(0.5, 2.0001, 0.05):
        a = np.stack([np.ones(k.size), np.cos(2 * np.pi * f * k * DT), np.sin(2 * np.pi * f * k * DT)], axis=1)
        c, res, _, _ = np.linalg.lstsq(a, d, rcond=None)
        fits.append((float(res[0]), f, math.hypot(c[1], c[2])))
    _, f_best, amplitude = min(fits)
    assert abs(f_best - 1.0) <= 0.1, fits
    assert amplitude > 0.3  # K
    assert np.abs(np.diff(still[30:])).max() < 0.02 * amplitude  # still: < 2 % of the beat a frame


class _Spy:
    """The solver, counting its step_path calls; ``corrections``: say it has explicit corrections,
    which makes the scan head step every sub-step (the per-sub-step path, for comparison)."""

    def __init__(self, solver, corrections=False):
        self._solver, self.paths = solver, 0
        self.explicit_corrections = corrections or solver.explicit_corrections

    def step_path(self, *args):
        self.paths += 1
        return self._solver.step_path(*args)

    def __getattr__(self, name):
        return getattr(self._solver, name)


@pytest.mark.parametrize("spot_model", ["circular", "footprint"])
def test_a_frame_in_one_update_is_the_frame_sub_step_by_sub_step(spot_model):
    """Four frames of a 100 Hz orbit, 16 samples x 2 sub-steps, the detector lag on (10 ms): one
    modal update a frame gives the per-sub-step frames' state and ledger to 1e-12 of the rise
    (rounding), and the lagged reading within the per-sub-step filter's own second-order error
    (0.3 % of the rise at 10 sub-steps a frame, tests/physics/test_bioheat_path.py): 1 %."""
    cfg = ScannerConfig(spot_model=spot_model, substeps_per_sample=2)
    runs = []
    for corrections in (False, True):
        solver, head, faults, lock = _rig(cfg, tau_s=0.010)
        spy = _Spy(solver, corrections)
        head.scene(solver.surface_temperature_c())
        for k in range(4):
            head.frame(spy, k * DT, TIP, DOWN, _orbit(k, 16), 1.0, 1.0, faults, lock)
        runs.append((solver, head.scene(solver.surface_temperature_c()), spy.paths))
    (fast, seen_fast, paths), (slow, seen_slow, none) = runs
    assert (paths, none) == (4, 0)
    rise = float(slow.surface_temperature_c().max() - 20.0)
    assert rise > 20.0
    assert np.abs(fast.temperature_c() - slow.temperature_c()).max() <= 1e-12 * rise
    led_f, led_s = fast.energy, slow.energy
    assert led_f.absorbed_j == pytest.approx(led_s.absorbed_j, rel=1e-12)
    assert abs(led_f.residual_j) <= 1e-12 * led_f.absorbed_j
    assert np.abs(seen_fast - seen_slow).max() <= 0.01 * rise


def test_a_solver_with_the_exchange_is_stepped_sub_step_by_sub_step():
    """With the room's exchange on (evaporation, the air's fluctuation) a frame is n solver steps:
    one update would hold the evaporation's sink where the spot was at the frame's start."""
    from lasertwin.physics.air import AirConfig
    from lasertwin.physics.evaporation import EvaporationConfig
    from lasertwin.physics.exchange import exchange_parameters

    solver, head, faults, lock = _rig(ScannerConfig(spot_model="circular"))
    solver.set_exchange(exchange_parameters(EvaporationConfig(enabled=True), AirConfig(h_rms_w_per_m2_k=4.0), 1.0, 20.0))
    spy = _Spy(solver)
    assert spy.explicit_corrections
    head.frame(spy, 0.0, TIP, DOWN, _orbit(0, 8), 1.0, 1.0, faults, lock)
    assert spy.paths == 0 and solver.energy.lost_j["evaporation"] > 0.0


def test_the_watchdog_stops_a_stuck_mirror_within_the_stated_time():
    start = 0.0153
    cfg = ScannerConfig()
    solver, head, faults, lock = _rig(cfg, FaultConfig(mirror_stuck_start_s=start, mirror_stuck_axis="both"))
    n = 50
    absorbed, paths = [0.0], []
    spy = _Spy(solver)
    for k in range(3):
        head.frame(spy, k * DT, TIP, DOWN, _orbit(k, n), 1.0, 1.0, faults, lock)
        absorbed.append(solver.energy.absorbed_j)
        paths.append(spy.paths)
    assert lock.tripped and lock.event.reason == REASON
    assert paths == [1, 1, 2]  # the frame of the trip goes sub-step by sub-step, the others in one update
    # the stated bound: the nominal angle leaves the stuck one by the tolerance at the orbit's
    # angular speed (the slower axis at worst sees 1/sqrt 2 of it), then the hold, then a sample
    amplitude = float(np.abs(head.references_rad).max())
    speed = 2 * np.pi * 100.0 * amplitude / math.sqrt(2)
    bound = cfg.watchdog_tolerance_rad / speed + cfg.watchdog_hold_s + cfg.servo_step_s
    delay = head.trip_time_s - start
    assert 0 < delay <= bound
    # light stopped at the trip: frame 2's energy is P t up to the trip, frame 3 gets none
    p_t = BEAM.footprint(TIP, DOWN, PLANE).transmitted_power_w * solver.absorbed_fraction
    assert absorbed[2] - absorbed[1] == pytest.approx(p_t * (head.trip_time_s - DT), rel=0.02)
    assert absorbed[3] == absorbed[2]
    assert 20.0 < head.surface_max_at_trip_c < 100.0


def test_the_full_bench_closes_the_shutter_on_a_stuck_mirror():
    """Through the bench's interlock: the watchdog's trip latches it, the gate closes the shutter
    at the next tick, the event names the watchdog, and the ledger still closes."""
    from lasertwin.bench.config import BenchConfig
    from lasertwin.bench.full import Bench

    start = 0.0303
    cfg = BenchConfig(scanner=ScannerConfig(spot_model="circular"),
                      faults=FaultConfig(mirror_stuck_start_s=start, mirror_stuck_axis="both"))
    bench = Bench(cfg)
    plain = Bench(BenchConfig(robot=cfg.robot), robot=bench.robot)
    plain.reset(Command(d_f_m=0.02))
    with pytest.raises(ParameterError, match="scan"):  # a reference needs a scanner
        plain.step(Command(d_f_m=0.02, scan=_orbit(0, 4)))
    bench = Bench(cfg, robot=bench.robot)
    bench.reset(Command(d_f_m=0.02))
    on = []
    for k in range(6):
        on.append(bench.step(Command(d_f_m=0.02, scan=_orbit(k, 20))).laser_on)
    event = bench.interlock.event
    assert event is not None and event.reason == REASON
    assert 0.0 < event.time_s - start < 1e-3
    assert on == [True, True, True, True, False, False]  # tripped in tick 3, the shutter shut at tick 4
    led = bench.energy
    assert abs(led.residual_j) <= 1e-9 * led.absorbed_j


def test_a_fast_bench_refuses_a_scanner_and_a_reference_needs_a_scanner():
    from lasertwin.bench.config import BenchConfig

    with pytest.raises(ParameterError, match="scanner"):
        BenchConfig(fidelity="fast", scanner=ScannerConfig())
    with pytest.raises(ParameterError, match="power_fractions"):
        ScanReference(np.zeros((3, 2)), np.array([0.0, 1.5, 1.0]))
    with pytest.raises(ParameterError, match="scan"):
        Command(d_f_m=0.02, scan=np.zeros((3, 2)))


def test_the_linear_hold_draws_the_chord_a_still_head_is_unchanged_and_zero_is_the_staircase():
    """On the bench, a 100 Hz orbit of 2 mm sampled 16 times a frame: with the linear hold (each
    sample the orbit at its part's end) the mirrors are on the orbit's angles, lagging by the
    servo's delay 2 zeta / w_n, within the chord's sag A (w T_s)^2 / 8 plus the second-order
    residual and half a servo step (tests/physics/test_scanner.py proves that bound on the servo
    alone); the default zero-order hold leaves the staircase's error, beyond that bound.  A still
    reference the mirrors already rest on gives the same mirrors and heat under either hold."""
    n, f = 16, 100.0
    w = 2 * np.pi * f
    ts = DT / n
    lead = 2 * ScannerConfig().x_axis.damping_ratio / ScannerConfig().x_axis.omega_n_rad_per_s
    errors = {}
    for hold, at in (("linear", 1.0), ("zero", 0.5)):
        solver, head, faults, lock = _rig(ScannerConfig(reference_hold=hold, spot_model="circular"))
        for k in range(4):
            t = k * DT + (np.arange(n) + at) * ts
            ref = ScanReference(2e-3 * np.stack([np.cos(w * t), np.sin(w * t)], axis=1))
            head.frame(solver, k * DT, TIP, DOWN, ref, 1.0, 1.0, faults, lock)
        m = head.samples_rad.shape[1] - 1
        tt = 3 * DT + np.arange(m + 1) * (DT / m) - lead
        wanted = ScanReference(2e-3 * np.stack([np.cos(w * tt), np.sin(w * tt)], axis=1)).offsets_m
        want = mirror_angles_rad(TIP, DOWN, wanted, head.config, PLANE, clip=True)
        errors[hold] = float(np.abs(head.samples_rad.T - want).max())
        amp = float(np.abs(want).max())
        bound = amp * ((w * ts) ** 2 / 8 + 6e-4 + 0.5 * w * DT / m)
    assert errors["linear"] <= bound < errors["zero"], (errors, bound)
    heats = []
    for hold in ("zero", "linear"):
        solver, head, faults, lock = _rig(ScannerConfig(reference_hold=hold, spot_model="circular"))
        head.frame(solver, 0.0, TIP, DOWN, ScanReference(np.zeros((n, 2))), 1.0, 1.0, faults, lock)
        heats.append((solver.surface_temperature_c(), head.samples_rad.copy()))
    assert np.array_equal(heats[0][1], heats[1][1]) and np.array_equal(heats[0][0], heats[1][0])
