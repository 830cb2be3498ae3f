"""Tests of lasertwin.control.region.scan beyond the ring scan's defaults (tests/apps/region/test_region_trial.py): one ring is a
circle at a constant rate reached from rest, and every part of the path keeps the share of the
robot's acceleration it is given."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.tasks.region.geometry import Region
from lasertwin.control.region.scan import RingScan, ScanConfig

A_MAX, V_MAX = 2.4, 0.3
DISC = Region.disc((0.0, 0.0), 5e-3)


def _path(scan: RingScan, t0: float, t1: float, h: float = 1e-3) -> np.ndarray:
    return np.array([scan.point_m(float(t)) for t in np.arange(t0, t1, h)])


def _accel(p: np.ndarray, h: float = 1e-3) -> np.ndarray:
    return np.hypot(*(np.diff(p, 2, axis=0) / h**2).T)


def test_one_ring_is_a_circle_at_the_turning_limit() -> None:
    cfg = ScanConfig(ring_s=(1.3,), accel_fraction=0.6, cycle_s=0.8)
    scan = RingScan(DISC, cfg, A_MAX, V_MAX)
    p = _path(scan, cfg.spin_up_s, cfg.spin_up_s + 1.0)
    r = np.hypot(p[:, 0], p[:, 1])
    np.testing.assert_allclose(r, 1.3 * 5e-3, rtol=1e-12)
    # uniform circular motion: centripetal a = v^2 / r = accel_fraction * a_max (the turning
    # limit binds here: sqrt(a r) < 0.9 v_max and < 6 turns per second)
    a = _accel(p)
    np.testing.assert_allclose(a, 0.6 * A_MAX, rtol=1e-4)
    assert scan.time_shares().tolist() == [1.0]
    # the cycle of one ring is a whole number of turns
    turn = 2 * math.pi / scan.omega_for(1.3)
    assert scan.period_s / turn == pytest.approx(round(scan.period_s / turn), abs=1e-12)
    assert abs(scan.period_s - cfg.cycle_s) <= turn / 2


def test_the_path_starts_at_rest_and_spins_up_within_the_limit() -> None:
    cfg = ScanConfig(ring_s=(1.3,), spin_up_s=0.3)
    scan = RingScan(DISC, cfg, A_MAX, V_MAX)
    v0 = scan.velocity_m_per_s(0.0, h=1e-6)
    assert float(np.hypot(*v0)) < 1e-3 * 0.1  # a rest start (the spin-up's rate rises as t^2)
    p = _path(scan, 0.0, 0.5)
    assert _accel(p).max() <= A_MAX


@pytest.mark.parametrize("fraction", [0.5, 0.8])
def test_transfers_keep_their_share_of_the_acceleration(fraction: float) -> None:
    cfg = ScanConfig(ring_s=(0.3, 0.65, 1.0), transfer_accel_fraction=fraction, accel_fraction=0.4, cycle_s=1.0)
    scan = RingScan(DISC, cfg, A_MAX, V_MAX)
    p = _path(scan, cfg.spin_up_s, cfg.spin_up_s + 1.2)  # a cycle and a fifth
    # rings turn at 0.4 a_max; the transfers at most ``fraction`` of it (checked on the largest
    # radius, where the centripetal part is largest, so it holds on the rings within)
    assert _accel(p).max() <= fraction * A_MAX * (1 + 1e-3)


def test_rings_beyond_the_boundary_own_annuli_beyond_it() -> None:
    scan = RingScan(DISC, ScanConfig(ring_s=(0.4, 1.1, 1.4)), A_MAX, V_MAX)
    e = scan.band_edges()  # midpoints 0.75, 1.25: the last lies beyond the boundary
    np.testing.assert_allclose(e, [0.0, 0.75, 1.25, 1.55])
    d = scan.default_dwell()
    assert np.all(d > 0) and d.sum() == pytest.approx(1.0)
