"""Tests of lasertwin.tasks.region: region geometry, the scan path under the robot's limits, the
controller's maps, the region camera, and short closed-loop region trials."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.physics.bioheat import Grid
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import GaussianBeam
from lasertwin.physics.robot import RobotConfig
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.measurement import RegionCamera
from lasertwin.control.region.scan import RingScan, ScanConfig
from lasertwin.apps.region.trial import (REGION_BENCH, RegionConfig, RegionControllerConfig, RegionTaskConfig, RegionTrial,
                                         region_grid)
from lasertwin.bench.config import BenchConfig
from lasertwin.control.region.meanlaw import RegionMeanConfig, RegionMeanLaw
from lasertwin.apps.region.cli import add_region_arguments, run_region_from_args
from lasertwin.tasks.region.metrics import goal_met, summary
from lasertwin.apps.region.pictures import write_dose_png
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile

LIMITS = RobotConfig()


# ------------------------------------------------------------------------------ region
def test_disc_geometry() -> None:
    d = Region.disc((1e-3, -2e-3), 5e-3)
    assert d.area_m2 == pytest.approx(math.pi * 25e-6)
    assert d.contains(1e-3 + 4.9e-3, -2e-3) and not d.contains(1e-3 + 5.1e-3, -2e-3)
    assert d.distance_outside_m(1e-3, -2e-3 + 8e-3) == pytest.approx(3e-3)
    assert d.distance_outside_m(1e-3, -2e-3) == 0.0
    s, th = d.polar(1e-3 + 2.5e-3, -2e-3)
    assert s == pytest.approx(0.5) and th == pytest.approx(0.0)


def test_square_polygon_geometry() -> None:
    a = 4e-3  # half side
    sq = Region.polygon([(-a, -a), (a, -a), (a, a), (-a, a)])
    assert sq.area_m2 == pytest.approx((2 * a) ** 2)
    np.testing.assert_allclose(sq.centroid_m, [0.0, 0.0], atol=1e-15)
    # R(theta) = a / max(|cos|, |sin|) for a square centred on 0
    th = np.linspace(0, 2 * np.pi, 37)
    np.testing.assert_allclose(sq.boundary_radius_m(th), a / np.maximum(np.abs(np.cos(th)), np.abs(np.sin(th))), rtol=1e-9)
    assert sq.max_radius_m == pytest.approx(a * math.sqrt(2))
    assert sq.min_radius_m == pytest.approx(a, rel=1e-4)
    assert sq.distance_outside_m(a + 1e-3, 0.0) == pytest.approx(1e-3)
    assert sq.distance_outside_m(a + 3e-3, a + 4e-3) == pytest.approx(5e-3)  # from the corner
    assert sq.contains(0.99 * a, -0.99 * a) and not sq.contains(1.01 * a, 0.0)
    # clockwise input is stored counter-clockwise, same geometry
    cw = Region.polygon([(-a, -a), (-a, a), (a, a), (a, -a)])
    assert cw.area_m2 == pytest.approx(sq.area_m2)


@pytest.mark.parametrize("make", [
    lambda: Region.disc((0.0, 0.0), 0.0),
    lambda: Region.disc((0.0, np.nan), 5e-3),
    lambda: Region.polygon([(0, 0), (1e-3, 0)]),
    # a "C" shape: not star-shaped about its centroid
    lambda: Region.polygon([(0, 0), (6e-3, 0), (6e-3, 1e-3), (1e-3, 1e-3), (1e-3, 5e-3), (6e-3, 5e-3),
                            (6e-3, 6e-3), (0, 6e-3)]),
    lambda: ScanConfig(n_rings=1),
    lambda: ScanConfig(cycle_s=0.0),
    lambda: RegionMeanConfig(spot_radius_range_m=(3e-3, 2e-3)),
    lambda: RegionMeanConfig(law="bang-bang"),
    lambda: RegionTaskConfig(margin_m=-1e-3),
    lambda: RegionTaskConfig(region="disc"),
    lambda: RegionControllerConfig(method="scan"),
    lambda: RegionConfig(bench=BenchConfig()),  # not the moving-beam step
    lambda: RegionConfig(bench=replace(REGION_BENCH, fidelity="fast")),
    lambda: RegionConfig(task=RegionControllerConfig()),
])
def test_bad_configuration_raises(make) -> None:  # noqa: ANN001
    with pytest.raises(ParameterError):
        make()


# -------------------------------------------------------------------------------- scan
def _sample_path(scan: RingScan, t_end: float, h: float = 1e-3, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, points and ring indices, sampled forward in time (the plan keeps ~1 s of past)."""
    t = np.arange(t0, t_end, h)
    pts, rings = [], []
    for x in t:
        pts.append(scan.point_m(float(x)))
        rings.append(scan.polar_at(float(x))[2])
    return t, np.array(pts), np.array(rings)


