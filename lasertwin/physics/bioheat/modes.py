"""The block's modal basis: the 1-D eigenpairs of each axis, the layers' Beer-Lambert fractions,
the faces' loss functionals and the boundary forcing in modal space (:func:`modal_basis`), and
the coefficients of one exact step of a given dt (:func:`step_coefficients`).  They depend on the
tissue, the grid and the boundary only; :class:`lasertwin.physics.bioheat.solver.BioheatSolver`
holds the state and steps it (the method: :mod:`lasertwin.physics.bioheat`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh_tridiagonal

from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import Tissue
from .grid import FACE_NAMES, STEFAN_BOLTZMANN_W_PER_M2_K4, Boundary, Face, Grid

__all__ = ["MEMORYLESS", "ModalBasis", "StepCoefficients", "axis_modes", "check_grid", "face_conductance", "modal_basis",
           "step_coefficients"]

_KELVIN = 273.15
#: A z mode with lz dt / c_v > 40 decays by exp(-40) ~ 4e-18 per step, below double precision:
#: it keeps no memory of earlier steps, so it is not stored or stepped, only evaluated.
MEMORYLESS = 40.0


@dataclass(frozen=True, eq=False)
class StepCoefficients:
    """Per-dt step coefficients: decay exp(-Lambda dt) (also as its lateral and z factors
    ``decay_xy`` (nx, ny) and ``decay_z`` (nz,), Lambda being the sum of the axes' rates: the
    stepping pass reads these, the same values to rounding), gain (1 - exp(-Lambda dt))/Lambda, the
    top-cell weights gain Phi_z(top) of the stored state's slow modes, the lateral sums over the
    fast modes of the top-cell weights of the laser's and the exchange's sources (their z
    profiles gz and ez), gain * b."""

    dt: float
    n_slow: int
    decay_xy: np.ndarray
    decay_z: np.ndarray
    decay: np.ndarray
    gain: np.ndarray
    w_top_slow: np.ndarray
    w_laser_fast: np.ndarray
    w_exchange_fast: np.ndarray
    gain_b: np.ndarray | None

    @property
    def decay_slow(self) -> np.ndarray:
        """exp(-Lambda dt) of the stored (slow) modes, (nx, ny, n_slow) (a view of ``decay``)."""
        return self.decay[:, :, :self.n_slow]


def face_conductance(face: Face, half_width_m: float, kappa: float, h_extra: float = 0.0) -> float:
    """Conductance per unit area [W/(m^2 K)] from the cell centre to the face temperature."""
    if face.kind == "fixed":
        return kappa / half_width_m
    h = face.h_w_per_m2_k + h_extra if face.kind == "convective" else h_extra
    if h == 0.0:
        return 0.0
    return 1.0 / (1.0 / h + half_width_m / kappa)


def axis_modes(widths: np.ndarray, kappa: float, g_lo: float, g_hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of K phi = lambda V phi for one axis (Phi^T V Phi = I), lambda in [W/(m^2 K) / m];
    on a mirror-symmetric axis (widths their own mirror image, g_lo == g_hi) the modes are exactly
    even or odd about the centre."""
    g_int = kappa / (0.5 * (widths[1:] + widths[:-1]))
    diag = np.zeros(widths.size)
    diag[:-1] += g_int
    diag[1:] += g_int
    diag[0] += g_lo
    diag[-1] += g_hi
    s = 1.0 / np.sqrt(widths)
    if widths.size == 1:
        lam, u = np.array([diag[0] * s[0] ** 2]), np.ones((1, 1))
    else:
        lam, u = eigh_tridiagonal(diag * s * s, -g_int * s[1:] * s[:-1])
    if g_lo == 0.0 and g_hi == 0.0:
        # Both faces insulated: the constant field is an exact zero mode; remove round-off.
        lam[0] = 0.0
    lam = np.maximum(lam, 0.0)
    p = u * s[:, None]
    if widths.size > 1 and g_lo == g_hi and np.array_equal(widths, widths[::-1]):
        # A mirror-symmetric axis: each mode is even or odd about the centre, to rounding; made
        # exactly so (the mean of the mode and its signed mirror), so that the lateral transforms
        # may split (:mod:`.lateral`).  The parity is the mode's own, read from its overlap.
        parity = np.where(np.einsum("ik,ik->k", p, p[::-1]) < 0.0, -1.0, 1.0)
        p = 0.5 * (p + parity * p[::-1])
    return lam, p


