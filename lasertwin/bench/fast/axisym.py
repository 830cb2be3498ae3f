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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import eigh_tridiagonal

from lasertwin.common import validate as check
from lasertwin.physics.bioheat import STEFAN_BOLTZMANN_W_PER_M2_K4, Boundary, EnergyLedger, Face, Grid
from lasertwin.exceptions import ParameterError
from lasertwin.physics.layout import SPECIMEN_SIZE_M
from lasertwin.physics.tissue import Tissue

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


def _edges(name: str, value: Any) -> np.ndarray:
    out = check.array(name, value, (None,), unit="m")
    if out.size < 2 or not np.all(np.diff(out) > 0.0) or out[0] != 0.0:
        raise ParameterError(name, f"array of {out.size} edges", "strictly increasing edges from 0 [m]")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class AxisymGrid:
    """Rings and layers: ``r_edges_m`` from 0 (the axis) to R, ``z_edges_m`` from 0 (the
    irradiated surface) to the depth, both in [m]."""

    r_edges_m: np.ndarray
    z_edges_m: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "r_edges_m", _edges("r_edges_m", self.r_edges_m))
        object.__setattr__(self, "z_edges_m", _edges("z_edges_m", self.z_edges_m))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.r_edges_m.size - 1, self.z_edges_m.size - 1)

    @property
    def ring_areas_m2(self) -> np.ndarray:
        """pi (r_{i+1}^2 - r_i^2) [m^2]."""
        return math.pi * np.diff(self.r_edges_m**2)

    @property
    def r_centres_m(self) -> np.ndarray:
        """Representative radius of each ring, sqrt((r_i^2 + r_{i+1}^2)/2) [m]: a field a + b r^2
        takes its ring average there (0 would be the axis; the disc's is r_1/sqrt(2))."""
        e2 = self.r_edges_m**2
        return np.sqrt(0.5 * (e2[1:] + e2[:-1]))

    @property
    def dz_m(self) -> np.ndarray:
        return np.diff(self.z_edges_m)

    @property
    def z_centres_m(self) -> np.ndarray:
        return 0.5 * (self.z_edges_m[1:] + self.z_edges_m[:-1])

    @classmethod
    def graded(cls, *, radius_m: float = 0.5 * min(SPECIMEN_SIZE_M[:2]), z_edges_m: Any = None,
               core_radius_m: float = 1.3e-3, core_cell_m: float = 1e-4, radial_growth: float = 1.05,
               max_radial_cell_m: float = 1e-3) -> "AxisymGrid":
        """Rings of ``core_cell_m`` (the first a disc of half that radius) out to
        ``core_radius_m``, then growing by ``radial_growth`` up to ``max_radial_cell_m``, to
        ``radius_m`` [m]; layers ``z_edges_m`` (default: those of :meth:`Grid.default`)."""
        radius = check.positive("radius_m", radius_m, "m")
        z = Grid.default().z_edges_m if z_edges_m is None else z_edges_m
        g = Grid.graded(size_m=(2.0 * radius, 2.0 * radius, 1.0), core_half_width_m=core_radius_m,
                        core_cell_m=core_cell_m, lateral_growth=radial_growth, max_lateral_cell_m=max_radial_cell_m,
                        top_cell_m=0.5, depth_growth=1.0, max_depth_cell_m=0.5)
        e = g.x_edges_m
        return cls(np.concatenate([[0.0], e[(e > 1e-15) & (e < radius * (1.0 - 1e-12))], [radius]]), z)

    @classmethod
    def from_grid(cls, grid: Grid, **radial: float) -> "AxisymGrid":
        """The rings of :meth:`graded` (keywords: its radial ones) over the nearest side of a 3-D
        block, with its layers.  The depth grading dominates the 3-D grid's error, so sharing it
        keeps the two levels together; the radial grid is finer than the 3-D lateral one
        (0.1 mm rings growing by 5 %: cheap in 2-D), so that what separates the levels is the
        3-D grid's own lateral error."""
        if not isinstance(grid, Grid):
            raise ParameterError("grid", grid, "a lasertwin.physics.bioheat.Grid")
        half = min(-grid.x_edges_m[0], grid.x_edges_m[-1], -grid.y_edges_m[0], grid.y_edges_m[-1])
        if not half > 0.0:
            raise ParameterError("grid", "a block not containing the axis", "lateral edges spanning x = y = 0")
        return cls.graded(radius_m=float(half), z_edges_m=grid.z_edges_m, **radial)

    @classmethod
    def default(cls) -> "AxisymGrid":
        """:meth:`from_grid` of :meth:`lasertwin.physics.bioheat.Grid.default` (radius 40 mm, depth 20 mm)."""
        return cls.from_grid(Grid.default())

    def refined(self) -> "AxisymGrid":
        """Every ring and layer halved (for convergence studies)."""
        def half(e: np.ndarray) -> np.ndarray:
            out = np.empty(2 * e.size - 1)
            out[0::2], out[1::2] = e, 0.5 * (e[1:] + e[:-1])
            return out
        return AxisymGrid(half(self.r_edges_m), half(self.z_edges_m))