@pytest.mark.parametrize("region", [Region.disc((0.0, 0.0), 5e-3),
                                    Region.polygon([(-4e-3, -3e-3), (5e-3, -3e-3), (4e-3, 4e-3), (-3e-3, 4e-3)])],
                         ids=["disc", "quadrilateral"])
def test_scan_path_respects_the_robot_limits_and_stays_inside(region: Region) -> None:
    scan = RingScan(region, ScanConfig(), LIMITS.max_accel_m_per_s2, LIMITS.max_speed_m_per_s)
    t, p, ring = _sample_path(scan, 3.0)
    v = np.diff(p, axis=0) / 1e-3
    a = np.diff(v, axis=0) / 1e-3
    assert np.hypot(*v.T).max() <= LIMITS.max_speed_m_per_s
    if region.kind == "disc":  # polygon rings have corners: the robot's limiter takes those
        assert np.hypot(*a.T).max() <= LIMITS.max_accel_m_per_s2
    # inside the region, or on the guard ring: |rim_inset_m| beyond the boundary where it is
    # nearest the centroid, scaled with R(theta) elsewhere
    beyond = -ScanConfig().rim_inset_m * region.max_radius_m / region.min_radius_m
    assert np.all(region.distance_outside_m(p[:, 0], p[:, 1]) <= beyond + 1e-9)
    # every ring is visited
    assert set(ring.tolist()) >= set(range(scan.n_rings))


def test_dwell_shares_set_the_time_on_each_ring() -> None:
    region = Region.disc((0.0, 0.0), 5e-3)
    cfg = ScanConfig(n_rings=3, cycle_s=1.5, transition_s=0.05)
    scan = RingScan(region, cfg, LIMITS.max_accel_m_per_s2, LIMITS.max_speed_m_per_s)
    shares = np.array([0.1, 0.3, 0.6])
    scan.set_dwell(shares)
    t, _, ring = _sample_path(scan, cfg.spin_up_s + 15.0, t0=cfg.spin_up_s)  # ten cycles after the spin-up
    on = np.array([np.count_nonzero(ring == j) for j in range(3)], dtype=float)
    # per cycle: 4 transfers (0, 1, 2, 1, back to 0), the rest of the 1.5 s split by the shares
    np.testing.assert_allclose(on / on.sum(), shares, atol=0.01)
    tr = scan.cycle_transfer_s()
    assert tr >= 4 * 0.05
    assert np.count_nonzero(ring == -1) * 1e-3 == pytest.approx(10 * tr, rel=0.02)


# -------------------------------------------------------------------------- controller
@pytest.fixture(scope="module")
def small_setup():
    region = Region.disc((0.0, 0.0), 3e-3)
    grid = region_grid(region, 2e-3, cell_m=4e-4)
    scan = RingScan(region, ScanConfig(), LIMITS.max_accel_m_per_s2, LIMITS.max_speed_m_per_s)
    ctrl = RegionMeanLaw(RegionMeanConfig(spot_radius_range_m=(0.5e-3, 5e-3)), scan, GaussianBeam(), grid, (0.01, 0.548))
    return region, grid, scan, ctrl


