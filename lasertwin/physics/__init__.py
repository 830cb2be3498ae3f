"""Physics: what the rig is made of, and nothing of goals.

* :mod:`.tissue`: tissue properties and seeded specimen draws;
* :mod:`.bioheat`: the 3-D finite-volume solver of Eq. 1, c_v dT/dt = kappa lap T + mu_a I;
* :mod:`.optics`: the Gaussian beam (Eq. 2), the footprint of a fibre-tip pose, the focus map;
* :mod:`.laser`: the source's power limits and slew;
* :mod:`.camera`: the synthetic FLIR A655sc and its measurements;
* :mod:`.robot`: the MuJoCo Panda with a fibre tip, Pinocchio Cartesian focus control;
* :mod:`.safety`: the interlock; :mod:`.faults`: the fault injector; :mod:`.dose`: thermal dose;
* :mod:`.layout`: where robot, specimen and camera stand;
* :mod:`.evaporation`, :mod:`.air`, :mod:`.exchange`: the switchable exchange of the top face with
  the room (the evaporative sink, the fluctuating h, the array of both the solvers read).

No module here imports the bench, tasks, control, the loop or the front-ends
(tests/test_architecture.py).
"""
