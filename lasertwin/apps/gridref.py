"""The grid contract checked against an independent discretisation: the 3-D solver's rise below a
centred, stationary Gaussian spot against the axisymmetric solver's on a far finer (r, z) grid.

Why
---
The Richardson estimate of :mod:`lasertwin.apps.gridcheck` compares a grid with the same grid
halved and assumes the error falls as h^p between them.  On a geometric depth grading the error
is set by the cells' growth and their thickness where the profile curves, and two levels of the
same grading can agree with each other better than either agrees with the converged field.  This
check needs no such assumption: a different solver (:class:`lasertwin.bench.fast.axisym.AxisymSolver`,
rings instead of a square lattice, its own operator and modes) on a grid refined far beyond the
default, whose own error is measured by refining it further (:func:`reference_convergence`).

The case
--------
A Gaussian spot centred on the block (so the 3-D problem is axisymmetric), the beam's default
power (:data:`lasertwin.physics.optics.DEFAULT_POWER_W`, less the surface's Fresnel reflection;
the rise is linear in it, so the relative error is not), held from t = 0 and read at 60 s and at
the study's 90 s (:data:`TIMES_S`).  Both solvers are exact in time, so what differs is the grid.
The reference's cylinder has the radius of the block's half-width and its sides the block's
side condition; in 90 s the heat hardly reaches 10 mm, so the shape of the far sides does not
enter.  Tissues (:data:`CONTRACT_TISSUES`): bone, the weakly absorbing one (1/mu_a = 74 um, so the
source reaches deepest), at its defaults and at the weak end of its ranges (mu_a 1.0e4 1/m, kappa
0.28 W/(m K)), and gelatin, the strongest absorber.  Spots: the study's 1.6, 3 and 6 mm.

What is read (:data:`CONTRACT_DEPTHS_M`)
----------------------------------------
On the beam's axis: the surface peak (the 3-D top-cell map's maximum, the centre cell, which the
camera's T_peak reads), and the depths 1 mm, 3 mm and 5 mm (the region task's recorded dose
section reaches 5 mm), plus every 0.05 mm in between for the profile (:data:`PROFILE_DEPTHS_M`).
The 3-D depth section through the centre is read as :mod:`lasertwin.apps.gridcheck` reads it: by
cubic Lagrange interpolation through the four nearest cell centres in z
(:func:`lasertwin.physics.camera.sample_surface`); ``method="linear"`` reads it as a recording's
section image does (linear between centres).  The reference is read on its axis (4-point
Lagrange in r^2, :class:`lasertwin.bench.fast.rings.RadialSampler`) and by cubic Lagrange through
its own 25-50 um layers.

Error: |T_grid - T_ref| / T_ref at each probe and time, relative to the local rise (every probe is
on the axis, where the rise at 5 mm is still >= 2 % of the surface's after 60 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from lasertwin.bench.fast.axisym import AxisymGrid, AxisymSolver, RadialSampler, gaussian_ring_average
from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from lasertwin.physics.bioheat import BioheatSolver, Boundary, Grid
from lasertwin.physics.camera import sample_surface
from lasertwin.physics.layout import SPECIMEN_SIZE_M
from lasertwin.physics.optics import DEFAULT_POWER_W, gaussian_cell_average, normal_reflectance
from lasertwin.physics.tissue import TISSUE_RANGES, Tissue, get_tissue

__all__ = [
    "BEFORE_GRID_KW",
    "CONTRACT",
    "CONTRACT_DEPTHS_M",
    "CONTRACT_TISSUES",
    "PROFILE_DEPTHS_M",
    "REFERENCE_DEPTH_KW",
    "REFERENCE_RADIAL_KW",
    "SPOT_RADII_M",
    "TIMES_S",
    "AxisCase",
    "DepthError",
    "ReferenceConvergence",
    "contract_cases",
    "depth_error",
    "grid_profile",
    "main",
    "plot_depth_errors",
    "reference_convergence",
    "reference_grid",
    "reference_profile",
    "report",
]

#: The contract: the rise within 1 % of the converged rise where it is read.
CONTRACT = 0.01
#: Read-out times [s]: long heating, and the study's trial length (90 s).
TIMES_S = (60.0, 90.0)
#: The contract's probes on the axis [m]: the surface peak, 1 mm, 3 mm, and 5 mm (the depth the
#: region task records its dose section to).
CONTRACT_DEPTHS_M = (0.0, 1e-3, 3e-3, 5e-3)
#: The profile for the figure and the worst case over the section: every 0.05 mm to 5 mm [m].
PROFILE_DEPTHS_M = tuple(float(z) for z in np.linspace(0.0, 5e-3, 101))
#: The study's spot radii [m]: the ramp's start (d_f = 8 cm), mid-ramp and the hold.
SPOT_RADII_M = (1.6e-3, 3e-3, 6e-3)
#: The reference's rings: 50 um out to 8 mm (a 1.6 mm spot's 2w disc is 64 rings; the heat of
#: 90 s spreads ~5 mm), then growing by 2 % up to 0.25 mm rings.
REFERENCE_RADIAL_KW = dict(core_radius_m=8e-3, core_cell_m=5e-5, radial_growth=1.02, max_radial_cell_m=2.5e-4)
#: The reference's layers: a 0.25 um top layer growing by 5 % up to 50 um (the default grid: 1 um
#: growing by 28 % up to 2.3 mm).
REFERENCE_DEPTH_KW = dict(top_cell_m=0.25e-6, depth_growth=1.05, max_depth_cell_m=5e-5)


def _bone_weak_end() -> Tissue:
    r = TISSUE_RANGES["bone"]
    return get_tissue("bone").with_(name="bone (weak end)", absorption_per_m=r["absorption_per_m"].low,
                                    conductivity_w_per_m_k=r["conductivity_w_per_m_k"].low)


#: name -> a maker of each tissue of the contract (see the module docstring).
CONTRACT_TISSUES: dict[str, Callable[[], Tissue]] = {
    "bone": lambda: get_tissue("bone"),
    "bone (weak end)": _bone_weak_end,
    "gelatin": lambda: get_tissue("gelatin"),
}


@dataclass(frozen=True)
class AxisCase:
    """A centred Gaussian spot held from t = 0, read on the axis.

    Attributes:
        tissue: the specimen.
        spot_radius_m: 1/e^2 radius [m].
        times_s: read-out times [s], increasing.
        depths_m: depths on the axis [m] (0: the surface peak).
        power_w: transmitted power [W].
        boundary: the faces (the study's by default); the sides must be alike (the reference's
            cylinder has one side).
    """

    tissue: Tissue
    spot_radius_m: float
    times_s: tuple[float, ...] = TIMES_S
    depths_m: tuple[float, ...] = CONTRACT_DEPTHS_M
    power_w: float = field(default_factory=lambda: DEFAULT_POWER_W * (1.0 - normal_reflectance()))
    boundary: Boundary = field(default_factory=Boundary)

    def __post_init__(self) -> None:
        if not isinstance(self.tissue, Tissue):
            raise ParameterError("tissue", self.tissue, "a lasertwin.physics.tissue.Tissue")
        check.in_range("spot_radius_m", self.spot_radius_m, 1e-4, 0.02, "m")
        times = tuple(float(check.positive("times_s", t, "s")) for t in self.times_s)
        if not times or any(b <= a for a, b in zip(times, times[1:])):
            raise ParameterError("times_s", self.times_s, "increasing times > 0 [s]")
        depths = tuple(float(check.in_range("depths_m", d, 0.0, 0.01, "m")) for d in self.depths_m)
        if not depths:
            raise ParameterError("depths_m", self.depths_m, "at least one depth in [0, 0.01] m")
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "depths_m", depths)
        check.positive("power_w", self.power_w, "W")


def contract_cases(depths_m: tuple[float, ...] = CONTRACT_DEPTHS_M) -> list[AxisCase]:
    """The contract's cases: every tissue of :data:`CONTRACT_TISSUES` under every spot of
    :data:`SPOT_RADII_M`."""
    return [AxisCase(make(), w, depths_m=depths_m) for make in CONTRACT_TISSUES.values() for w in SPOT_RADII_M]


def _lagrange(nodes: np.ndarray, values: np.ndarray, x: float) -> float:
    """4-point Lagrange interpolation through the nodes around ``x``, held flat outside them."""
    x = float(np.clip(x, nodes[0], nodes[-1]))
    i = int(np.clip(np.searchsorted(nodes, x) - 2, 0, nodes.size - 4))
    idx = range(i, i + 4)
    return float(sum(values[k] * math.prod((x - nodes[m]) / (nodes[k] - nodes[m]) for m in idx if m != k)
                     for k in idx))


def grid_profile(grid: Grid, case: AxisCase, method: str = "cubic") -> np.ndarray:
    """The 3-D solver's rise on the axis [K], shape (times, depths): depth 0 is the surface
    map's maximum, a depth below it the centre's depth section read by ``method`` ("cubic" or
    "linear") interpolation between cell centres."""
    check.choice("method", method, ("cubic", "linear"))
    if not isinstance(grid, Grid):
        raise ParameterError("grid", grid, "a lasertwin.physics.bioheat.Grid")
    solver = BioheatSolver(case.tissue, grid, case.boundary)
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), case.spot_radius_m, case.power_w)
    t0 = case.tissue.initial_temperature_c
    j = int(np.argmin(np.abs(grid.y_centres_m)))
    if abs(grid.y_centres_m[j]) > 1e-12 or abs(grid.x_centres_m[int(np.argmin(np.abs(grid.x_centres_m)))]) > 1e-12:
        raise ParameterError("grid", "no cell centred on x = y = 0", "a cell centred on the axis (odd core)")
    pts = np.column_stack([np.array(case.depths_m), np.zeros(len(case.depths_m))])
    out, done = [], 0.0
    for t in case.times_s:
        solver.step(t - done, irr)
        done = t
        sec = solver.temperature_section_c(j) - t0  # (nx, nz)
        row = np.atleast_1d(sample_surface(grid.z_centres_m, grid.x_centres_m, sec.T, pts, method))
        peak = float(solver.surface_temperature_c().max()) - t0
        out.append(np.where(np.array(case.depths_m) == 0.0, peak, row))
    return np.array(out)


def reference_grid(scale: float = 1.0, size_m: tuple[float, float, float] = SPECIMEN_SIZE_M) -> AxisymGrid:
    """The reference (r, z) grid (:data:`REFERENCE_RADIAL_KW`, :data:`REFERENCE_DEPTH_KW`) over
    the cylinder of the block's half-width and depth, every cell size times ``scale`` (> 1: a
    coarser one, for the reference's own convergence)."""
    s = check.in_range("scale", scale, 0.25, 16.0)
    z = Grid.graded(size_m=size_m, top_cell_m=REFERENCE_DEPTH_KW["top_cell_m"] * s,
                    depth_growth=REFERENCE_DEPTH_KW["depth_growth"],
                    max_depth_cell_m=REFERENCE_DEPTH_KW["max_depth_cell_m"] * s).z_edges_m
    r = REFERENCE_RADIAL_KW
    return AxisymGrid.graded(radius_m=0.5 * min(size_m[:2]), z_edges_m=z, core_radius_m=r["core_radius_m"],
                             core_cell_m=r["core_cell_m"] * s, radial_growth=r["radial_growth"],
                             max_radial_cell_m=r["max_radial_cell_m"] * s)


