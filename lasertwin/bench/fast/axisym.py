"""Axisymmetric (r, z) form of the exact modal heat solver, for a normal beam on the block's axis.

What it models
--------------
The same physics as :mod:`lasertwin.physics.bioheat` (c_v dT/dt = kappa lap T + mu_a I exp(-mu_a z), no
perfusion, constant properties), for a source that is symmetric about the z axis: a Gaussian spot
of a beam normal to the surface, centred on the axis.  The block is a cylinder of radius R (by
default the half-width of the specimen: the heat of a 90 s trial hardly reaches 4 mm beyond the
spot, so the shape of the far sides does not matter) and the solver is two-dimensional.

Discretisation
--------------
Finite volumes on a graded grid (:class:`AxisymGrid`): rings [r_i, r_{i+1}] (the first a disc)
times layers [z_k, z_{k+1}].  Ring areas A_i = pi (r_{i+1}^2 - r_i^2); between rings i and i+1 the
conductance per unit depth is kappa 2 pi r_{i+1} / d with d = (r_{i+2}^2 - r_i^2) / (4 r_{i+1}), the
distance that makes the discrete flux exact for T = r^2 (on uniform rings it is the spacing; the
ring average of r^2 is (r_i^2 + r_{i+1}^2)/2, which defines the ring's representative radius
:attr:`AxisymGrid.r_centres_m`).  The outer face r = R uses the same rule, (R^2 - r_{n-1}^2)/(4R).
Depth: exactly as bioheat (two-point fluxes between centres; face conductances fixed
kappa/(d/2), convective 1/(1/h + (d/2)/kappa), insulated 0).  The operator is a Kronecker sum,

    c_v (A (x) Dz) dT/dt = -(K_r (x) Dz + A (x) K_z) (T - T_ref) + S + b,

so the two 1-D generalised symmetric eigenproblems K_r phi = l_r A phi and K_z psi = l_z Dz psi
diagonalise it, every mode obeys dc/dt = -Lambda c + s with Lambda = (l_r + l_z)/c_v, and a step
with the source held constant is exact: c <- exp(-Lambda dt) c + (1 - exp(-Lambda dt))/Lambda s.

Source: the ring power of a Gaussian of 1/e^2 radius w is exact, P (exp(-2 r_i^2/w^2) -
exp(-2 r_{i+1}^2/w^2)) (:func:`gaussian_ring_average`); the depth profile is bioheat's exact
Beer-Lambert fraction per layer, so P (1 - exp(-mu_a depth)) is absorbed on any grid.

Boundary: a :class:`lasertwin.physics.bioheat.Boundary`.  top and bottom as in bioheat; the cylinder's
side takes the block's side condition, which must then be the same on its four sides (the
default: free convection).  Energy ledger: as bioheat, in closed form (int c dt = (int s dt - (c -
c0))/Lambda per mode), with the faces "top", "bottom" and "side".

Corrections (off by default): the surface exchange of :meth:`AxisymSolver.set_exchange`
(evaporation, fluctuating convection; ledger terms "evaporation" and "air") and kappa(T) when
the tissue's ``conductivity_per_k`` is not 0, each tick an explicit source from
:func:`lasertwin.bench.fast.extras.extra_source_kernel`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.linalg import eigh_tridiagonal

from lasertwin.common import validate as check
from lasertwin.physics.bioheat import STEFAN_BOLTZMANN_W_PER_M2_K4, Boundary, EnergyLedger, Face
from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import Tissue
from lasertwin.physics.exchange import EXCHANGE_FIELDS
from .extras import extra_source_kernel
from .rings import AxisymGrid, RadialSampler, gaussian_ring_average

try:  # numba fuses the per-step passes; numpy gives the same numbers up to summation order
    from numba import njit as _njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    _njit = None

__all__ = ["AXISYM_FACES", "AxisymGrid", "AxisymSolver", "gaussian_ring_average", "RadialSampler", "step_top_kernel"]

#: The faces of the cylinder: the irradiated top, the bottom on the table, the curved side.
AXISYM_FACES = ("top", "bottom", "side")
_SIDES = ("x_min", "x_max", "y_min", "y_max")
_KELVIN = 273.15
#: Lambda dt beyond which a mode keeps no memory of the last step (as bioheat).
_MEMORYLESS = 40.0


def _step_top_numpy(c, decay, gain_gz, gain_b, prT, pr, pz_top, q, qint, dt, top):
    """c <- decay c + gain_gz (prT q) + gain_b; qint += dt prT q; top <- pr[:n] (c pz_top), n = top.size;
    returns sum(q)."""
    qm = prT @ q
    c *= decay
    c += gain_gz * qm[:, None]
    c += gain_b
    qint += dt * qm
    top[:] = pr[:top.size] @ (c @ pz_top)
    return float(q.sum())


if _njit is not None:

    @_njit(cache=True, nogil=True)
    def _step_top_fused(c, decay, gain_gz, gain_b, prT, pr, pz_top, q, qint, dt, top):  # pragma: no cover
        # the numpy version's operations, its three products through the same BLAS dgemv calls
        # and the modes' update in one vectorised pass
        nr, nz = c.shape
        qm = np.dot(prT, q)
        for a in range(nr):
            qa = qm[a]
            qint[a] += dt * qa
            for b in range(nz):
                c[a, b] = c[a, b] * decay[a, b] + gain_gz[a, b] * qa + gain_b[a, b]
        top[:] = np.dot(pr[:top.size], np.dot(c, pz_top))
        total = 0.0
        for i in range(nr):
            total += q[i]
        return total

    _step_top = _step_top_fused
else:  # pragma: no cover
    _step_top = _step_top_numpy

#: The solver's step (numba when present): step_top_kernel(c, decay, gain_gz, gain_b, prT, pr,
#: pz_top, q, qint, dt, top) -> sum(q), for loops compiled around it (lasertwin.loop.compiled.ticks).
step_top_kernel = _step_top


def _side_face(boundary: Boundary) -> Face:
    faces = [boundary.face(n) for n in _SIDES]
    if any(f != faces[0] for f in faces[1:]):
        raise ParameterError("boundary", "different conditions on the block's four sides",
                             "the same Face on x_min, x_max, y_min, y_max (the cylinder has one side)")
    return faces[0]


def _conductance(face: Face, dist_m: float, kappa: float, h_extra: float = 0.0) -> float:
    """Per unit area [W/(m^2 K)] from a cell's node at ``dist_m`` from the face to the face temperature."""
    if face.kind == "fixed":
        return kappa / dist_m
    h = (face.h_w_per_m2_k if face.kind == "convective" else 0.0) + h_extra
    return 0.0 if h == 0.0 else 1.0 / (1.0 / h + dist_m / kappa)


