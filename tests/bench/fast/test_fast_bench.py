"""The fast fidelity level: its reduced camera against the full camera, its refusals, and a short
trial against the full level (experiments/fast_vs_full.py runs the 20 study trials)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lasertwin.bench.fast.axisym import AxisymGrid, RadialSampler
from lasertwin.bench.config import BenchConfig
from lasertwin.physics.bioheat import Boundary, Face, Grid
from lasertwin.physics.camera import CameraConfig, ThermalCamera, peak_temperature, surface_laplacian
from lasertwin.exceptions import ParameterError
from lasertwin.bench.fast.bench import FastBench
from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.layout import camera_pose, default_tissue_plane
from lasertwin.bench.fast.camera import ReducedCamera
from lasertwin.physics.robot import RobotConfig
from lasertwin.bench.signals import Command
from lasertwin.tasks.spot import Profile
from lasertwin.apps.trial import SpotTaskConfig, TrialConfig, run_trial


def test_reduced_camera_is_the_full_camera_on_its_stencil() -> None:
    """The same axisymmetric scene (a 29 K, 4 mm Gaussian) through both cameras with the same
    seed and 15 % drops: the same frames dropped, the same noise, and T_peak and the Laplacian
    within what the two scene interpolations and a quantisation step can differ by."""
    grid = Grid.default()
    rings = AxisymGrid.from_grid(grid)
    field = lambda r: 21.0 + 29.0 * np.exp(-2.0 * r**2 / 4e-3**2)  # noqa: E731
    ring_c = field(rings.r_centres_m)
    # the 3-D scene: the ring field as the camera would read it at the 3-D cells' centres
    xx, yy = np.meshgrid(grid.x_centres_m, grid.y_centres_m, indexing="ij")
    surface = RadialSampler(rings, np.hypot(xx, yy).ravel())(ring_c).reshape(xx.shape)
    cfg = CameraConfig(drop_probability=0.15)
    pos, rot = camera_pose()
    plane = default_tissue_plane()
    spot = np.zeros(2)
    full = ThermalCamera(cfg, pos, rot, plane, grid.x_centres_m, grid.y_centres_m, np.random.default_rng(7), 0.97)
    red = ReducedCamera(cfg, pos, rot, plane, grid.x_centres_m, grid.y_centres_m, np.random.default_rng(7), 0.97,
                        rings=rings, axis_xy_m=spot, spot_xy_m=spot)
    dropped = 0
    for k in range(60):
        a = full.expose(0.01 * k, surface, spot_xy_m=spot)
        b = red.expose(0.01 * k, ring_c)
        assert (a is None) == (b is None), k
        if a is None:
            dropped += 1
            continue
        r0, c0 = b.row0 - a.row0, b.col0 - a.col0
        crop = a.image_c[r0:r0 + b.shape[0], c0:c0 + b.shape[1]]
        assert np.max(np.abs(crop - b.image_c)) <= 0.0101  # one quantisation step at most
        assert (b.exposure_time_s, b.arrival_time_s) == (a.exposure_time_s, a.arrival_time_s)
        assert peak_temperature(b, spot, red) == pytest.approx(peak_temperature(a, spot, full), abs=0.01)
        assert surface_laplacian(b, spot, red) == pytest.approx(surface_laplacian(a, spot, full), rel=0.02)
    assert 3 <= dropped <= 18


@pytest.mark.parametrize(
    "change, name",
    [
        (dict(moving_beam=True), "moving_beam"),
        (dict(aim_xy_m=(1e-3, 0.0)), "aim_xy_m"),
        (dict(robot=RobotConfig(target_xy_m=(0.51, 0.0))), "target_xy_m"),
        (dict(faults=FaultConfig(push_start_s=1.0, push_s=0.3, push_force_n=(30.0, 0.0, 0.0))), "push_force_n"),
        (dict(boundary=Boundary(x_min=Face.insulated())), "boundary"),
        (dict(fidelity="full"), "fidelity"),
    ],
)
def test_refuses_what_it_cannot_represent(change: dict, name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        FastBench(replace(BenchConfig(fidelity="fast"), **change)).reset(Command(0.1))


def test_refuses_lateral_commands_and_keeps_its_state() -> None:
    bench = FastBench(BenchConfig(fidelity="fast"))
    with pytest.raises(ParameterError, match="tip_xy_m"):
        bench.reset(Command(0.1, tip_xy_m=(0.0, 0.0)))
    bench.reset(Command(0.1))
    bench.step(Command(0.1))
    before = (bench.time_s, bench.solver.time_s, bench.robot.focus_distance_m())
    with pytest.raises(ParameterError, match="tip_xy_m"):
        bench.step(Command(0.1, tip_xy_m=(1e-3, 0.0)))
    assert (bench.time_s, bench.solver.time_s, bench.robot.focus_distance_m()) == before


def test_short_trial_matches_the_full_level() -> None:
    """A 4 s trial (2 s ramp to 50 degC, 2 s hold) of the study's first liver specimen at both
    levels with the same seed: the fast level's tolerances (measured RMSE 0.05 K, max true 0.1 K, d_f
    1 mm RMS) with room to spare, and the fast level's energy ledger closes."""
    from lasertwin.apps.study import StudyConfig, plan_trials

    cfg = next(s.config for s in plan_trials(StudyConfig(tissues=("liver",), trials=1)))
    cfg = replace(cfg, task=SpotTaskConfig(Profile(ramp_s=2.0, hold_s=2.0)))
    full = run_trial(cfg)
    fast = run_trial(replace(cfg, bench=replace(cfg.bench, fidelity="fast")))
    assert full.status == fast.status == "ok"
    assert abs(full.metrics["rmse_measured_k"] - fast.metrics["rmse_measured_k"]) <= 0.05
    assert abs(full.metrics["max_true_c"] - fast.metrics["max_true_c"]) <= 0.1
    d = full.series["d_f_actual_m"] - fast.series["d_f_actual_m"]
    assert np.sqrt(np.mean(d**2)) <= 1e-3
    led = fast.energy
    assert abs(led.residual_j) <= 1e-9 * led.absorbed_j