def reference_profile(grid: AxisymGrid, case: AxisCase) -> np.ndarray:
    """The axisymmetric solver's rise on the axis [K], shape (times, depths) (module docstring)."""
    if not isinstance(grid, AxisymGrid):
        raise ParameterError("grid", grid, "a lasertwin.bench.fast.axisym.AxisymGrid")
    solver = AxisymSolver(case.tissue, grid, case.boundary)
    irr = gaussian_ring_average(grid.r_edges_m, case.spot_radius_m, case.power_w)
    on_axis = RadialSampler(grid, [0.0])
    n = on_axis.columns
    t0 = case.tissue.initial_temperature_c
    out, done = [], 0.0
    for t in case.times_s:
        solver.step(t - done, irr)
        done = t
        field_c = solver.temperature_c() - t0  # (nr, nz)
        axis = (on_axis.matrix[:, :n] @ field_c[:n])[0]
        out.append([_lagrange(grid.z_centres_m, axis, d) for d in case.depths_m])
    return np.array(out)


@dataclass(frozen=True)
class DepthError:
    """A grid's relative error against the reference, on the axis.

    Attributes:
        errors: (times, depths) signed (T_grid - T_ref) / T_ref [-].
        rise_k: (times, depths) the reference's rise [K].
        case: what was solved.
        shape: the 3-D grid's cells.
    """

    errors: np.ndarray
    rise_k: np.ndarray
    case: AxisCase
    shape: tuple[int, int, int]

    @property
    def worst(self) -> float:
        """max |error| over times and depths [-]."""
        return float(np.max(np.abs(self.errors)))

    def at(self, depth_m: float) -> float:
        """max |error| over the times at the probe ``depth_m`` [-] (one of the case's depths)."""
        d = np.array(self.case.depths_m)
        k = np.flatnonzero(np.abs(d - depth_m) < 1e-12)
        if k.size == 0:
            raise ParameterError("depth_m", depth_m, f"one of the case's depths {self.case.depths_m}")
        return float(np.max(np.abs(self.errors[:, k[0]])))


