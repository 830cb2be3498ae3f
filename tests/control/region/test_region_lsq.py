"""Tests of lasertwin.control.region.lsq: the inside rows are the area-weighted objective exactly, the
solve keeps its bounds exactly, and the smoothing rows are the plan's differences."""

from __future__ import annotations

import numpy as np

from lasertwin.control.region.lsq import inside_rows, line_rows, smoothing_rows, solve_bounded


def test_inside_rows_are_the_area_weighted_error_and_the_mean_row() -> None:
    # ||A x - y||^2 = sum_t [ sum_b a_b (e_tb)^2 + w (sum_b a_b e_tb)^2 ], e = band rise - target
    rng = np.random.default_rng(1)
    n_t, n_b, n_v = 4, 5, 3
    f = rng.normal(size=(n_t, n_b, n_v))
    target = rng.normal(size=(n_t, n_b))
    area = np.diff(np.linspace(0.0, 1.0, n_b + 1) ** 2)  # equal annuli in s: areas 1, 3, 5, 7, 9 / 25
    x = rng.normal(size=n_v)
    a, y = inside_rows(f, target, area, 2.5)
    e = f @ x - target
    expected = float(np.sum(e**2 * area[None, :]) + 2.5 * np.sum((e @ area) ** 2))
    assert abs(float(np.sum((a @ x - y) ** 2)) - expected) < 1e-12 * max(1.0, expected)
    assert a.shape == (n_t * (n_b + 1), n_v)


def test_bounded_solve_keeps_its_bounds_and_is_least_squares_inside_them() -> None:
    rng = np.random.default_rng(2)
    a = rng.normal(size=(30, 6))
    x_true = np.array([0.5, 2.0, -1.0, 0.2, 3.0, 0.1])
    y = a @ x_true
    ub = np.full(6, 1.0)
    none = np.zeros((0, 6))
    x = solve_bounded(a, y, none, np.zeros(0), 0.0, none, np.zeros(0), ub)
    assert np.all(x >= 0.0) and np.all(x <= ub)  # exactly: BVLS returns points of the box
    # with loose bounds the answer is the unconstrained least squares one (here exact)
    x_free = solve_bounded(a, a @ np.abs(x_true) * 0.1, none, np.zeros(0), 0.0, none, np.zeros(0), np.full(6, 10.0))
    np.testing.assert_allclose(x_free, np.abs(x_true) * 0.1, atol=1e-9)


def test_a_broken_ceiling_enters_the_active_set() -> None:
    # one variable pushed to 2 by the fit, a ceiling row x <= 1 with a heavy weight holds it near 1
    a = np.array([[1.0]])
    x = solve_bounded(a, np.array([2.0]), np.array([[1.0]]), np.array([1.0]), 1e6, np.zeros((0, 1)), np.zeros(0),
                      np.array([10.0]))
    assert abs(float(x[0]) - 1.0) < 1e-5


def test_the_ceiling_is_one_sided_and_never_pulls_a_row_up() -> None:
    # two variables fitted to (2, 0.2) under the ceilings x0 <= 1 and x1 <= 1: the first binds
    # (x0 -> 1 within the penalty's leak, 1 / (1 + w) of the excess), the second is under its
    # limit and must stay at its least-squares value 0.2 (a two-sided row would pull it to 1).
    w = 1e4
    x = solve_bounded(np.eye(2), np.array([2.0, 0.2]), np.eye(2), np.array([1.0, 1.0]), w, np.zeros((0, 2)),
                      np.zeros(0), np.array([10.0, 10.0]))
    np.testing.assert_allclose(x, [1.0 + 1.0 / (1.0 + w), 0.2], atol=1e-9)
    # two rows that bind together, x0 + x1 <= 1 and x0 <= 0.3, against the fit (1, 1): the
    # answer is the feasible set's point nearest to the fit
    a_out = np.array([[1.0, 1.0], [1.0, 0.0]])
    x = solve_bounded(np.eye(2), np.array([1.0, 1.0]), a_out, np.array([1.0, 0.3]), 1e6, np.zeros((0, 2)), np.zeros(0),
                      np.array([10.0, 10.0]))
    assert np.all(a_out @ x <= np.array([1.0, 0.3]) + 1e-5)
    np.testing.assert_allclose(x, [0.3, 0.7], atol=1e-5)  # the closest point of the feasible set to (1, 1)