def _modes(diag: np.ndarray, off: np.ndarray, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of the symmetric tridiagonal K (diag, -off) against diagonal mass M:
    K phi = l M phi, Phi^T M Phi = I."""
    s = 1.0 / np.sqrt(mass)
    if diag.size == 1:
        lam, u = np.array([diag[0] * s[0] ** 2]), np.ones((1, 1))
    else:
        lam, u = eigh_tridiagonal(diag * s * s, -off * s[1:] * s[:-1])
    return np.maximum(lam, 0.0), u * s[:, None]


class AxisymSolver:
    """Exact-in-time modal solver on an :class:`AxisymGrid` (see the module docstring).

    Args:
        tissue: homogeneous tissue; its initial temperature is T_ref.
        grid: rings and layers (default :meth:`AxisymGrid.default`).
        boundary: a bioheat Boundary (default ``Boundary()``), same conditions on the four sides.

    Raises:
        ParameterError: the top layer is thicker than the absorption depth, or the sides differ.
    """

    def __init__(self, tissue: Tissue, grid: AxisymGrid | None = None, boundary: Boundary | None = None) -> None:
        if not isinstance(tissue, Tissue):
            raise ParameterError("tissue", tissue, "a lasertwin.physics.tissue.Tissue")
        grid = AxisymGrid.default() if grid is None else grid
        boundary = Boundary() if boundary is None else boundary
        if not isinstance(grid, AxisymGrid):
            raise ParameterError("grid", grid, "an AxisymGrid")
        if not isinstance(boundary, Boundary):
            raise ParameterError("boundary", boundary, "a lasertwin.physics.bioheat.Boundary")
        self._side = _side_face(boundary)
        self.grid = grid
        self.boundary = boundary
        self.reference_temperature_c = tissue.initial_temperature_c
        self.ambient_c = self.reference_temperature_c if boundary.ambient_c is None else boundary.ambient_c
        self._read_rings = grid.shape[0]
        self._exchange = np.zeros(len(EXCHANGE_FIELDS))  # no exchange until set_exchange
        self._build(tissue)
        self.reset()

    def _build(self, tissue: Tissue) -> None:
        g, b = self.grid, self.boundary
        dz0 = float(g.dz_m[0])
        if tissue.absorption_per_m * dz0 > 1.0:
            raise ParameterError("grid.z_edges_m", f"top layer {dz0:.3g} m thick",
                                 f"<= absorption depth 1/mu_a = {tissue.absorption_depth_m:.3g} m")
        kappa, cv = tissue.conductivity_w_per_m_k, tissue.heat_capacity_j_per_m3_k
        re, area, dz = g.r_edges_m, g.ring_areas_m2, g.dz_m
        radius = float(re[-1])
        faces = {"top": b.top, "bottom": b.bottom, "side": self._side}
        h_rad = 0.0
        if b.top_radiation:
            h_rad = 4.0 * tissue.emissivity * STEFAN_BOLTZMANN_W_PER_M2_K4 * (self.ambient_c + _KELVIN) ** 3
        # radial: conductance per unit depth [W/(m K)]; the side's per unit area times 2 pi R
        d_int = (re[2:] ** 2 - re[:-2] ** 2) / (4.0 * re[1:-1])
        g_r = kappa * 2.0 * math.pi * re[1:-1] / d_int
        g_side = _conductance(self._side, (radius**2 - re[-2] ** 2) / (4.0 * radius), kappa) * 2.0 * math.pi * radius
        diag_r = np.zeros(area.size)
        diag_r[:-1] += g_r
        diag_r[1:] += g_r
        diag_r[-1] += g_side
        # depth: per unit area [W/(m^2 K)], as bioheat
        g_z = kappa / (0.5 * (dz[1:] + dz[:-1]))
        g_top = _conductance(b.top, 0.5 * dz[0], kappa, h_rad)
        g_bot = _conductance(b.bottom, 0.5 * dz[-1], kappa)
        diag_z = np.zeros(dz.size)
        diag_z[:-1] += g_z
        diag_z[1:] += g_z
        diag_z[0] += g_top
        diag_z[-1] += g_bot
        lr, pr = _modes(diag_r, g_r, area)
        lz, pz = _modes(diag_z, g_z, dz)
        if g_side == 0.0:
            lr[0] = 0.0
        if g_top == 0.0 and g_bot == 0.0:
            lz[0] = 0.0
        lam = (lr[:, None] + lz[None, :]) / cv
        frac = -np.diff(np.exp(-tissue.absorption_per_m * g.z_edges_m))
        vr, vz = pr.T @ area, pz.T @ dz  # integral of each mode over its axis
        # faces: loss rate = G_face (T_cell - T_face) summed over the face cells; rank one in modes
        w_face = {"top": (g_top * vr, pz[0, :]), "bottom": (g_bot * vr, pz[-1, :]), "side": (g_side * pr[-1, :], vz)}
        g_face = {"top": g_top * float(area.sum()), "bottom": g_bot * float(area.sum()), "side": g_side * float(dz.sum())}
        t_face = {n: self.ambient_c if f.temperature_c is None else f.temperature_c for n, f in faces.items()}
        bm = np.zeros(lam.shape)
        const = {}
        for name, (wr, wz) in w_face.items():
            dt_face = t_face[name] - self.reference_temperature_c
            const[name] = -g_face[name] * dt_face
            if dt_face != 0.0:
                bm += dt_face * np.outer(wr, wz)
        self.tissue = tissue
        self._cv = cv
        self._lam, self._pr, self._pz = lam, pr, pz
        self._pr = np.ascontiguousarray(pr)
        self._prT = np.ascontiguousarray(pr.T)
        self._pz_top = np.ascontiguousarray(pz[0, :])
        self._gz = (pz.T @ frac) / cv
        self.absorbed_fraction = float(frac.sum())
        self._area = area
        self._energy_w = (cv * vr, vz)
        self._w_face = w_face
        self._const = const
        self._bm = bm / cv if np.any(bm != 0.0) else None
        self._coeff_cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray | None]] = {}
        self._wl: dict[str, np.ndarray] = {}
        # the corrections' constants: conductances between cells, kappa(T)'s beta / 2
        self._g_r, self._g_z = np.ascontiguousarray(g_r), np.ascontiguousarray(g_z)
        self._pzT = np.ascontiguousarray(pz.T)
        self._half_beta = 0.5 * tissue.conductivity_per_k
        self._gain_cv: dict[float, np.ndarray] = {}

    @property
    def read_rings(self) -> int:
        """How many inner top rings each step keeps current (:meth:`inner_surface_c`); the others
        are computed when :meth:`surface_temperature_c` is read.  Default: all."""
        return self._read_rings

    @read_rings.setter
    def read_rings(self, n: int) -> None:
        nr = self.grid.shape[0]
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= nr:
            raise ParameterError("read_rings", n, f"an integer in [1, {nr}]")
        self._read_rings = int(n)
        self._top = (self._pr @ (self._c @ self._pz_top))[:self._read_rings]

    def _coeffs(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(decay, gain * gz, gain * b (zeros without forcing)) for a step of ``dt`` [s] (a few
        sizes cached)."""
        hit = self._coeff_cache.get(dt)
        if hit is None:
            x = self._lam * dt
            gain = np.where(self._lam > 0.0, -np.expm1(-x) / np.where(self._lam > 0.0, self._lam, 1.0), dt)
            # exp(-40) = 4e-18: below double precision against the mode's source, so such modes
            # keep no memory; a decay of exactly 0 also keeps subnormals (slow) out of the state.
            decay = np.where(x > _MEMORYLESS, 0.0, np.exp(-np.minimum(x, _MEMORYLESS)))
            hit = (decay, np.ascontiguousarray(gain * self._gz[None, :]),
                   np.zeros(x.shape) if self._bm is None else gain * self._bm)
            if len(self._coeff_cache) >= 4:
                self._coeff_cache.pop(next(iter(self._coeff_cache)))
            self._coeff_cache[dt] = hit
        return hit

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """t = 0, uniform T_ref, empty ledger."""
        self._c = np.zeros(self._lam.shape)
        self._c0 = np.zeros(self._lam.shape)
        self._top = np.zeros(self._read_rings)  # rise of the inner top rings, kept current by step_power
        self._qint = np.zeros(self._lam.shape[0])
        self._t_seg = 0.0
        self.time_s = 0.0
        self._absorbed_j = 0.0
        self._banked = {n: 0.0 for n in AXISYM_FACES}
        self._stored0 = 0.0
        self._sint = np.zeros(self._lam.shape)  # int s dt of the corrections' modal source
        self._exchange_j = np.zeros(2)  # energy taken out by evaporation, by the air's fluctuation [J]
        self._forcing = np.zeros(self._lam.shape)  # the tick's gain_b with the corrections

    def set_exchange(self, exchange: np.ndarray) -> None:
        """The top face's explicit exchange from now on: a float64 array laid out as
        :data:`lasertwin.physics.exchange.EXCHANGE_FIELDS` (zeros: none, today's solver)."""
        arr = check.array("exchange", exchange, (len(EXCHANGE_FIELDS),))
        self._exchange = np.ascontiguousarray(arr, dtype=np.float64)

    @property
    def corrected(self) -> bool:
        """Whether a step adds the explicit corrections (an exchange set, or kappa(T))."""
        return self._half_beta != 0.0 or self._exchange[0] != 0.0 or self._exchange[5] != 0.0

    def correction_arrays(self, dt_s: float) -> tuple[Any, ...]:
        """What a step hands :func:`lasertwin.bench.fast.extras.extra_source_kernel` after the
        state ``c``, up to ``sint`` and from ``t_ref_c`` on without ``dh`` (the solver's own
        arrays, stepped in place): ((pr, prT, pz, pzT, pz_top, area, dz, g_r, g_z, half_beta,
        inv_cv, gain_cv, gain_b, out, sint), (t_ref_c, exchange, energy))."""
        dt = check.positive("dt_s", dt_s, "s")
        gain_b = self._coeffs(dt)[2]
        gain_cv = self._gain_cv.get(dt)
        if gain_cv is None:
            x = self._lam * dt
            gain = np.where(self._lam > 0.0, -np.expm1(-x) / np.where(self._lam > 0.0, self._lam, 1.0), dt)
            gain_cv = self._gain_cv[dt] = np.ascontiguousarray(gain / self._cv)
        return ((self._pr, self._prT, self._pz, self._pzT, self._pz_top, self._area, self.grid.dz_m, self._g_r, self._g_z,
                 self._half_beta, 1.0 / self._cv, gain_cv, gain_b, self._forcing, self._sint),
                (self.reference_temperature_c, self._exchange, self._exchange_j))

    def step(self, dt_s: float, irradiance_w_per_m2: Any) -> None:
        """Advance by ``dt_s`` [s] with the ring-averaged irradiance (nr,) [W/m^2] transmitted into
        the tissue held constant over the step (e.g. :func:`gaussian_ring_average`)."""
        dt = check.positive("dt_s", dt_s, "s")
        irr = check.array("irradiance_w_per_m2", irradiance_w_per_m2, (self.grid.shape[0],), min_value=0.0, unit="W/m^2")
        self.step_power(dt, irr * self._area)

    def step_power(self, dt_s: float, ring_power_w: np.ndarray, dh_w_per_m2_k: float = 0.0) -> None:
        """:meth:`step` with the rings' transmitted powers (nr,) [W] (a float64 array the caller
        built; only its shape is checked): one fused pass steps the modes and reads the top rings.
        ``dh_w_per_m2_k``: this tick's fluctuation of the top face's h (with an exchange set)."""
        q = ring_power_w
        if type(q) is not np.ndarray or q.dtype != np.float64 or q.shape != self._qint.shape:
            raise ParameterError("ring_power_w", f"array of shape {np.shape(q)}", f"float64 of shape {self._qint.shape} [W]")
        decay, gain_gz, gain_b = self._coeffs(dt_s)
        if self.corrected:
            arrays, (t_ref, exchange, energy) = self.correction_arrays(dt_s)
            extra_source_kernel(self._c, *arrays, dt_s, t_ref, exchange, float(dh_w_per_m2_k), energy)
            gain_b = self._forcing
        total = _step_top(self._c, decay, gain_gz, gain_b, self._prT, self._pr, self._pz_top, q, self._qint, dt_s,
                          self._top)
        self._absorbed_j += dt_s * total * self.absorbed_fraction
        self.time_s += dt_s

    def kernel_arrays(self, dt_s: float) -> tuple[np.ndarray, ...]:
        """What :meth:`step_power` hands :data:`step_top_kernel` for a step of ``dt_s`` [s]:
        (c, decay, gain_gz, gain_b, prT, pr, pz_top, qint, top), the state arrays themselves (a
        compiled loop steps them in place, then reports its clock with :meth:`record_steps`)."""
        decay, gain_gz, gain_b = self._coeffs(check.positive("dt_s", dt_s, "s"))
        return (self._c, decay, gain_gz, gain_b, self._prT, self._pr, self._pz_top, self._qint, self._top)

    @property
    def absorbed_j(self) -> float:
        """Energy absorbed since the reset [J] (the ledger's ``absorbed_j``)."""
        return self._absorbed_j

    def record_steps(self, time_s: float, absorbed_j: float) -> None:
        """Set the clock [s] and the absorbed energy [J] after a compiled loop stepped
        :meth:`kernel_arrays` in place, as :meth:`step_power` would have accumulated them."""
        self.time_s = check.non_negative("time_s", time_s, "s")
        self._absorbed_j = check.finite("absorbed_j", absorbed_j, "J")

    # ---------------------------------------------------------------- read-out
    def temperature_c(self) -> np.ndarray:
        """Ring/layer averages [degC], shape (nr, nz)."""
        return self._pr @ self._c @ self._pz.T + self.reference_temperature_c

    def surface_temperature_c(self) -> np.ndarray:
        """Top-layer ring temperatures [degC], shape (nr,), at :attr:`AxisymGrid.r_centres_m`."""
        if self._top.size == self._lam.shape[0]:
            return self._top + self.reference_temperature_c
        return self._pr @ (self._c @ self._pz_top) + self.reference_temperature_c

    def inner_surface_c(self) -> np.ndarray:
        """The first :attr:`read_rings` top-ring temperatures [degC] (what each step reads out;
        cheaper than the whole :meth:`surface_temperature_c` when fewer rings are read)."""
        return self._top + self.reference_temperature_c

    @property
    def stored_energy_j(self) -> float:
        """c_v sum V (T - T_ref) [J]."""
        er, ez = self._energy_w
        return float(er @ self._c @ ez)

    @property
    def energy(self) -> EnergyLedger:
        """Absorbed, lost per face (top, bottom, side) and stored energy since the reset [J]."""
        dt_seg = self.time_s - self._t_seg
        integ = np.outer(self._qint, self._gz) - (self._c - self._c0)
        if self._bm is not None:
            integ += dt_seg * self._bm
        if self.corrected or self._sint.any():
            integ += self._sint
        lost = {}
        for name, (wr, wz) in self._w_face.items():
            wl = self._wl.get(name)
            if wl is None:
                w = np.outer(wr, wz)
                wl = self._wl[name] = np.divide(w, self._lam, out=np.zeros_like(w), where=self._lam > 0.0)
            lost[name] = self._banked[name] + float(np.vdot(wl, integ)) + self._const[name] * dt_seg
        for name, on, j in (("evaporation", 0, 0), ("air", 5, 1)):
            if self._exchange[on] != 0.0 or self._exchange_j[j] != 0.0:
                lost[name] = float(self._exchange_j[j])
        return EnergyLedger(self._absorbed_j, lost, self.stored_energy_j, self._stored0)

    def set_tissue(self, tissue: Tissue) -> None:
        """New properties from now on, keeping the field (e.g. a step in mu_a); the ledger goes on."""
        if not isinstance(tissue, Tissue):
            raise ParameterError("tissue", tissue, "a lasertwin.physics.tissue.Tissue")
        field = self.temperature_c() - self.reference_temperature_c
        ledger = self.energy
        old = (self.tissue, self._lam, self._pr, self._pz)
        try:
            self._build(tissue)
        except ParameterError:
            self.tissue, self._lam, self._pr, self._pz = old
            raise
        vol = np.outer(self._area, self.grid.dz_m)
        self._c = self._pr.T @ (field * vol) @ self._pz
        self._c0 = self._c.copy()
        self._top = (self._pr @ (self._c @ self._pz_top))[:self._top.size]
        self._qint = np.zeros(self._lam.shape[0])
        self._t_seg = self.time_s
        self._banked = {n: ledger.lost_j[n] for n in AXISYM_FACES}
        self._sint = np.zeros(self._lam.shape)
        self._forcing = np.zeros(self._lam.shape)
        self._stored0 = ledger.initial_stored_j + (self.stored_energy_j - ledger.stored_j)