def test_in_region_fraction_against_the_centred_gaussian(small_setup) -> None:
    region, grid, scan, ctrl = small_setup
    eta = ctrl.eta_of_w()
    # the guard ring sits beyond the boundary: a wider spot first puts more of it inside, then
    # every ring spills more as the spot widens
    k0 = int(np.argmax(eta))
    assert np.all(np.diff(eta[k0:]) < 0) and k0 < eta.size - 5
    # A Gaussian of 1/e^2 radius w centred in a disc of radius R puts 1 - exp(-2 R^2 / w^2) inside.
    # On a ring at radius rho it puts less; the centre ring (rho = s_0 R) is bounded by the
    # centred form with R - rho and R + rho.
    rho = scan.s_rings[0] * region.radius_m
    for k in (0, 10, 23):
        w = ctrl.w_table[k]
        lo = 1 - math.exp(-2 * (region.radius_m - rho) ** 2 / w**2)
        hi = 1 - math.exp(-2 * region.radius_m ** 2 / w**2)
        assert lo - 0.01 <= ctrl.eta[0, k] <= hi + 0.005


def test_spot_radius_delivers_the_requested_irradiance(small_setup) -> None:
    region, grid, scan, ctrl = small_setup
    lim = ctrl.limits()
    eta = ctrl.eta_of_w()
    for frac in (0.2, 0.5, 0.8):
        want = lim.low_w_per_m2 + frac * (lim.high_w_per_m2 - lim.low_w_per_m2)
        w = ctrl.radius_for_fraction(want * ctrl.area_m2 / ctrl.p_t)
        got = float(np.interp(w, ctrl.w_table, eta)) * ctrl.p_t / ctrl.area_m2
        assert got == pytest.approx(want, rel=1e-6)
    # and d_f gives that radius through Eq. 2
    w = 2.5e-3
    d = ctrl.distance_for_radius_m(w)
    assert float(GaussianBeam().radius_m(d)) == pytest.approx(w, rel=1e-9)


def test_region_camera_statistics_on_a_known_image() -> None:
    region = Region.disc((0.0, 0.0), 3e-3)
    yy, xx = np.meshgrid(np.linspace(-5e-3, 5e-3, 41), np.linspace(-5e-3, 5e-3, 41), indexing="ij")
    plane = np.stack([xx, yy], axis=-1)
    edges = np.array([0.0, 0.4, 0.8, 1.0])
    cam = RegionCamera(region, edges, plane, np.ones(xx.shape, bool), 1e-3)
    r = np.hypot(xx, yy)
    image = 40.0 + 1e3 * r  # a cone: known annulus means
    m = cam.measure(image, 1.0)
    inside = r <= 3e-3
    assert m.mean_c == pytest.approx(image[inside].mean())
    assert m.sd_c == pytest.approx(image[inside].std())
    ring1 = inside & (r / 3e-3 >= 0.4) & (r / 3e-3 < 0.8)
    assert m.band_mean_c[1] == pytest.approx(image[ring1].mean())
    assert m.outside_margin_max_c == pytest.approx(image[r > 4e-3].max())


# ------------------------------------------------------------------------ closed loop
@pytest.fixture(scope="module")
def short_trial():
    region = Region.disc((0.0, 0.0), 3e-3)
    cfg = RegionConfig(bench=replace(REGION_BENCH, specimen=get_tissue("gelatin"), grid=region_grid(region, 2e-3, cell_m=4e-4)),
                       task=RegionTaskConfig(region=region, profile=Profile(target_c=40.0, ramp_s=2.0, hold_s=4.0),
                                             snapshot_period_s=1.0),
                       controller=RegionControllerConfig(method="ring"))
    trial = RegionTrial(cfg)
    return trial, trial.run()


