"""The fast level: a reduced bench for the paper's set-up (a normal beam on the specimen's axis
where only d_f moves), with the full bench's API.

* :mod:`.bench`: :class:`~lasertwin.bench.fast.bench.FastBench`;
* :mod:`.axisym`: the axisymmetric modal solver on rings;
* :mod:`.extras`: its explicit corrections (surface exchange, kappa(T)), one compiled kernel;
* :mod:`.arm`: the kinematic arm (d_f under the lab's limits and the MuJoCo arm's servo lag);
* :mod:`.camera`: the camera reduced to the pixels the controller reads.
"""
