"""The solver's lateral transforms (lasertwin.physics.bioheat.lateral): the mirror-symmetric split
gives the plain products' numbers to rounding, only where the basis is exactly even / odd."""

import numpy as np
import pytest

from lasertwin.physics.bioheat import BioheatSolver, Boundary, Face, Grid
from lasertwin.physics.bioheat.lateral import LateralTransform, mirror_parity
from lasertwin.physics.bioheat.modes import axis_modes
from lasertwin.physics.tissue import get_tissue


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("widths", [Grid.default().dx_m, np.full(10, 1e-3), np.full(11, 1e-3)])
def test_mirrored_axis_modes_are_exactly_even_and_odd(widths):
    lam, p = axis_modes(widths, 0.5, 10.0 / 3.0, 10.0 / 3.0)
    n = widths.size
    assert mirror_parity(p)
    assert np.array_equal(p[::-1], p * (-1.0) ** np.arange(n))
    if n % 2:
        assert np.all(p[n // 2, 1::2] == 0.0)  # an odd mode vanishes on the centre cell
    # still the V-orthonormal eigenbasis of K (the symmetrisation moves it by rounding only)
    v = p.T @ (widths[:, None] * p)
    assert np.abs(v - np.eye(n)).max() < 1e-12


def test_unequal_faces_or_widths_are_not_mirrored():
    w = Grid.default().dx_m
    assert not mirror_parity(axis_modes(w, 0.5, 10.0, 20.0)[1])
    graded = np.geomspace(1e-4, 1e-3, 12)
    assert not mirror_parity(axis_modes(graded, 0.5, 10.0, 10.0)[1])


@pytest.mark.parametrize("shape", [(85, 85), (10, 11), (11, 10), (2, 3)])
def test_split_transforms_equal_the_plain_products(shape):
    rng = np.random.default_rng(7)
    px = axis_modes(np.full(shape[0], 1e-3), 0.5, 3.0, 3.0)[1]
    py = axis_modes(np.full(shape[1], 2e-3), 0.5, 5.0, 5.0)[1]
    t = LateralTransform(px, py)
    assert t.split
    q = rng.normal(size=shape)
    assert _rel(t.to_modes(q), px.T @ q @ py) < 1e-14
    assert _rel(t.to_cells(q), px @ q @ py.T) < 1e-14
    # the two are inverse to each other through the widths (Phi^T V Phi = I)
    wx, wy = np.full(shape[0], 1e-3), np.full(shape[1], 2e-3)
    assert _rel(t.to_modes(t.to_cells(q) * np.outer(wx, wy)), q) < 1e-12
    t32 = LateralTransform(px, py, np.float32)
    assert t32.to_cells(q).dtype == np.float32
    assert _rel(t32.to_cells(q), px @ q @ py.T) < 1e-5


def test_an_unmirrored_grid_keeps_the_plain_products():
    x = np.concatenate([[-0.02], np.linspace(-0.01, 0.02, 9)])  # not its own mirror image
    g = Grid(x, np.linspace(-0.01, 0.01, 8), np.concatenate([[0.0], np.geomspace(1e-6, 0.01, 12)]))
    s = BioheatSolver(get_tissue("gelatin"), g)
    t = s._lateral
    assert not t.split
    q = np.random.default_rng(3).random(g.shape[:2])
    assert np.array_equal(t.to_cells(q), t.px_t.T @ q @ t.py.T)
    assert np.array_equal(t.to_modes(q), t.px_t @ q @ t.py)


def test_a_transform_holds_its_bases_read_only():
    px = axis_modes(np.full(9, 1e-3), 0.5, 3.0, 3.0)[1]
    t = LateralTransform(px, px)
    with pytest.raises(ValueError):
        t.px_t[0, 0] = 1.0
    with pytest.raises(ValueError):
        t.py[0, 0] = 1.0


def test_solver_on_a_mirrored_grid_splits_and_keeps_its_ledger():
    """The default grid splits; heating off the centre with the exchange on (the rig's path) keeps
    the energy ledger closed and matches the plain products' surface map to rounding."""
    s = BioheatSolver(get_tissue("gelatin"), boundary=Boundary(top=Face.convective(20.0)))
    assert s._lateral.split
    g = s.grid
    from lasertwin.physics.optics import gaussian_cell_average
    s.set_exchange([1.0, 10.0, 0.5, 0.5, 22.0, 1.0, 22.0])
    s.dh_w_per_m2_k = 2.0
    for _ in range(30):
        s.step(0.01, gaussian_cell_average(g.x_edges_m, g.y_edges_m, (1.3e-3, -0.7e-3), 1e-3, 0.9))
    led = s.energy
    assert abs(led.residual_j) < 1e-9 * led.absorbed_j
    top = s.surface_temperature_c()
    assert _rel(top - s.reference_temperature_c, s.temperature_c()[:, :, 0] - s.reference_temperature_c) < 1e-11


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_separable_source_transform_equals_the_products(dtype):
    """A rank-k separable map's modal source (one compiled pass) is the products of its factors
    with the bases, and its power the sum of the cell powers, to rounding."""
    from lasertwin.physics.bioheat.source import modal_source
    from lasertwin.physics.optics import SeparableIrradiance

    g = Grid.default()
    s = BioheatSolver(get_tissue("gelatin"), precision="float32" if dtype == np.float32 else "float64")
    t = s._step_lateral
    rng = np.random.default_rng(11)
    fx, fy = rng.random((3, g.shape[0])), rng.random((3, g.shape[1]))
    qm, power = modal_source(SeparableIrradiance(fx, fy), g, s._cell_area, t)
    cells = (fx * g.dx_m).T @ (fy * g.dy_m)
    want = t.px_t.astype(np.float64) @ cells @ t.py.astype(np.float64)
    assert qm.dtype == np.float64
    assert _rel(qm, want) < 1e-14
    assert power == pytest.approx(float(cells.sum()), rel=1e-14)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("mirrored", [True, False])
def test_to_cells_with_an_offset_is_the_map_plus_the_offset_to_the_bit(dtype, mirrored):
    # the surface map's T_ref added as the map is stored: the bits of to_cells, then a float64 sum
    rng = np.random.default_rng(11)
    gy = 5.0 if mirrored else 9.0  # unequal faces: the y axis is not mirrored, the plain products
    px = axis_modes(np.full(9, 1e-3), 0.5, 3.0, 3.0)[1]
    py = axis_modes(np.full(12, 2e-3), 0.5, 5.0, gy)[1]
    t = LateralTransform(px, py, dtype)
    assert t.split == mirrored
    c = rng.normal(size=(9, 12))
    plus = t.to_cells(c, 21.5)
    assert plus.dtype == np.float64
    assert np.array_equal(plus, np.add(t.to_cells(c), 21.5, dtype=np.float64))
    assert not np.array_equal(plus, t.to_cells(c))