def test_trial_config_fast_runs_through_the_runner() -> None:
    cfg = TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(Profile(ramp_s=1.0, hold_s=1.0)))
    res = run_trial(cfg, snapshot_period_s=1.0)
    assert res.status == "ok" and np.all(np.isnan(res.series["q1"]))
    assert np.isfinite(res.metrics["rmse_measured_k"])
    snap = res.snapshots[-1]  # pictures: the 3-D grid's surface and section, a picture frame
    grid = Grid.default()
    assert snap.surface_c.shape == grid.shape[:2] and snap.section_c.shape == (grid.shape[0], grid.shape[2])
    assert snap.frame is not None and snap.frame.image_c.dtype == np.float32
    k = int(round(snap.time_s / 0.01))
    assert snap.surface_c.max() == pytest.approx(res.series["t_true_c"][k], abs=0.05)


def _move_truths(bench, d0=0.1, d1=0.4, ticks=140):
    """(observation d_f, truth) pairs of a bench stepped from rest at ``d0`` toward ``d1``."""
    bench.reset(Command(d0))
    out = []
    for _ in range(ticks):
        obs = bench.step(Command(d1))
        out.append((obs.d_f_m, bench.last_truth, bench.robot.focus_reference_m))
    return out


def test_the_observed_d_f_is_the_simulated_pose_lagging_the_command_during_a_move() -> None:
    from lasertwin.bench.fast.arm import SERVO_LAG_S

    bench = FastBench(BenchConfig(fidelity="fast", safety=replace(BenchConfig().safety, enabled=False)))
    rows = _move_truths(bench)
    for obs_d, truth, _ in rows:
        assert obs_d == truth.d_f_actual_m  # what the observation shows is the measured pose
    cruise = rows[30:60]  # 0.3 m/s, mid-move
    assert all(abs(t.d_f_command_m - t.d_f_actual_m) > 0.02 for _, t, _ in cruise)  # far from the command
    behind = [ref - t.d_f_actual_m for _, t, ref in cruise]
    assert np.median(behind) == pytest.approx(SERVO_LAG_S * 0.3, rel=0.02)
    assert rows[-1][1].d_f_actual_m == pytest.approx(0.4, abs=1e-6)  # and it arrives