def test_short_trial_conserves_energy_and_follows_the_path(short_trial) -> None:
    trial, res = short_trial
    assert res.status == "ok"
    n = len(res.series["time_s"])
    assert n == 600
    # the laser is on from t = 0 at constant power: what entered the block is P (1 - R) t times
    # the absorbed fraction (the spot never leaves the grid)
    led = trial.solver.energy
    expected = trial.controller.inner.p_t * 6.0 * trial.solver.absorbed_fraction
    assert led.absorbed_j == pytest.approx(expected, rel=5e-3)
    assert abs(led.residual_j) < 1e-6 * led.absorbed_j
    # the measured spot follows the commanded path (lag of the 20 Hz servos; measured 0.37 mm
    # at the guard ring's transfers)
    assert res.metrics["path_tracking_error_max_m"] < 5e-4
    assert np.all(np.isfinite(res.series["mean_true_c"]))
    # the solver sub-divided the steps: the spot moves more than a quarter radius per tick
    assert np.nanmax(res.series["substeps"]) >= 2


def test_short_trial_tracks_the_mean_and_writes_its_outputs(short_trial, tmp_path) -> None:
    trial, res = short_trial
    s = res.series
    last = s["time_s"] > 4.0
    # the default laser has the power for a 6 mm disc of gelatin at 40 degC: over the last 2 s
    # the region mean averages within 1 K of r and stays within 3 K (the scan cycle and the
    # defocus loop make it ripple by ~+-2 K; measured RMSE ~1.2 K)
    err = s["mean_true_c"][last] - s["reference_c"][last]
    assert abs(float(np.mean(err))) < 1.0
    assert np.max(np.abs(err)) < 3.0
    assert res.cem43_surface_min.shape == trial.solver.grid.shape[:2]
    assert res.cem43_depth_min.shape == (res.depth_x_m.size, res.depth_z_m.size)
    assert np.all(res.cem43_surface_min >= 0) and np.all(res.omega_depth >= 0)
    # dose in depth falls with depth under the region
    i = int(np.argmin(np.abs(res.depth_x_m)))
    assert res.cem43_depth_min[i, 0] >= res.cem43_depth_min[i, -1]
    out = summary(res)
    out["goal"] = goal_met(res.metrics)
    json.dumps(out)
    png = write_dose_png(res, tmp_path / "dose.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_runs_a_tiny_study(tmp_path) -> None:
    parser = argparse.ArgumentParser()
    add_region_arguments(parser)
    args = parser.parse_args(["--tissue", "bone", "--radius-mm", "2", "--ramp", "0.5", "--hold", "0.5",
                              "--target", "30", "--method", "ring", "--out", str(tmp_path)])
    assert run_region_from_args(args) == 0
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["trials"][0]["tissue"] == "bone"
    assert (tmp_path / "dose_ring_bone_0_0.88W.png").is_file()
    assert data["trials"][0]["method"] == "ring"


def test_the_interlock_watches_a_window_covering_every_point_the_beam_can_heat():
    # The hottest surface point lies within the beam's track (each tick's field falls off from
    # its spot's centre); the track lies within the scan's largest allowed ring (1.5 R) plus the
    # interlock's spot-off-target limit.  The region bench's interlock reads the hottest pixel of
    # the camera's 96 px window, which must hold that whole circle.
    from lasertwin.bench.signals import Command

    trial = RegionTrial(RegionConfig())
    bench = trial.bench
    assert bench.config.safety.watch == "hottest"
    obs = bench.reset(Command(0.1))
    while obs.frame is None:
        obs = bench.step(Command(0.1))
    frame = obs.frame
    assert frame.image_c.shape == (96, 96) and frame.on_specimen.all()
    d = frame.plane_xy_m - np.asarray(bench.aim_xy_m)
    edge = np.concatenate([d[0], d[-1], d[:, 0], d[:, -1]])
    reach = 1.5 * trial.config.task.region.max_radius_m + bench.config.safety.max_spot_offset_m
    assert np.hypot(*edge.T).min() > reach + 1e-3  # 11.5 mm against 8.5 mm and three 0.33 mm pixels
