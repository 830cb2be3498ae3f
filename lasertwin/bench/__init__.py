"""The bench: the physics composed and stepped one camera frame at a time, owning no goal.

* :mod:`.signals`: what crosses the bench's boundary (Command, Observation, TickTruth) and the
  camera's latency queue;
* :mod:`.config`: :class:`~lasertwin.bench.config.BenchConfig`, the physics of a bench as data
  (specimen, beam, laser, camera, arm, grid, interlock, faults, seed, fidelity);
* :mod:`.full`: :class:`~lasertwin.bench.full.Bench`, the full level (MuJoCo arm, 3-D solver,
  whole camera);
* :mod:`.fast`: the fast level for the paper's set-up (axisymmetric solver, kinematic arm,
  reduced camera);
* :mod:`.fidelity`: which bench a configuration gets (one config field, ``fidelity``);
* :mod:`.exchange`: the top face's switchable exchange both levels set up at a reset;
* :mod:`.mechanisms`: ``MECHANISMS``, the overrides that switch each switchable mechanism off;
* :mod:`.protocol`: :class:`~lasertwin.bench.protocol.BenchProtocol`, what the loop and the tasks
  use of a bench (both levels satisfy it).

The bench uses the physics and :mod:`lasertwin.common`; it never imports the tasks, control, the
loop or the front-ends.
"""