def depth_error(grid: Grid, case: AxisCase, reference: AxisymGrid | None = None, method: str = "cubic",
                reference_rise_k: np.ndarray | None = None) -> DepthError:
    """``grid``'s relative error on ``case`` against the reference (``reference_rise_k``: its
    profile, already solved on ``reference``, default :func:`reference_grid`)."""
    if reference_rise_k is None:
        reference_rise_k = reference_profile(reference_grid() if reference is None else reference, case)
    ref = np.asarray(reference_rise_k, dtype=float)
    mine = grid_profile(grid, case, method)
    if ref.shape != mine.shape:
        raise ParameterError("reference_rise_k", f"shape {ref.shape}", f"shape {mine.shape} (times, depths)")
    return DepthError((mine - ref) / ref, ref, case, grid.shape)


@dataclass(frozen=True)
class ReferenceConvergence:
    """The reference's own discretisation error, from three levels G, G/2, G/4 (each halving).

    Attributes:
        order: observed order p = log2(|T_G - T_G/2| / |T_G/2 - T_G/4|), median over the probes.
        error: (times, depths) the Richardson estimate of the finest level's relative error,
            |T_G/2 - T_G/4| / (2^p - 1) / T_R [-], T_R = T_G/4 + (T_G/4 - T_G/2) / (2^p - 1).
        base_error: (times, depths) level G's, |T_G - T_R| / T_R [-] (mostly measured: T_G
            against T_G/4; the extrapolation adds the finest level's small part).
        shapes: the three levels' (rings, layers).
    """

    order: float
    error: np.ndarray
    base_error: np.ndarray
    shapes: tuple[tuple[int, int], ...]


