"""One modal update for a path of n equal sub-steps (:class:`PathKernel`), and the detector's
first-order lag of the top-cell map over that path in closed form.

The state update.  Each mode obeys dc/dt = -Lambda c + s with, over sub-step k of length h, the
source s_k held; n exact steps give c_n = D^n c_0 + G_h sum_k D^(n-1-k) s_k (D = exp(-Lambda h),
G_h = (1 - D)/Lambda).  The solver stores y = c / G_h, so y_n = D^n y_0 + sum_k D^(n-1-k) s_k.
Lambda = Lambda_xy(i, j) + Lambda_z(c) (:mod:`.modes`: the lateral and depth eigenvalues over c_v;
no perfusion term), so D^p = exp(-p h Lambda_xy) exp(-p h Lambda_z) and the laser's sum is, with
s_k = q_k(i, j) g_z(c),

    sum_k [q_k(i, j) exp(-p_k h Lambda_xy(i, j))] [exp(-p_k h Lambda_z(c)) g_z(c)],

one (nx ny x n) by (n x nz) matrix product instead of n passes over the modes.  The exchange's
lateral source, held over the path, adds its geometric sum sum_p D^p = G_(nh) / G_h.

The detector's lag.  A pixel reads R with R' = (S - R) / tau (:mod:`lasertwin.physics.camera.lag`).
The lag is linear, so it acts on each mode: with a = 1/tau and K(L) = a (e^(-Lambda L) -
e^(-a L)) / (a - Lambda) (the lag's response at L to a unit mode at 0), over T = n h

    R(T) = e^(-a T) R(0) + K(T) c_0 + sum_k s_k int_(p_k h)^((p_k + 1) h) K(L) dL,

and the integral is c1 D^p + c2 alpha^p with c1 = a G_h / (a - Lambda), c2 = -(1 - alpha) /
(a - Lambda), alpha = e^(-a h): the D^p sum is the state update's, the alpha^p sum a plain
weighted sum of the lateral sources.  Both weights grow as 1/(a - Lambda) while their sum stays
finite; modes with |a - Lambda| T < :data:`DEGENERATE` (which would lose more than 1e4 ulp in the
split) are integrated directly instead, by Gauss-Legendre quadrature of K, exact to rounding
there because K is smooth over a sub-step (panels of at most 1/a).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DEGENERATE", "LagWeights", "PathCoefficients", "PathKernel"]

#: |a - Lambda| T below which a mode's lag is integrated directly (the split's cancellation
#: would cost more than 1e4 ulp of it).
DEGENERATE = 1.0e-4
_GL = np.polynomial.legendre.leggauss(8)
_CACHE = 4


@dataclass(frozen=True, eq=False)
class PathCoefficients:
    """The update of n sub-steps of h over the stored (slow) modes: ``lateral`` (n, nx, ny)
    exp(-p_k h Lambda_xy), ``depth`` (n, k) exp(-p_k h Lambda_z) g_z (p_k = n - 1 - k), ``decay``
    (nx, ny, k) D^n, ``geometric`` (nx, ny, k) sum_p D^p."""

    h_s: float
    n: int
    lateral: np.ndarray
    depth: np.ndarray
    decay: np.ndarray
    geometric: np.ndarray


@dataclass(frozen=True, eq=False)
class LagWeights:
    """The top-cell weights of the lag over a path (module docstring): ``fade`` e^(-a T);
    ``initial`` (nx, ny, nz) pz_top K(T) on c_0; ``slow`` (nx, ny, k) pz_top c1 on the D^p sum;
    ``fast_laser`` (nx, ny) sum over the memoryless modes of pz_top c1 g_z (their sum is the last
    source); ``exchange`` (nx, ny) the exchange's D^p and alpha^p weights; ``alpha_powers`` (n,)
    alpha^p_k; ``alpha_laser`` (nx, ny) sum_c pz_top c2 g_z; ``held`` (nx, ny, nz) pz_top int_0^T K
    on a source held over the path; ``degenerate`` (I, J, C) of the modes integrated directly and
    their weights ``direct`` (m, n) per sub-step, ``direct_initial`` (m,) K(T); the same weights on
    c_0 = G_h y + c_h read in the solver's stored form (:meth:`PathKernel.initial_top_stored`):
    ``initial_slow`` (nx, ny, k) pz_top K(T) G_h of the stored modes, ``initial_laser`` and
    ``initial_exchange`` (nx, ny) their sums over the memoryless modes times G_h g_z and G_h e_z,
    ``direct_gain`` (m,) G_h of the modes integrated directly."""

    fade: float
    initial: np.ndarray
    slow: np.ndarray
    fast_laser: np.ndarray
    exchange: np.ndarray
    alpha_powers: np.ndarray
    alpha_laser: np.ndarray
    held: np.ndarray
    degenerate: tuple[np.ndarray, np.ndarray, np.ndarray]
    direct: np.ndarray
    direct_initial: np.ndarray
    initial_slow: np.ndarray
    initial_laser: np.ndarray
    initial_exchange: np.ndarray
    direct_gain: np.ndarray


def _kernel(a: float, lam: np.ndarray, length: np.ndarray) -> np.ndarray:
    """K(L) = a L e^(-a L) expm1(x)/x, x = (a - Lambda) L: the lag's response, stable near a = Lambda."""
    x = (a - lam) * length
    small = np.abs(x) < 1e-12
    f = np.where(small, 1.0 + 0.5 * x, np.expm1(x) / np.where(small, 1.0, x))
    return a * length * np.exp(-a * length) * f


