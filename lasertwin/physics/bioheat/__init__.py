"""Heat conduction in the irradiated tissue block: c_v dT/dt = kappa lap T + mu_a I exp(-mu_a z).

What it models
--------------
A homogeneous rectangular block (the specimen, by default layout.SPECIMEN_SIZE_M = 80 x 80 x 20
mm) whose top face z = 0 is irradiated; z is the depth (positive downward), x and y are the
specimen frame's lateral coordinates, centred on the middle of the top face.  Light transmitted
into the tissue is absorbed by Beer-Lambert's law; scattering is negligible at 10.6 um.  Perfusion
is absent (ex-vivo specimens).  Properties do not depend on temperature, except through the
explicit corrections of :mod:`.corrections` (kappa(T) when the tissue's ``conductivity_per_k`` is
set, and the top face's exchange of :meth:`BioheatSolver.set_exchange`), off by default.

Discretisation (why it is exact in time and fast)
-------------------------------------------------
Finite volumes on a graded rectilinear grid (:class:`Grid`): conservative two-point fluxes
kappa/(distance between centres) between neighbours; at each face a per-unit-area conductance to
the face temperature: fixed -> kappa/(d/2), convective -> 1/(1/h + (d/2)/kappa), insulated -> 0
(d: the width of the cell beside the face).  Because kappa and c_v are uniform and the grid is a
tensor product, the semi-discrete system is a Kronecker sum,

    c_v (Vx(x)Vy(x)Vz) dT/dt = -(Kx(x)Vy(x)Vz + Vx(x)Ky(x)Vz + Vx(x)Vy(x)Kz) (T - T_ref) + S + b,

with 1-D widths V and 1-D stiffness matrices K.  The three 1-D generalised eigenproblems
K phi = lambda V phi (Phi^T V Phi = I) diagonalise it: with T - T_ref = (Phi_x(x)Phi_y(x)Phi_z) c,
every mode obeys dc/dt = -Lambda c + s with Lambda = (lx_i + ly_j + lz_k)/c_v.  A step of dt with
the source held constant is then integrated *exactly*:

    c <- exp(-Lambda dt) c + (1 - exp(-Lambda dt))/Lambda s,

unconditionally stable for any dt (no CFL limit although the top cells are microns thick).  The
laser source is separable, S = Q(x, y) (x) g(z): Q is the cell power (cell-averaged irradiance x
cell area; optics.gaussian_cell_average is exact, so a spot a few cells wide keeps its power) and
g_k = exp(-mu_a z_k) - exp(-mu_a z_{k+1}) is the exact Beer-Lambert fraction absorbed in layer k,
so the total absorbed is P (1 - exp(-mu_a depth)) on any grid.  Its modal transform is
(Phi_x^T Q Phi_y) (x) (Phi_z^T g): two small matmuls per step, never a 3-D transform.

Speed.  The per-step cost is a few passes over the nx*ny*nz modes, so the work went into
making those passes few and short:

* the two separable sources are stored as one state y with c = gain (.) y (gain = (1 -
  exp(-Lambda dt))/Lambda): the laser's, Qm (x) gz (gz = Phi_z^T g/c_v), and the top face's
  exchange (:meth:`BioheatSolver.set_exchange`), a flux into the top cells, Em (x) ez (ez =
  Phi_z(top)/c_v), so the update y <- exp(-Lambda dt) y + Qm gz + Em ez is one pass with no
  temporary whether the exchange is on or not (a change of dt rescales y once);
* a circular spot's cell average is one outer product (its exact erf form), so a
  :class:`lasertwin.physics.optics.SeparableIrradiance` (the full bench's trapezoid of two) is
  transformed with rank-2 products, not two full matrix products (:mod:`.source`); a plain map
  still works;
* z modes with lz dt/c_v > 40 decay by < 4e-18 per step: they keep no memory, equal the last
  source exactly (to double precision), and are neither stored nor stepped (7 of the 35 z modes
  of the default grid at 10 ms);
* the top-cell map is one weighted reduction over the stored z modes plus precomputed
  lateral weights times the last sources (one compiled pass, :mod:`.surface`), followed by
  the lateral transform back to the cells (:mod:`.lateral`), evaluated once per state (the
  exchange at a step's start reads the map the camera read at the last one);
* a second modal part c_h (the initial field after :meth:`BioheatSolver.set_tissue`, and the
  constant boundary forcing b when an ambient or face temperature differs from T_ref) is
  stepped only when non-zero; with the default boundary (ambient = face temperatures = the
  tissue's initial temperature) it is zero.

A numba kernel fuses the per-step passes over the stored modes and the top-cell contraction
into one pass, its sum over the z modes reassociated into vector lanes (the numpy reference gives
the same numbers up to rounding and is tested equal), and the exchange's cell powers are one
compiled pass of the evaporation laws over the top map; what a step costs is printed by
``lasertwin bench solver`` and kept in docs/benchmarks.md.

Energy bookkeeping is exact and costs nothing per step: for piecewise-constant sources the modal
ODE gives the time integral of the state in closed form,  int c dt = (int s dt - (c - c0))/Lambda
(Lambda > 0; a mode with Lambda = 0 exists only in an all-insulated block, where no face loses
heat).  Each face's heat loss is a fixed linear functional of the cell temperatures beside it
(rank one in modal space), so the ledger only accumulates int Qm dt and int Em dt (nx x ny arrays) per step
and evaluates the losses when read.  Stored energy is c_v sum V (T - T_ref).

Chosen values and where they come from
--------------------------------------
* Top surface: effective convection EFFECTIVE_SURFACE_H_W_PER_M2_K = 200 W/(m^2 K) to ambient.
  The lab's FEM code uses effective values of 80-500 W/(m^2 K), which include evaporation
  (docs/parameters.md); 200 is inside that range and matches the prototype figures
  there.  Linearised radiation h_rad = 4 eps sigma T_amb^3 (~6 W/(m^2 K)) can be added; it is off
  by default because the effective coefficient already contains it.
* Sides: free convection FREE_CONVECTION_H_W_PER_M2_K = 10 W/(m^2 K) (free convection is 5-25,
  parameters.md).  Bottom: fixed at ambient; the specimen lies on a table at room temperature.
  Heat hardly reaches either within a 90 s trial (diffusion length ~4 mm), so these matter little.
* Ambient temperature defaults to the tissue's initial temperature; T_ref (the temperature of
  the zero modal state) is the tissue's initial temperature.
* Grid criterion: the top cell must be no thicker than the absorption depth, mu_a dz_0 <= 1
  (it then absorbs at most 1 - 1/e of the power and the top-cell temperature, which is what
  :meth:`BioheatSolver.surface_temperature_c` reports, represents the absorbing layer).  The
  energy is deposited exactly whatever the grid; the criterion guards the surface reading.
* Default grid (:meth:`Grid.default`): the specimen block, 85 x 85 x 37 cells.  Lateral: 0.2 mm
  cells over +-3.1 mm (a 1 mm spot is 10 cells across; 0.1 mm cells growing by 10 % change
  its centre temperature by 0.4 % at 1 s and < 0.11 % from 10 s on) growing by 12 % per cell
  up to 4 mm cells at +-40 mm.  The core's width and the gentle growth are the grid contract's
  (:mod:`lasertwin.apps.gridcheck`): off the axis, out to the 2w disc of the study's 1.6-6 mm spots,
  a narrower core (+-1.25 mm) growing by 20 % was 2 % off the Richardson-extrapolated rise.
  Depth: a 1 um
  top cell (1/mu_a is >= 12 um for every tissue; 1 um also admits a nearly surface-absorbing
  test tissue, mu_a = 1e6 1/m) growing by 28 % per cell up to 2.3 mm cells at 20 mm.  The
  centre temperature of a 1, 3 and 10 mm spot stays within the closed forms' tolerance of
  tests/physics/test_bioheat.py for 1-90 s (the depth grading dominates the error); a 2 um top
  cell already reaches 0.8 % at 1 s, so the 1 um top cell buys a 2x margin for 3 more layers.
  The 28 % is the depth contract's (:mod:`lasertwin.apps.gridref`, against an independent
  solver): the 30 % of before put 1.1-1.5 mm cells at 4-6 mm and was 1.1 % off at 5 mm, the
  depth the region task's dose section reaches, after 60 s in bone.
"""

from .grid import EFFECTIVE_SURFACE_H_W_PER_M2_K, FACE_NAMES, FREE_CONVECTION_H_W_PER_M2_K, STEFAN_BOLTZMANN_W_PER_M2_K4, Boundary, Face, Grid
from .kernel import PRECISIONS
from .solver import BioheatSolver, EnergyLedger

__all__ = [
    "EFFECTIVE_SURFACE_H_W_PER_M2_K",
    "FREE_CONVECTION_H_W_PER_M2_K",
    "STEFAN_BOLTZMANN_W_PER_M2_K4",
    "FACE_NAMES",
    "Grid",
    "Face",
    "Boundary",
    "EnergyLedger",
    "BioheatSolver",
    "PRECISIONS",
]