def check_grid(tissue: Tissue, grid: Grid) -> None:
    """ParameterError unless the top cell holds the absorbing layer (mu_a dz_0 <= 1)."""
    dz0 = float(grid.dz_m[0])
    if tissue.absorption_per_m * dz0 > 1.0:
        raise ParameterError(
            "grid.z_edges_m", f"top cell {dz0:.3g} m thick",
            f"top cell <= absorption depth 1/mu_a = {tissue.absorption_depth_m:.3g} m",
            "the top cell must hold the absorbing layer: mu_a * dz_0 <= 1")


@dataclass(frozen=True, eq=False)
class ModalBasis:
    """What the solver needs of ``tissue`` on its grid and boundary (:func:`modal_basis`).

    Attributes:
        cv: the heat capacity c_v [J/(m^3 K)].
        lam: Lambda = (lx_i + ly_j + lz_k) / c_v [1/s], shape (nx, ny, nz).
        px, py, pz: the axes' eigenvectors (Phi^T V Phi = I), columns the modes.
        frac: the Beer-Lambert fraction absorbed in each layer.
        vx, vy, vz: each mode's integral over its axis (Phi^T widths) [m].
        face_w: per face with a loss, its rank-one loss-rate weights (x, y, z rows).
        face_const: per face, the loss rate of the constant part [W].
        face_cond: per face, the conductance per unit area to its temperature [W/(m^2 K)].
        bm: the boundary forcing b in modal space divided by c_v, shape (nx, ny, nz).
        rates: (lx / c_v, ly / c_v, lz / c_v) [1/s], the axes' parts of Lambda, whose sum it is.
    """

    cv: float
    lam: np.ndarray
    px: np.ndarray
    py: np.ndarray
    pz: np.ndarray
    frac: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    vz: np.ndarray
    face_w: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    face_const: dict[str, float]
    face_cond: dict[str, float]
    bm: np.ndarray
    rates: tuple[np.ndarray, np.ndarray, np.ndarray]


def modal_basis(tissue: Tissue, grid: Grid, boundary: Boundary, ambient_c: float, t_ref_c: float) -> ModalBasis:
    """Eigenbases, source profile and face functionals of ``tissue`` in the block (``ambient_c``:
    the ambient [degC]; ``t_ref_c``: the temperature of the zero state [degC])."""
    check_grid(tissue, grid)
    g, b = grid, boundary
    kappa, cv = tissue.conductivity_w_per_m_k, tissue.heat_capacity_j_per_m3_k
    h_rad = 0.0
    if b.top_radiation:
        h_rad = 4.0 * tissue.emissivity * STEFAN_BOLTZMANN_W_PER_M2_K4 * (ambient_c + _KELVIN) ** 3
    widths = {"x": g.dx_m, "y": g.dy_m, "z": g.dz_m}
    faces = {"x": ("x_min", "x_max"), "y": ("y_min", "y_max"), "z": ("top", "bottom")}
    cond: dict[str, float] = {}
    for ax, (lo, hi) in faces.items():
        w = widths[ax]
        cond[lo] = face_conductance(b.face(lo), 0.5 * w[0], kappa, h_rad if lo == "top" else 0.0)
        cond[hi] = face_conductance(b.face(hi), 0.5 * w[-1], kappa)
    modes = {ax: axis_modes(widths[ax], kappa, cond[lo], cond[hi]) for ax, (lo, hi) in faces.items()}
    (lx, px), (ly, py), (lz, pz) = modes["x"], modes["y"], modes["z"]
    lam = (lx[:, None, None] + ly[None, :, None] + lz[None, None, :]) / cv

    # Beer-Lambert fraction absorbed in each layer (exact), and its modal transform / c_v.
    frac = -np.diff(np.exp(-tissue.absorption_per_m * g.z_edges_m))
    # Modal "volume" vectors: Phi^T dx etc. (integral of each mode over the axis).
    vx, vy, vz = px.T @ g.dx_m, py.T @ g.dy_m, pz.T @ g.dz_m

    # Faces: temperature, conductance, loss-rate weight (rank one in modal space), constant.
    face_temp = {n: (ambient_c if b.face(n).temperature_c is None else b.face(n).temperature_c)
                 for n in FACE_NAMES}
    weights: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    const: dict[str, float] = {}
    bm = np.zeros(lam.shape)
    area = {"x": (g.dy_m.sum() * g.dz_m.sum()), "y": g.dx_m.sum() * g.dz_m.sum(),
            "z": g.dx_m.sum() * g.dy_m.sum()}
    for ax, (lo, hi) in faces.items():
        for name, idx in ((lo, 0), (hi, -1)):
            G = cond[name]
            if G == 0.0:
                continue
            row = {"x": vx, "y": vy, "z": vz}
            row[ax] = G * {"x": px, "y": py, "z": pz}[ax][idx, :]
            weights[name] = (row["x"], row["y"], row["z"])
            dT = face_temp[name] - t_ref_c
            const[name] = -G * area[ax] * dT
            if dT != 0.0:
                # b = G (T_face - T_ref) on the face cells, transformed: rank one as well.
                bm += dT * row["x"][:, None, None] * row["y"][None, :, None] * row["z"][None, None, :]
    bm /= cv
    return ModalBasis(cv, lam, px, py, pz, frac, vx, vy, vz, weights, const, cond, bm, (lx / cv, ly / cv, lz / cv))


