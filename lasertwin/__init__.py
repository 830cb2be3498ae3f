"""lasertwin: a digital twin of robotic CO2-laser tissue heating by defocus control.

Modules, one concept each:

* :mod:`lasertwin.physics.tissue`  - tissue properties and seeded specimen draws
* :mod:`lasertwin.physics.bioheat` - 3-D finite-volume solver of c_v dT/dt = kappa lap T + mu_a I
* :mod:`lasertwin.physics.optics`  - Gaussian beam, Eq. 2, footprint of a fibre-tip pose on the tissue
* :mod:`lasertwin.physics.robot`   - MuJoCo Panda with a fibre tip, Pinocchio Cartesian focus control
* :mod:`lasertwin.physics.camera`  - synthetic FLIR A655sc and the measurements of Eq. 3
* :mod:`lasertwin.physics.layout`  - where robot, specimen and camera stand
* :mod:`lasertwin.exceptions` - typed errors
"""

__version__ = "0.1.0"
