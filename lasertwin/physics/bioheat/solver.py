"""The exact-in-time modal solver of the heat equation in the block (:class:`BioheatSolver`) and
its energy bookkeeping (:class:`EnergyLedger`, :mod:`.ledger`); see :mod:`lasertwin.physics.bioheat`.  The modal
basis it steps on and the coefficients of a step come from :mod:`lasertwin.physics.bioheat.modes`."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from lasertwin.physics.exchange import EXCHANGE_FIELDS
from lasertwin.physics.tissue import Tissue
from .grid import FACE_NAMES, Boundary, Grid
from .corrections import exchange_modal_source, kirchhoff_modal_source
from .kernel import PRECISIONS, step_and_top, step_and_top_laser, top_of
from .lateral import LateralTransform
from .ledger import EnergyLedger, add_scaled
from .moving import moving_sources
from .modes import StepCoefficients, check_grid, modal_basis, step_coefficients
from .path import PathKernel
from .source import modal_source, modal_sources
from .surface import top_modes

__all__ = ["EnergyLedger", "BioheatSolver"]


class BioheatSolver:
    """Exact-in-time modal solver of the heat equation in the block (see the module docstring).

    Args:
        tissue: homogeneous tissue properties; its initial temperature is T_ref.
        grid: the finite-volume grid (default: :meth:`Grid.default`).
        boundary: face conditions (default: :class:`Boundary` ()).
        precision: one of :data:`.kernel.PRECISIONS`: the stored state's and the per-step transforms'.

    Raises:
        ParameterError: the top cell is thicker than the absorption depth (mu_a dz_0 > 1).
    """

    def __init__(self, tissue: Tissue, grid: Grid | None = None, boundary: Boundary | None = None,
                 precision: str = "float64") -> None:
        if not isinstance(tissue, Tissue):
            raise ParameterError("tissue", tissue, "a lasertwin.physics.tissue.Tissue")
        grid = Grid.default() if grid is None else grid
        boundary = Boundary() if boundary is None else boundary
        for name, value, kind in (("grid", grid, Grid), ("boundary", boundary, Boundary)):
            if not isinstance(value, kind):
                raise ParameterError(name, value, f"a {kind.__name__}")
        self._grid = grid
        self._boundary = boundary
        self._dtype = np.dtype(check.choice("precision", precision, PRECISIONS))
        self._t_ref_c = tissue.initial_temperature_c
        self._ambient_c = self._t_ref_c if boundary.ambient_c is None else boundary.ambient_c
        self._exchange = np.zeros(len(EXCHANGE_FIELDS))  # no exchange until set_exchange
        self._build(tissue)
        self.reset()

    # ---------------------------------------------------------------- construction
    def _build(self, tissue: Tissue) -> None:
        """Eigenbases, source profile and ledger weights for ``tissue`` (state left untouched)."""
        m = modal_basis(tissue, self._grid, self._boundary, self._ambient_c, self._t_ref_c)
        g, cv, px, py, pz, frac = self._grid, m.cv, m.px, m.py, m.pz, m.frac
        self._tissue, self._cv, self._lam, self._rates = tissue, cv, m.lam, m.rates
        self._px, self._py, self._pz = px, py, pz
        # the lateral transforms (.lateral); the per-step ones (source, top map) in the state's precision
        self._lateral = LateralTransform(px, py)
        self._step_lateral = self._lateral if self._dtype == np.float64 else LateralTransform(px, py, self._dtype)
        self._frac = frac
        self._absorbed_fraction = float(frac.sum())
        self._gz = (pz.T @ frac) / cv
        self._pz_top = np.ascontiguousarray(pz[0, :])
        self._ez = self._pz_top / cv  # the z profile of a flux into the top layer
        self._energy_w = (cv * m.vx, m.vy, m.vz)
        self._face_w, self._face_const, self._face_cond = m.face_w, m.face_const, m.face_cond
        self._bm = m.bm if np.any(m.bm != 0.0) else None
        self._widths = (g.dx_m, g.dy_m)
        self._cell_area = np.outer(*self._widths)
        self._cache: dict[float, StepCoefficients] = {}
        # Per-face loss weights divided by Lambda (evaluated lazily, when the ledger is read).
        self._face_w_over_lam: dict[str, np.ndarray] | None = None
        self._half_beta = 0.5 * tissue.conductivity_per_k
        self._path = PathKernel(m.lam, self._gz, self._ez, self._pz_top)

    def _coeffs(self, dt: float) -> StepCoefficients:
        """Step coefficients for ``dt`` (the last few step sizes are cached)."""
        hit = self._cache.get(dt)
        if hit is not None:
            return hit
        entry = step_coefficients(self._lam, self._pz_top, self._gz, self._ez, self._bm, dt, self._rates, self._dtype)
        if len(self._cache) >= 4:
            self._cache.pop(next(iter(self._cache)))
        self._cache[dt] = entry
        return entry

    # ------------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to t = 0, uniform T_ref, empty ledger (the tissue stays as last set)."""
        shape = self._lam.shape
        self._time_s = 0.0
        self._clear_separable(shape)
        self._ch: np.ndarray | None = None  # other part (initial field, boundary forcing)
        self._c0: np.ndarray | None = None  # modal state at the start of the ledger segment
        self._seg_t0 = 0.0
        self._absorbed_j = 0.0
        self._banked_lost = {n: 0.0 for n in FACE_NAMES}
        self._banked_stored0 = 0.0
        self._moving_n: int | None = None  # sub-steps of the last step_moving
        # explicit corrections: int s dt of kappa(T)'s modal source, and the energy the exchange
        # (set_exchange) took out (evaporation, the air's fluctuation) [J]
        self._sint: np.ndarray | None = None
        self._exchange_j = np.zeros(2)
        self.dh_w_per_m2_k = 0.0

    def _clear_separable(self, shape: tuple[int, ...]) -> None:
        """Zero the separable part of the state and its ledger integrals (reset, set_tissue)."""
        # The laser's source qm (x) gz and the exchange's me (x) ez: c = gain(dt_y) * y.  Only
        # the slow z modes of y are stored (shape (nx, ny, n_slow)); the fast ones equal the
        # last modal source.
        self._y = np.zeros(shape, self._dtype)
        self._top_slow: np.ndarray | None = None  # top-cell contraction of self._y, None: stale
        self._y_dt: float | None = None  # the dt that y is scaled for
        self._qm_last = np.zeros(shape[:2])
        self._zeros = np.zeros(shape[:2])  # the exchange's lateral source when it is off (never written)
        self._me_last = self._zeros  # the exchange's last lateral modal source [W]
        self._surface: np.ndarray | None = None  # the top map now, None: stale
        self._qint = np.zeros(shape[:2])  # int Qm dt over the ledger segment
        self._mint = np.zeros(shape[:2])  # int me dt over the ledger segment

    def set_exchange(self, exchange: Any) -> None:
        """The top face's exchange from now on, laid out as :data:`lasertwin.physics.exchange.EXCHANGE_FIELDS`
        (zeros: none); :attr:`dh_w_per_m2_k` is the fluctuation of h in force over a step."""
        self._exchange = np.array(check.array("exchange", exchange, (len(EXCHANGE_FIELDS),)), dtype=np.float64)

    def _correction(self, dt: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(the exchange's lateral modal source [W], kappa(T)'s modal source / c_v) from the state
        now (None: off).  The exchange is a flux into the top cells, separable like the laser's
        source (a lateral map times the z profile ez), so it is stepped in the laser's pass."""
        me = extra = None
        ex = self._exchange
        if ex[0] != 0.0 or ex[5] != 0.0:
            me, energy_w = exchange_modal_source(ex, self.dh_w_per_m2_k, self._surface_now(), self._cell_area,
                                                 self._lateral)
            self._exchange_j += dt * energy_w
        if self._half_beta != 0.0:
            g = self._grid
            extra = kirchhoff_modal_source(self.temperature_c() - self._t_ref_c, (self._px, self._py, self._pz),
                                           (g.dx_m, g.dy_m, g.dz_m), self._tissue.conductivity_w_per_m_k,
                                           self._half_beta) / self._cv
        return me, extra

    @property
    def explicit_corrections(self) -> bool:
        """Whether a step evaluates explicit corrections from the state at its start (the
        exchange of :meth:`set_exchange`, kappa(T)): :meth:`step_path` holds them over its whole
        path, so it is n steps only while this is False."""
        return bool(self._exchange[0] != 0.0 or self._exchange[5] != 0.0 or self._half_beta != 0.0)

    @property
    def grid(self) -> Grid:
        return self._grid

    @property
    def boundary(self) -> Boundary:
        return self._boundary

    @property
    def tissue(self) -> Tissue:
        return self._tissue

    @property
    def time_s(self) -> float:
        return self._time_s

    @property
    def reference_temperature_c(self) -> float:
        """T_ref: the temperature of the zero state (the tissue's initial temperature) [degC]."""
        return self._t_ref_c

    @property
    def ambient_c(self) -> float:
        return self._ambient_c

    @property
    def absorbed_fraction(self) -> float:
        """Fraction of the transmitted power absorbed in the block: 1 - exp(-mu_a depth)."""
        return self._absorbed_fraction

    def step(self, dt_s: float, irradiance: Any) -> None:
        """Advance by ``dt_s`` [s] with ``irradiance`` held constant over the step.

        Args:
            dt_s: time step, finite and > 0 [s]; any size is stable and exact in time.
            irradiance: (nx, ny) array of cell-averaged irradiance transmitted into the tissue
                [W/m^2] (>= 0, finite), a :class:`lasertwin.physics.optics.SeparableIrradiance`
                of that shape, or an object with ``cell_average_w_per_m2(x_edges_m,
                y_edges_m) -> (nx, ny)`` (e.g. the optics beam footprint).

        Raises:
            ParameterError: bad ``dt_s`` or ``irradiance``; the state is then unchanged.
        """
        dt = dt_s if type(dt_s) is float and 0.0 < dt_s < math.inf else check.positive("dt_s", dt_s, "s")
        qm, power_w = modal_source(irradiance, self._grid, self._cell_area, self._step_lateral, self._widths)
        self._advance(dt, qm, power_w)

    def _advance(self, dt: float, qm: np.ndarray, power_w: float) -> None:
        """The state update of :meth:`step` with validated ``dt`` [s], the cell powers' lateral
        modal transform ``qm`` [W] and their sum ``power_w`` [W]."""
        me, extra = self._correction(dt)
        co = self._scaled_for(dt)
        k = co.n_slow
        top = np.empty(qm.shape)
        # One pass updates the modes with both sources (the laser's alone with no exchange) and
        # contracts them to the top-cell map (read out every step by the camera).
        if me is None:
            step_and_top_laser(self._y, co.decay_xy, co.decay_z, qm, self._gz[:k], co.w_top_slow, top)
        else:
            step_and_top(self._y, co.decay_xy, co.decay_z, qm, self._gz[:k], me, self._ez[:k], co.w_top_slow, top)
        self._top_slow = top
        self._qm_last = qm
        self._me_last = self._zeros if me is None else me
        if me is not None:
            add_scaled(self._mint, dt, me)
        self._step_other(co, extra, dt)
        add_scaled(self._qint, dt, qm)
        self._absorbed_j += dt * power_w * self._absorbed_fraction
        self._time_s += dt
        self._surface = None

    def _scaled_for(self, dt: float) -> StepCoefficients:
        """The coefficients of ``dt``, with y rescaled for it first if it was scaled for another."""
        co = self._coeffs(dt)
        if self._y_dt != dt:
            y_full = self._y_full()
            if self._y_dt is not None:
                y_full *= self._coeffs(self._y_dt).gain / co.gain
                co = self._coeffs(dt)  # the lookup above may have evicted dt
            self._y = np.ascontiguousarray(y_full[:, :, :co.n_slow], dtype=self._dtype)
            self._y_dt = dt
            self._top_slow = None
        return co

    def _step_other(self, co: StepCoefficients, extra: np.ndarray | None, dt: float) -> None:
        """Step the other modal part c_h over ``dt`` (its coefficients ``co``) with kappa(T)'s source ``extra``."""
        if self._ch is not None or self._bm is not None or extra is not None:
            if self._ch is None:
                self._ch = np.zeros(self._lam.shape)
            self._ch *= co.decay
            if co.gain_b is not None:
                self._ch += co.gain_b
            if extra is not None:
                self._ch += co.gain * extra
                self._sint = dt * extra if self._sint is None else self._sint + dt * extra

    def step_path(self, substep_s: float, sources: Any, detector_time_constant_s: float = 0.0) -> np.ndarray | None:
        """Advance by n = len(``sources``) sub-steps of ``substep_s`` [s], sub-step k with
        ``sources[k]`` (anything :meth:`step` takes) held over it, in one modal update
        (:mod:`.path`): the state and the ledger of n calls of :meth:`step`, to rounding, except
        that the explicit corrections (the exchange, kappa(T)) are evaluated once, from the state
        at the start, and held over the path, as one :meth:`step` of n h holds them.

        Returns, for ``detector_time_constant_s`` tau > 0, the top map seen through the
        first-order lag over the path [degC]: a reading R of the top map at the start is
        e^(-n h / tau) R + this map at the end (exact for the modes' exponentials); else None.

        Raises:
            ParameterError: bad arguments; the state is then unchanged.
        """
        h = check.positive("substep_s", substep_s, "s")
        tau = check.non_negative("detector_time_constant_s", detector_time_constant_s, "s")
        qm, power_w = modal_sources(sources, self._grid, self._cell_area, self._lateral)
        n, path = qm.shape[0], self._path
        dt = n * h
        lag = None
        # the state at the start: read in its stored form when it is scaled for h already, else built
        c0 = self._modal_state() if tau > 0.0 and self._y_dt != h else None
        me, extra = self._correction(dt)
        k = self._scaled_for(h).n_slow
        co_h, co_t = self._coeffs(h), self._coeffs(dt)
        pc = path.coefficients(h, n, k, co_h.gain, co_t.gain, co_t.decay)
        if tau > 0.0:
            w = path.lag_weights(h, n, k, tau, co_h.gain, co_t.gain, pc.geometric)
            start = path.initial_top(w, c0) if c0 is not None else path.initial_top_stored(
                w, self._y, self._qm_last, None if self._me_last is self._zeros else self._me_last, self._ch)
        laser = path.advance(self._y, pc, qm, me)
        if tau > 0.0:
            held = None if (self._bm is None and extra is None) else \
                (0.0 if self._bm is None else self._bm) + (0.0 if extra is None else extra)
            top = path.lagged_top(w, start, laser, qm, me, held)
            lag = self._lateral.to_cells(top) + self._t_ref_c * (1.0 - w.fade)
        self._top_slow = None
        self._qm_last, self._me_last = qm[-1], (self._zeros if me is None else me)
        if me is not None:
            add_scaled(self._mint, dt, me)
        self._step_other(co_t, extra, dt)
        add_scaled(self._qint, h, qm.sum(axis=0))
        self._absorbed_j += h * power_w * self._absorbed_fraction
        self._time_s += dt
        self._surface = None
        return lag

    def step_moving(self, dt_s: float, start: Any, end: Any, *, max_shift_fraction: float = 0.25,
                    max_substeps: int = 64) -> int:
        """Advance by ``dt_s`` [s] while a circular Gaussian spot moves from ``start`` to ``end``
        (objects with ``centre_m``, ``spot_radius_m``, ``transmitted_power_w``, e.g. a
        :class:`lasertwin.physics.optics.Footprint`), in the sub-steps of
        :func:`lasertwin.physics.bioheat.moving.moving_sources` (their rule, the arguments and the
        limits are there); returns the number of sub-steps taken.

        Raises:
            ParameterError: bad arguments; the state is then unchanged.
        """
        n, h, sources = moving_sources(self._grid, dt_s, start, end, max_shift_fraction, max_substeps, self._moving_n)
        for q in sources:
            self.step(h, q)
        self._moving_n = n
        return n

    # ---------------------------------------------------------------- read-out
    def _y_full(self) -> np.ndarray:
        """y with every z mode: the stored slow ones, and the fast ones (= the last modal source)."""
        y = np.empty(self._lam.shape)
        k = self._y.shape[2]
        y[:, :, :k] = self._y
        y[:, :, k:] = self._qm_last[:, :, None] * self._gz[k:] + self._me_last[:, :, None] * self._ez[k:]
        return y

    def _modal_state(self) -> np.ndarray:
        c = np.zeros(self._lam.shape)
        if self._y_dt is not None:
            c = self._coeffs(self._y_dt).gain * self._y_full()
        if self._ch is not None:
            c += self._ch
        return c

    def temperature_c(self) -> np.ndarray:
        """Full field [degC], shape (nx, ny, nz): cell-average temperatures."""
        c = self._modal_state()
        t = np.einsum("ia,jb,kc,abc->ijk", self._px, self._py, self._pz, c, optimize=True)
        return t + self._t_ref_c

    def temperature_section_c(self, y_index: int) -> np.ndarray:
        """Depth section [degC], shape (nx, nz): the cells of row ``y_index`` of the full field
        (what ``temperature_c()[:, y_index, :]`` gives, without building the whole field)."""
        ny = self._grid.shape[1]
        if isinstance(y_index, bool) or not isinstance(y_index, (int, np.integer)) or not 0 <= y_index < ny:
            raise ParameterError("y_index", y_index, f"an integer in [0, {ny - 1}]")
        c = self._modal_state()
        cy = np.einsum("b,abc->ac", self._py[int(y_index)], c, optimize=True)
        return self._px @ cy @ self._pz.T + self._t_ref_c

    def surface_temperature_c(self) -> np.ndarray:
        """Top-layer map [degC], shape (nx, ny): the temperatures of the top cells (centre depth
        dz_0/2, a micron on the default grid), on the lateral cell centres of :attr:`grid` (a new
        array; the map is evaluated once per state)."""
        return self._surface_now().copy()

    def _surface_now(self) -> np.ndarray:
        """The top map of the state now, evaluated once per state (not to be written to)."""
        if self._surface is not None:
            return self._surface
        if self._y_dt is not None:
            co = self._coeffs(self._y_dt)
            if self._top_slow is None:
                self._top_slow = top_of(co.w_top_slow, self._y)
            top = top_modes(self._top_slow, co.w_laser_fast, self._qm_last, co.w_exchange_fast,
                            None if self._me_last is self._zeros else self._me_last)
        else:
            top = np.zeros(self._lam.shape[:2])
        if self._ch is not None:
            top = top + self._ch @ self._pz_top
        self._surface = self._step_lateral.to_cells(top, self._t_ref_c)
        return self._surface

    def surface_coordinates_m(self) -> tuple[np.ndarray, np.ndarray]:
        """(x centres, y centres) [m] of :meth:`surface_temperature_c`, specimen frame."""
        return self._grid.x_centres_m, self._grid.y_centres_m

    def _stored(self, c: np.ndarray) -> float:
        ex, ey, ez = self._energy_w
        return float(ex @ (c @ ez) @ ey)

    @property
    def stored_energy_j(self) -> float:
        """c_v sum V (T - T_ref) [J]."""
        return self._stored(self._modal_state())

    @property
    def energy(self) -> EnergyLedger:
        """Energy bookkeeping since the last reset (exact; evaluated now, O(cells) per face)."""
        c = self._modal_state()
        lost = dict(self._banked_lost)
        lost.update({k: float(v + self._segment_loss(k, c)) for k, v in lost.items() if k in self._face_w})
        for i, (name, flag) in enumerate((("evaporation", 0), ("air", 5))):
            if self._exchange[flag] != 0.0 or self._exchange_j[i] != 0.0:
                lost[name] = float(self._exchange_j[i])
        return EnergyLedger(self._absorbed_j, lost, self._stored(c), self._banked_stored0)

    def _segment_loss(self, name: str, c: np.ndarray) -> float:
        """Heat lost through face ``name`` since the start of the ledger segment [J]."""
        if self._face_w_over_lam is None:
            self._face_w_over_lam = {}
        wl = self._face_w_over_lam.get(name)
        if wl is None:
            wx, wy, wz = self._face_w[name]
            w = wx[:, None, None] * wy[None, :, None] * wz[None, None, :]
            wl = np.divide(w, self._lam, out=np.zeros_like(w), where=self._lam > 0.0)
            self._face_w_over_lam[name] = wl
        dt_seg = self._time_s - self._seg_t0
        # int c dt = (int s dt - (c - c0)) / Lambda, mode by mode
        integ = self._qint[:, :, None] * self._gz[None, None, :] + self._mint[:, :, None] * self._ez[None, None, :] - c
        if self._c0 is not None:
            integ += self._c0
        if self._bm is not None:
            integ += dt_seg * self._bm
        if self._sint is not None:
            integ += self._sint
        return float(np.vdot(wl, integ)) + self._face_const[name] * dt_seg

    # ---------------------------------------------------------------- tissue change
    def set_tissue(self, tissue: Tissue) -> None:
        """Change the tissue properties now, keeping the temperature field (e.g. a step in mu_a).

        The eigenbases are rebuilt and the current field is projected on them (exact: the modal
        basis is complete).  T_ref, the ambient and the boundary stay as they were; the ledger
        carries on (losses so far are banked).

        Raises:
            ParameterError: not a Tissue, or the grid is too coarse for its absorption depth.
        """
        if not isinstance(tissue, Tissue):
            raise ParameterError("tissue", tissue, "a lasertwin.physics.tissue.Tissue")
        check_grid(tissue, self._grid)
        field_c = self.temperature_c() - self._t_ref_c
        ledger = self.energy
        self._build(tissue)
        g = self._grid
        vol = g.dx_m[:, None, None] * g.dy_m[None, :, None] * g.dz_m[None, None, :]
        c = np.einsum("ai,bj,ck,abc->ijk", self._px, self._py, self._pz, field_c * vol, optimize=True)
        self._clear_separable(c.shape)
        self._ch = c
        self._c0 = c.copy()
        self._seg_t0 = self._time_s
        self._sint = None
        self._banked_lost = {n: ledger.lost_j[n] for n in FACE_NAMES}
        # Stored energy can change at the switch (c_v changes with the same T): the ledger's
        # initial stored energy moves so that its balance still closes.
        self._banked_stored0 = ledger.initial_stored_j + (self._stored(c) - ledger.stored_j)