def step_coefficients(lam: np.ndarray, pz_top: np.ndarray, gz: np.ndarray, ez: np.ndarray, bm: np.ndarray | None,
                      dt: float, rates: tuple[np.ndarray, np.ndarray, np.ndarray],
                      dtype: np.dtype | type = np.float64) -> StepCoefficients:
    """The coefficients of one exact step of ``dt`` [s] (``lam``: Lambda [1/s]; ``pz_top``: the z
    modes at the top cell; ``gz``: Phi_z^T g / c_v, the laser's z profile; ``ez``: Phi_z(top) /
    c_v, the z profile of a flux into the top layer; ``bm``: the boundary forcing, None when zero;
    ``rates``: Lambda's axis parts, :attr:`ModalBasis.rates`; ``dtype``: that of the stored state,
    which ``w_top_slow`` is stored in too; the decay factors stay float64, since a rounded decay
    would be the same error at every step, one that builds up, where the state's rounding is not)."""
    x = lam * dt
    # exp(-Lambda dt) = exp(-lx dt / c_v) exp(-ly dt / c_v) exp(-lz dt / c_v)
    rx, ry, rz = rates
    decay_xy = np.outer(np.exp(-rx * dt), np.exp(-ry * dt))
    decay_z = np.exp(-rz * dt)
    decay = decay_xy[:, :, None] * decay_z[None, None, :]
    # the whole array at once, then dt where Lambda = 0 (the masked form's values, without its
    # gathers and scatters: the first step of a new dt waits on this)
    gain = np.expm1(-x)
    np.negative(gain, out=gain)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(gain, lam, out=gain)
    np.copyto(gain, dt, where=~(lam > 0.0))
    w_top = gain * pz_top[None, None, :]
    # z modes are sorted by lz; Lambda >= lz/c_v, so the fast ones form the tail.
    n_slow = int(np.count_nonzero(lam[0, 0, :] * dt <= MEMORYLESS))
    return StepCoefficients(
        dt=dt,
        n_slow=n_slow,
        decay_xy=decay_xy,
        decay_z=decay_z,
        decay=decay,
        gain=gain,
        w_top_slow=np.ascontiguousarray(w_top[:, :, :n_slow], dtype=dtype),
        w_laser_fast=(w_top[:, :, n_slow:] * gz[n_slow:]).sum(axis=2),
        w_exchange_fast=(w_top[:, :, n_slow:] * ez[n_slow:]).sum(axis=2),
        gain_b=None if bm is None else gain * bm,
    )