def test_line_rows_add_the_ripple_of_the_ring_that_is_lit() -> None:
    # 2 blocks x 2 rings; the ripple term sits on the row's own block and ring, one row set per ring
    rng = np.random.default_rng(4)
    f = rng.uniform(size=(3, 2, 4))  # 3 times, 2 points, 4 variables
    room = rng.uniform(size=(3, 2))
    blocks = np.array([0, 0, 1])
    a, y = line_rows(f, room, blocks, 2, np.array([0.5, 2.0]))
    assert a.shape == (2 * 3 * 2, 4) and np.all(y == np.tile(room.ravel(), 2))
    extra = a - np.tile(f.reshape(-1, 4), (2, 1))
    cols = {(r, c) for r, c in zip(*np.nonzero(extra))}
    expected = {(j * 6 + t * 2 + p, blocks[t] * 2 + j) for j in range(2) for t in range(3) for p in range(2)}
    assert cols == expected
    np.testing.assert_allclose(extra[extra != 0], np.repeat([0.5, 2.0], 6))
    a0, y0 = line_rows(f, room, blocks, 2, None)  # no ripple: the time average's rows alone
    np.testing.assert_array_equal(a0, f.reshape(-1, 4))


def test_smoothing_rows_are_the_differences_of_the_plan() -> None:
    rows, rhs = smoothing_rows(3, 2, 4.0, np.array([1.0, 2.0]))
    q = np.array([1.5, 2.0, 1.5, 3.0, 0.5, 3.0])  # blocks (ring 0, ring 1)
    got = rows @ q - rhs
    np.testing.assert_allclose(got, 2.0 * np.array([0.5, 0.0, 0.0, 1.0, -1.0, 0.0]), atol=1e-15)


def test_line_rows_scale_the_ripple_point_by_point() -> None:
    # the peak rows: each point's own ripple per W (point_scale) times the lit ring's factor; a
    # ripple below 1 K/W counts as much as any other, a zero ripple adds nothing, and a
    # negative scale is no ripple (a point never cools below its average from the ripple term)
    rng = np.random.default_rng(5)
    f = rng.uniform(size=(2, 3, 4))  # 2 times, 3 points, 2 blocks x 2 rings
    room = rng.uniform(size=(2, 3))
    blocks = np.array([0, 1])
    scale = np.array([0.25, 1.0, -3.0])
    a, y = line_rows(f, room, blocks, 2, np.array([0.5, 0.8]), scale)
    extra = (a - np.tile(f.reshape(-1, 4), (2, 1))).reshape(2, 2, 3, 4)  # (ring, time, point, variable)
    for j, rip in enumerate((0.5, 0.8)):
        for t in range(2):
            np.testing.assert_allclose(extra[j, t, :, blocks[t] * 2 + j], rip * np.maximum(scale, 0.0), rtol=1e-12)
    assert np.count_nonzero(extra) == 2 * 2 * 2  # points 0 and 1 at each ring and time; point 2 none
    assert np.all(y == np.tile(room.ravel(), 2))
    a0, _ = line_rows(f, room, blocks, 2, np.zeros(2), scale)  # no ripple at all: one set of rows
    np.testing.assert_array_equal(a0, f.reshape(-1, 4))
    a_nan, _ = line_rows(f, room, blocks, 2, np.full(2, np.nan), scale)  # a bank without its ripple (nan)
    np.testing.assert_array_equal(a_nan, f.reshape(-1, 4))