def _direct(a: float, lam: np.ndarray, h: float, n: int) -> np.ndarray:
    """(m, n): int_(p h)^((p+1) h) K(L) dL for sub-step k (p = n - 1 - k) of the modes ``lam`` (m,),
    by 8-point Gauss-Legendre on panels of at most 1/a."""
    panels = max(1, int(math.ceil(a * h)))
    u, w = _GL
    edges = np.linspace(0.0, 1.0, panels + 1)
    nodes = ((edges[:-1, None] + 0.5 * (u[None, :] + 1.0) * np.diff(edges)[:, None]).ravel())
    weights = (0.5 * w[None, :] * np.diff(edges)[:, None]).ravel() * h
    p = np.arange(n - 1, -1, -1, dtype=np.float64)
    length = (p[:, None] + nodes[None, :]) * h  # (n, q)
    return np.einsum("mnq,q->mn", _kernel(a, lam[:, None, None], length[None]), weights)


class PathKernel:
    """The per-path coefficients of a modal basis (module docstring), cached per (h, n[, tau]).

    Args:
        lam: Lambda [1/s], (nx, ny, nz), a sum of a lateral and a depth part.
        gz, ez: the laser's and a top flux's z profiles in the modes (Phi_z^T g / c_v, Phi_z(top) / c_v).
        pz_top: the z modes at the top cell.
    """

    def __init__(self, lam: np.ndarray, gz: np.ndarray, ez: np.ndarray, pz_top: np.ndarray) -> None:
        self.lam = lam
        self.lam_xy = np.ascontiguousarray(lam[:, :, 0])
        self.lam_z = lam[0, 0, :] - lam[0, 0, 0]
        self.gz, self.ez, self.pz_top = gz, ez, pz_top
        self._paths: dict[tuple[float, int, int], PathCoefficients] = {}
        self._lags: dict[tuple[float, int, int, float], LagWeights] = {}

    def separable(self) -> float:
        """The largest |Lambda - (Lambda_xy + Lambda_z)| relative to max Lambda (rounding: the
        factorisation this module relies on)."""
        s = self.lam_xy[:, :, None] + self.lam_z[None, None, :]
        return float(np.abs(s - self.lam).max() / self.lam.max())

    def coefficients(self, h: float, n: int, k: int, gain_h: np.ndarray, gain_t: np.ndarray,
                     decay_t: np.ndarray) -> PathCoefficients:
        """The update's coefficients for n sub-steps of ``h`` [s] over the first ``k`` z modes
        (``gain_h``, ``gain_t``, ``decay_t``: G_h, G_(nh) and D^n of the solver's step coefficients)."""
        key = (h, n, k)
        hit = self._paths.get(key)
        if hit is None:
            p = np.arange(n - 1, -1, -1, dtype=np.float64) * h
            lateral = np.exp(-p[:, None, None] * self.lam_xy[None])
            depth = np.exp(-p[:, None] * self.lam_z[None, :k]) * self.gz[None, :k]
            geometric = gain_t[:, :, :k] / gain_h[:, :, :k]
            hit = PathCoefficients(h, n, lateral, np.ascontiguousarray(depth),
                                   np.ascontiguousarray(decay_t[:, :, :k]), np.ascontiguousarray(geometric))
            if len(self._paths) >= _CACHE:
                self._paths.pop(next(iter(self._paths)))
            self._paths[key] = hit
        return hit

    def advance(self, y: np.ndarray, co: PathCoefficients, qm: np.ndarray, me: np.ndarray | None) -> np.ndarray:
        """y <- D^n y + sum_k D^(n-1-k) q_k g_z + (sum_p D^p) me e_z over the stored modes, in y's
        dtype; ``qm`` (n, nx, ny) the sub-steps' lateral modal sources, ``me`` the exchange's held
        one (None: off).  Returns the laser's sum (nx, ny, k)."""
        n, nx, ny = qm.shape
        k = y.shape[2]
        m = np.multiply(qm, co.lateral, dtype=y.dtype).reshape(n, nx * ny)
        s = (m.T @ co.depth.astype(y.dtype, copy=False)).reshape(nx, ny, k)
        y *= co.decay
        y += s
        if me is not None:
            y += co.geometric * (me[:, :, None] * self.ez[:k])
        return s

    def lag_weights(self, h: float, n: int, k: int, tau: float, gain_h: np.ndarray, gain_t: np.ndarray,
                    geometric: np.ndarray) -> LagWeights:
        """The lag's weights over n sub-steps of ``h`` [s] with time constant ``tau`` [s] (``k``:
        the stored modes; ``gain_h``, ``gain_t``: G_h, G_(nh); ``geometric``: sum_p D^p of the
        stored modes)."""
        key = (h, n, k, tau)
        hit = self._lags.get(key)
        if hit is not None:
            return hit
        lam, pz, gz, ez = self.lam, self.pz_top, self.gz, self.ez
        a, t = 1.0 / tau, n * h
        alpha = math.exp(-a * h)
        deg = np.abs(a - lam) * t < DEGENERATE
        dl = np.where(deg, 1.0, a - lam)
        keep = ~deg
        initial = np.where(keep, a * (np.exp(-lam * t) - math.exp(-a * t)) / dl, 0.0) * pz
        c1 = np.where(keep, a * gain_h / dl, 0.0) * pz
        c2 = np.where(keep, -(1.0 - alpha) / dl, 0.0) * pz
        held = np.where(keep, a * (gain_t - (1.0 - alpha ** n) / a) / dl, 0.0) * pz
        powers = alpha ** np.arange(n - 1, -1, -1, dtype=np.float64)
        exchange = (c1[:, :, :k] * geometric * ez[:k]).sum(axis=2) + (c1[:, :, k:] * ez[k:]).sum(axis=2) \
            + powers.sum() * (c2 @ ez)
        idx = np.nonzero(deg)
        direct = _direct(a, lam[idx], h, n) * pz[idx[2]][:, None]
        direct_initial = _kernel(a, lam[idx], np.full(idx[0].size, t)) * pz[idx[2]]
        on_gain = initial * gain_h
        hit = LagWeights(math.exp(-a * t), initial, np.ascontiguousarray(c1[:, :, :k]), c1[:, :, k:] @ gz[k:],
                         exchange, powers, c2 @ gz, held, idx, direct, direct_initial,
                         np.ascontiguousarray(on_gain[:, :, :k]), on_gain[:, :, k:] @ gz[k:], on_gain[:, :, k:] @ ez[k:],
                         gain_h[idx])
        if len(self._lags) >= _CACHE:
            self._lags.pop(next(iter(self._lags)))
        self._lags[key] = hit
        return hit

    def initial_top(self, w: LagWeights, c0: np.ndarray) -> np.ndarray:
        """The lag's part from the modal state at the start ``c0`` (nx, ny, nz), in the lateral
        modes (nx, ny): the top cell's K(T) c_0 (the quadrature's K(T) on the modes integrated
        directly)."""
        top = np.einsum("ijc,ijc->ij", w.initial, c0)
        i, j, c = w.degenerate
        if i.size:
            np.add.at(top, (i, j), w.direct_initial * c0[i, j, c])
        return top

    def initial_top_stored(self, w: LagWeights, y: np.ndarray, q_last: np.ndarray, me_last: np.ndarray | None,
                           other: np.ndarray | None) -> np.ndarray:
        """:meth:`initial_top` of c_0 = G_h y_full + ``other`` read in the solver's stored form
        (the same to rounding, without building c_0): ``y`` (nx, ny, k) the stored modes scaled
        for h, the memoryless ones being ``q_last`` g_z + ``me_last`` e_z (the last sources;
        ``me_last`` None: none), ``other`` the rest of the state (None: none)."""
        top = np.einsum("ijc,ijc->ij", w.initial_slow, y) + w.initial_laser * q_last
        if me_last is not None:
            top += w.initial_exchange * me_last
        if other is not None:
            top += np.einsum("ijc,ijc->ij", w.initial, other)
        i, j, c = w.degenerate
        if i.size:
            k = y.shape[2]
            slow = c < k
            yf = np.where(slow, y[i, j, np.minimum(c, k - 1)], q_last[i, j] * self.gz[c]
                          + (0.0 if me_last is None else me_last[i, j] * self.ez[c]))
            c0 = w.direct_gain * yf + (0.0 if other is None else other[i, j, c])
            np.add.at(top, (i, j), w.direct_initial * c0)
        return top

    def lagged_top(self, w: LagWeights, start: np.ndarray, laser_sum: np.ndarray, qm: np.ndarray, me: np.ndarray | None,
                   held: np.ndarray | None) -> np.ndarray:
        """The lag's part from the path in the lateral modes (nx, ny): what R(T) - e^(-aT) R(0)
        contracts to at the top cell, from the start's part ``start`` (:meth:`initial_top`), the
        laser's D^p sum (:meth:`advance`), the sub-steps' sources ``qm`` (n, nx, ny), the
        exchange's ``me`` and a source ``held`` (nx, ny, nz) over the path (None: none)."""
        top = start + np.einsum("ijc,ijc->ij", w.slow, laser_sum)
        top += w.fast_laser * qm[-1] + w.alpha_laser * np.tensordot(w.alpha_powers, qm, axes=1)
        if me is not None:
            top += w.exchange * me
        if held is not None:
            top += np.einsum("ijc,ijc->ij", w.held, held)
        i, j, c = w.degenerate
        if i.size:
            src = qm[:, i, j].T * self.gz[c][:, None]  # (m, n)
            extra = np.zeros(i.size) if me is None else me[i, j] * self.ez[c]
            if held is not None:
                extra = extra + held[i, j, c]
            part = (w.direct * src).sum(axis=1) + w.direct.sum(axis=1) * extra
            np.add.at(top, (i, j), part)
        return top