def reference_convergence(case: AxisCase, base: AxisymGrid | None = None) -> ReferenceConvergence:
    """The reference's convergence on ``case``: ``base`` (default :func:`reference_grid` at
    scale 4, so its finest level is the reference's size), refined twice."""
    g0 = reference_grid(4.0) if base is None else base
    grids = [g0, g0.refined(), g0.refined().refined()]
    t0, t1, t2 = (reference_profile(g, case) for g in grids)
    num, den = np.abs(t0 - t1), np.abs(t1 - t2)
    ok = den > 1e-12 * np.abs(t2).max()
    p = float(np.median(np.log2(num[ok] / den[ok]))) if ok.any() else math.nan
    extrapolated = t2 + (t2 - t1) / (2.0**p - 1.0)
    return ReferenceConvergence(p, np.abs(t2 - extrapolated) / np.abs(extrapolated),
                                np.abs(t0 - extrapolated) / np.abs(extrapolated), tuple(g.shape for g in grids))


#: The grading before this contract (30 % depth growth, 85 x 85 x 35), which the report and the
#: figure show beside the default.
BEFORE_GRID_KW = dict(depth_growth=1.3)


def _rows(grid: Grid, cases: list[AxisCase], refs: list[np.ndarray]) -> dict[str, Any]:
    """Per case and read, the worst error at each contract depth and over the profile."""
    d = np.array(cases[0].depths_m)
    out: dict[str, Any] = {}
    for case, ref in zip(cases, refs):
        label = f"{case.tissue.name}, w = {case.spot_radius_m * 1e3:g} mm"
        row = {}
        for method in ("cubic", "linear"):
            e = depth_error(grid, case, method=method, reference_rise_k=ref)
            row[method] = {"at_m": {f"{z:g}": e.at(z) for z in CONTRACT_DEPTHS_M},
                           "profile_max": e.worst,
                           "profile_max_depth_m": float(d[np.unravel_index(np.argmax(np.abs(e.errors)), e.errors.shape)[1]])}
        out[label] = row
    return out