def gaussian_ring_average(r_edges_m: np.ndarray, radius_m: float, power_w: float) -> np.ndarray:
    """Ring-averaged irradiance [W/m^2] of I(r) = 2P/(pi w^2) exp(-2 r^2/w^2) on rings with edges
    ``r_edges_m`` (from 0) [m]: exact, the ring's power P (e^{-2 r_i^2/w^2} - e^{-2 r_{i+1}^2/w^2})
    over its area."""
    e = np.exp(r_edges_m * r_edges_m * (-2.0 / (radius_m * radius_m)))
    return (e[:-1] - e[1:]) * (power_w / math.pi) / np.diff(r_edges_m * r_edges_m)


class RadialSampler:
    """Values of a ring map at given radii: 4-point Lagrange interpolation in s = r^2 through the
    rings' representative points (a field that is smooth and even in r is smooth in r^2; a + b r^2
    is read exactly, also on the axis), held flat beyond the outer ring.

    Args:
        grid: the rings.
        radii_m: (n,) radii >= 0 to read [m].
    """

    def __init__(self, grid: AxisymGrid, radii_m: Any) -> None:
        r = check.array("radii_m", radii_m, (None,), min_value=0.0, unit="m")
        s_nodes = grid.r_centres_m**2
        n = s_nodes.size
        order = min(4, n)
        s = np.minimum(r * r, s_nodes[-1])
        i = np.searchsorted(s_nodes, s, side="right") - 1
        start = np.clip(i - (order // 2 - 1), 0, n - order)
        idx = start[:, None] + np.arange(order)[None, :]
        nodes = s_nodes[idx]
        w = np.ones_like(nodes)
        for j in range(order):
            for k in range(order):
                if k != j:
                    w[:, j] *= (s - nodes[:, k]) / (nodes[:, j] - nodes[:, k])
        mat = np.zeros((r.size, n))
        np.add.at(mat, (np.repeat(np.arange(r.size), order), idx.ravel()), w.ravel())
        self.matrix = mat
        self.columns = int(idx.max()) + 1  # rings beyond this one are never read

    def __call__(self, ring_values: np.ndarray) -> np.ndarray:
        return self.matrix @ ring_values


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

    def step(self, dt_s: float, irradiance_w_per_m2: Any) -> None:
        """Advance by ``dt_s`` [s] with the ring-averaged irradiance (nr,) [W/m^2] transmitted into
        the tissue held constant over the step (e.g. :func:`gaussian_ring_average`)."""
        dt = check.positive("dt_s", dt_s, "s")
        irr = check.array("irradiance_w_per_m2", irradiance_w_per_m2, (self.grid.shape[0],), min_value=0.0, unit="W/m^2")
        self.step_power(dt, irr * self._area)

    def step_power(self, dt_s: float, ring_power_w: np.ndarray) -> None:
        """:meth:`step` with the rings' transmitted powers (nr,) [W] (a float64 array the caller
        built; only its shape is checked): one fused pass steps the modes and reads the top rings."""
        q = ring_power_w
        if type(q) is not np.ndarray or q.dtype != np.float64 or q.shape != self._qint.shape:
            raise ParameterError("ring_power_w", f"array of shape {np.shape(q)}", f"float64 of shape {self._qint.shape} [W]")
        decay, gain_gz, gain_b = self._coeffs(dt_s)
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
        lost = {}
        for name, (wr, wz) in self._w_face.items():
            wl = self._wl.get(name)
            if wl is None:
                w = np.outer(wr, wz)
                wl = self._wl[name] = np.divide(w, self._lam, out=np.zeros_like(w), where=self._lam > 0.0)
            lost[name] = self._banked[name] + float(np.vdot(wl, integ)) + self._const[name] * dt_seg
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
        self._banked = dict(ledger.lost_j)
        self._stored0 = ledger.initial_stored_j + (self.stored_energy_j - ledger.stored_j)
