"""The open-loop design on the nominal model: the spot radius, the dwell shares and the power
schedule over the whole profile (see :mod:`lasertwin.control.region.planner`)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from lasertwin.tasks.spot import Profile
from .bank import ResponseBank
from .lsq import inside_rows, line_rows, power_cap_w, smoothing_rows, solve_bounded
from .planconfig import PlannerConfig

__all__ = ["Design", "design_plan"]


@dataclass(frozen=True)
class Design:
    """The open-loop design: the bank it chose, the dwell shares, the planned q [W] per interval
    and ring, its predicted band means [degC] and its cost (inside RMS error [K])."""

    bank: ResponseBank
    shares: np.ndarray
    plan_w: np.ndarray
    predicted_c: np.ndarray
    cost_k: float
    costs_k: dict[float, float]
    wall_s: float


def _design_one(bank: ResponseBank, profile: Profile, initial_c: float, config: PlannerConfig, max_power_w: float,
                transmission: float, time_shares: np.ndarray) -> tuple[float, np.ndarray]:
    """(inside RMS cost [K], q (n, n_rings) [W]) of the open-loop BVLS for one bank and shares."""
    bands = bank.zones
    n = bank.n_intervals
    per_block = max(1, int(round(config.design_block_s / bank.interval_s)))
    blocks = np.arange(n) // per_block
    f = bank.forced_matrix(n, blocks)  # (n, nb, nblk, J)
    t_end = bank.interval_s * np.arange(1, n + 1)
    ref = np.asarray(profile.reference_c(t_end, initial_c), dtype=float)
    nv = f.shape[2] * f.shape[3]
    f_in = f[:, bands.inside, :, :].reshape(n, bands.n_inside, nv)
    a_in, y_in = inside_rows(f_in, np.repeat((ref - initial_c)[:, None], bands.n_inside, axis=1),
                             bands.inside_area_fraction, config.mean_weight)
    a_out = f[:, bands.beyond_margin, :, :].reshape(-1, nv)
    y_out = np.full(a_out.shape[0], config.outside_limit_c - initial_c)
    if config.line_limit_c is not None:
        f_line = bank.forced_matrix(n, blocks, line=True).reshape(n, bank.n_line, nv)
        a_l, y_l = line_rows(f_line, np.full((n, bank.n_line), config.line_limit_c - initial_c), blocks, f.shape[3],
                             bank.line_ripple_k_per_w / (np.asarray(time_shares, dtype=float) * transmission))
        a_out, y_out = np.vstack([a_out, a_l]), np.concatenate([y_out, y_l])
    if config.peak_rows and bank.n_peak:
        f_peak = bank.forced_matrix(n, blocks, peak=True).reshape(n, bank.n_peak, nv)
        a_p, y_p = line_rows(f_peak, np.full((n, bank.n_peak), profile.target_c + config.peak_excess_k - initial_c), blocks,
                             f.shape[3], 1.0 / (np.asarray(time_shares, dtype=float) * transmission), bank.peak_ripple_k_per_w)
        a_out, y_out = np.vstack([a_out, a_p]), np.concatenate([y_out, y_p])
    sm, ysm = smoothing_rows(f.shape[2], f.shape[3], config.smooth_weight_k2_per_w2 / per_block, None)
    n_blk = f.shape[2]
    t_blk_end = bank.interval_s * np.minimum((np.arange(n_blk) + 1) * per_block, n)
    cap = power_cap_w(config, profile.target_c, np.asarray(profile.reference_c(t_blk_end, initial_c), dtype=float),
                      bank.ripple_k_per_w, max_power_w)
    ub = (cap[:, None] * (np.asarray(time_shares, dtype=float) * transmission)[None, :]).ravel()
    x = solve_bounded(a_in, y_in, a_out, y_out, config.outside_weight, sm, ysm, ub)
    cost = float(np.sqrt(np.sum((a_in @ x - y_in) ** 2) / ((1.0 + config.mean_weight) * n)))
    return cost, x.reshape(f.shape[2], f.shape[3])[blocks]


def _energy_shares(q: np.ndarray, profile: Profile, interval_s: float, min_share: float) -> np.ndarray:
    t_mid = interval_s * (np.arange(q.shape[0]) + 0.5)
    hold = t_mid >= profile.ramp_s
    e = q[hold].sum(axis=0) if hold.any() else q.sum(axis=0)
    shares = e / e.sum() if e.sum() > 0 else np.full(q.shape[1], 1.0 / q.shape[1])
    for _ in range(4):
        shares = np.maximum(shares, min_share)
        shares = shares / shares.sum()
    return shares


def design_plan(banks: Sequence[ResponseBank], profile: Profile, initial_c: float, config: PlannerConfig,
                max_power_w: float, transmission: float, realize: Callable[[np.ndarray], np.ndarray],
                passes: int = 3) -> Design:
    """Open-loop design on the nominal model (module docstring).

    Per bank (spot radius): q over the whole profile by BVLS, each ring's laser power
    P_j = q_j / (f_j transmission) bounded by the laser, and the hottest point held by the peak
    rows (or, without ``peak_rows``, by the ripple's cap, :func:`power_cap_w`); the dwell shares are the rings' shares of the hold's planned energy,
    and ``realize(shares) -> time shares`` sets them on the scan (its transfers floor them); the
    two are iterated ``passes`` times.  The bank with the lowest inside cost wins (its shares are
    realized last).
    """
    t0 = time.perf_counter()
    best: tuple[float, ResponseBank, np.ndarray, np.ndarray] | None = None
    costs: dict[float, float] = {}
    for bank in banks:
        f_time = realize(np.full(bank.n_rings, 1.0 / bank.n_rings))
        for _ in range(passes):
            cost, q = _design_one(bank, profile, initial_c, config, max_power_w, transmission, f_time)
            shares = _energy_shares(q, profile, bank.interval_s, config.min_share)
            f_time = realize(shares)
        cost, q = _design_one(bank, profile, initial_c, config, max_power_w, transmission, f_time)
        costs[bank.spot_radius_m] = cost
        if best is None or cost < best[0] - 1e-9:
            best = (cost, bank, q, f_time)
    assert best is not None
    cost, bank, q, f_time = best
    realize(f_time)  # the winner's dwell, whatever the last candidate left on the scan
    pred = initial_c + bank.rise(q, q.shape[0])
    return Design(bank=bank, shares=f_time, plan_w=q, predicted_c=pred, cost_k=cost, costs_k=costs,
                  wall_s=time.perf_counter() - t0)