def report(quick: bool = False) -> dict[str, Any]:
    """The depth contract of the default grid and of the grading before it, against the
    reference, and the reference's own convergence; prints a table and returns the figures.
    ``quick``: the weak end of bone under the 1.6 mm spot only (the worst case), and the
    reference's convergence from a 4x coarser base."""
    import time

    t_cpu = time.process_time()
    cases = contract_cases(PROFILE_DEPTHS_M)
    if quick:
        cases = [c for c in cases if c.tissue.name == "bone (weak end)" and c.spot_radius_m == SPOT_RADII_M[0]]
    ref_grid = reference_grid()
    refs = [reference_profile(ref_grid, c) for c in cases]
    worst_case = AxisCase(_bone_weak_end(), SPOT_RADII_M[0])
    conv = reference_convergence(worst_case, reference_grid(4.0) if quick else ref_grid)
    ref_error = float(conv.error.max() if quick else conv.base_error.max())
    grids = {"default": Grid.default(), "before (depth growth 1.3)": Grid.graded(**BEFORE_GRID_KW)}
    out: dict[str, Any] = {"reference": {"shape": list(ref_grid.shape), "order": conv.order,
                                         "levels": [list(s) for s in conv.shapes], "error": ref_error},
                           "grids": {}}
    print("grid contract against an independent solver: rise on the axis below a centred spot at "
          f"{', '.join(f'{t:g}' for t in TIMES_S)} s, relative to the local rise (contract {100 * CONTRACT:g} %)")
    print(f"  reference: axisymmetric solver on {ref_grid.shape[0]} rings x {ref_grid.shape[1]} layers; "
          f"levels {' -> '.join('x'.join(map(str, s)) for s in conv.shapes)}: order {conv.order:.2f}, "
          f"{'finest level' if quick else 'reference'} within {100 * ref_error:.3f} %")
    for label, g in grids.items():
        rows = _rows(g, cases, refs)
        worst = max(r["cubic"]["profile_max"] for r in rows.values())
        out["grids"][label] = {"shape": list(g.shape), "worst": worst, "cases": rows}
        print(f"  {label}: {'x'.join(map(str, g.shape))} cells, worst {100 * worst:.2f} % "
              f"({'passes' if worst <= CONTRACT else 'FAILS'})")
        print(f"    {'case':<28} {'peak':>6} {'1 mm':>6} {'3 mm':>6} {'5 mm':>6} {'0-5 mm':>7} | linear read: "
              f"{'1 mm':>5} {'3 mm':>5} {'0-5 mm':>6}")
        for name, r in rows.items():
            c, lin = r["cubic"], r["linear"]
            print(f"    {name:<28} " + " ".join(f"{100 * c['at_m'][f'{z:g}']:5.2f}%" for z in CONTRACT_DEPTHS_M)
                  + f" {100 * c['profile_max']:6.2f}% | {100 * lin['at_m']['0.001']:13.2f}% "
                  f"{100 * lin['at_m']['0.003']:4.2f}% {100 * lin['profile_max']:5.2f}%")
    print(f"  {time.process_time() - t_cpu:.1f} s CPU")
    return out