def _slack_reference(a0: np.ndarray, y0: np.ndarray, c: np.ndarray, d: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """The squared hinge on every row of ``c`` as a slack column per row (c x + s = d, s >= 0),
    one BVLS: an independent formulation of the same minimiser."""
    from scipy.optimize import lsq_linear

    n_s = c.shape[0]
    a = np.block([[a0, np.zeros((a0.shape[0], n_s))], [c, np.eye(n_s)]])
    y = np.concatenate([y0, d])
    hi = np.concatenate([ub, np.full(n_s, np.inf)])
    return lsq_linear(a, y, bounds=(np.zeros(a.shape[1]), hi), method="bvls", tol=1e-14).x[: ub.size]


def test_the_hinge_solve_is_the_slack_formulations_minimiser() -> None:
    # many ceiling rows, a good share of them broken by the unconstrained fit, some bounds active:
    # every row enters the working set in the first pass (tol_k = 0 and rows that all break), and
    # the answer must be the one BVLS gives with a slack column per row
    rng = np.random.default_rng(7)
    n_v = 12
    a_in = rng.normal(size=(80, n_v))
    y_in = a_in @ rng.uniform(0.0, 2.0, n_v) + 0.1 * rng.normal(size=80)
    a_out = rng.uniform(0.0, 1.0, size=(60, n_v))
    ub = np.full(n_v, 1.5)
    x_fit = solve_bounded(a_in, y_in, np.zeros((0, n_v)), np.zeros(0), 0.0, np.zeros((0, n_v)), np.zeros(0), ub)
    y_out = a_out @ x_fit - rng.uniform(0.05, 0.5, 60)  # every row broken at the fit
    w = 50.0
    x = solve_bounded(a_in, y_in, a_out, y_out, w, np.zeros((0, n_v)), np.zeros(0), ub, n_passes=1, tol_k=0.0)
    ref = _slack_reference(a_in, y_in, np.sqrt(w) * a_out, np.sqrt(w) * y_out, ub)
    np.testing.assert_allclose(x, ref, atol=1e-8)
    assert np.any(a_out @ x < y_out - 1e-6)  # some rows end under their limit: the hinge is one-sided here
    assert np.any((x <= 1e-12) | (x >= ub - 1e-12))  # and some bounds bind


def test_the_hinge_solve_meets_its_optimality_conditions() -> None:
    # at the answer the projected gradient of ||A x - y||^2 + w sum max(C x - d, 0)^2 vanishes:
    # g_i = 0 where x_i is strictly inside its bounds, g_i >= 0 at 0, g_i <= 0 at ub
    rng = np.random.default_rng(8)
    n_v = 20
    a_in = rng.normal(size=(60, n_v))
    y_in = rng.normal(size=60) + 3.0
    a_out = rng.normal(size=(300, n_v))
    y_out = rng.uniform(0.1, 0.5, 300)  # x = 0 meets every row: the ceiling is feasible
    ub = np.full(n_v, 0.8)
    w = 400.0
    x = solve_bounded(a_in, y_in, a_out, y_out, w, np.zeros((0, n_v)), np.zeros(0), ub, n_passes=50, tol_k=0.0)
    assert np.all(a_out @ x <= y_out + 0.05)  # the ceiling holds to about residual / w
    g = 2.0 * a_in.T @ (a_in @ x - y_in) + 2.0 * w * a_out.T @ np.maximum(a_out @ x - y_out, 0.0)
    scale = float(np.abs(2.0 * a_in.T @ y_in).max())
    free = (x > 1e-9) & (x < ub - 1e-9)
    assert free.any()
    assert np.all(np.abs(g[free]) < 1e-7 * scale)
    assert np.all(g[x <= 1e-9] > -1e-7 * scale) and np.all(g[x >= ub - 1e-9] < 1e-7 * scale)


def test_the_line_step_minimises_the_piecewise_quadratic() -> None:
    from lasertwin.control.region.lsq import _line_step

    rng = np.random.default_rng(9)
    for _ in range(20):
        res, dres = rng.normal(size=5), rng.normal(size=5)
        gap, dgap = rng.normal(size=40), rng.normal(size=40)
        if float(res @ dres + dgap @ np.maximum(gap, 0.0)) >= 0.0:  # only descent directions are asked
            dres = -dres
            dgap = -dgap
        t = _line_step(res, dres, gap, dgap)
        grid = np.linspace(0.0, 1.0, 20001)
        phi = np.sum((res + grid[:, None] * dres) ** 2, axis=1) + np.sum(np.maximum(gap + grid[:, None] * dgap, 0.0) ** 2, axis=1)
        phi_t = float(np.sum((res + t * dres) ** 2) + np.sum(np.maximum(gap + t * dgap, 0.0) ** 2))
        assert 0.0 <= t <= 1.0
        assert phi_t <= float(phi.min()) + 1e-9