def plot_depth_errors(path: Any, quick: bool = False) -> Any:
    """The figure of docs/physics.md: the error against depth at each read-out time, worst case
    (the weak end of bone under the 1.6 mm spot), the default grading beside the one before it,
    read cubic (the contract) and linear (a recording's section); written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lasertwin.common.files import atomic_write

    case = AxisCase(_bone_weak_end(), SPOT_RADII_M[0], depths_m=PROFILE_DEPTHS_M)
    ref = reference_profile(reference_grid(2.0 if quick else 1.0), case)
    d_mm = 1e3 * np.array(case.depths_m)
    grids = {"default": (Grid.default(), "tab:blue"), "before (depth growth 1.3)": (Grid.graded(**BEFORE_GRID_KW), "tab:red")}
    fig, axes = plt.subplots(1, len(case.times_s), figsize=(4.2 * len(case.times_s), 3.4), sharey=True,
                             squeeze=False, layout="constrained")
    for label, (g, colour) in grids.items():
        for method, style in (("cubic", "-"), ("linear", ":")):
            e = depth_error(g, case, method=method, reference_rise_k=ref).errors
            for k, ax in enumerate(axes[0]):
                ax.plot(d_mm, 100 * e[k], style, color=colour, lw=1.6 if method == "cubic" else 1.0,
                        label=f"{label}, {'x'.join(map(str, g.shape))}" + ("" if method == "cubic" else " (linear read)"))
    for k, ax in enumerate(axes[0]):
        ax.axhspan(-100 * CONTRACT, 100 * CONTRACT, color="0.9", lw=0, zorder=0)
        ax.axhline(0.0, color="0.5", lw=0.6)
        for z in CONTRACT_DEPTHS_M[1:]:
            ax.axvline(1e3 * z, color="0.7", lw=0.6, ls="--")
        ax.set_ylim(-4.0, 4.0)
        ax.set_xlim(0.0, d_mm[-1])
        ax.set_xlabel("depth below the spot's centre [mm]")
        ax.set_title(f"{case.tissue.name}, w = {case.spot_radius_m * 1e3:g} mm, t = {case.times_s[k]:g} s", fontsize=9)
    axes[0][0].set_ylabel("(T_grid - T_ref) / T_ref [%]")
    axes[0][-1].legend(fontsize=7, loc="lower left")
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    finally:
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """``python -m lasertwin.apps.gridref [--quick] [--figure PATH.png]``: :func:`report`, and
    the figure when asked."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m lasertwin.apps.gridref", description=report.__doc__)
    parser.add_argument("--quick", action="store_true", help="the worst case only, coarser reference levels")
    parser.add_argument("--figure", metavar="PATH.png", default=None, help="also write the error-vs-depth figure")
    args = parser.parse_args(argv)
    report(args.quick)
    if args.figure is not None:
        print(f"wrote {plot_depth_errors(args.figure, args.quick)}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
