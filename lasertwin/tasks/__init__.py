"""Tasks: the goal of a trial, what its controller must provide, and its metrics.

* :mod:`.protocol`: :class:`~lasertwin.tasks.protocol.Task`, what the loop drives, and the one check
  of the controller a task is given;
* :mod:`.spot`: the paper's task, one spot held on r(t) (:class:`~lasertwin.tasks.spot.Profile`,
  :class:`~lasertwin.tasks.spot.SpotTask`), and its controller's protocol
  (:class:`~lasertwin.tasks.spot.Controller`, fed a :class:`~lasertwin.tasks.spot.ControllerInput`);
* :mod:`.region`: heating a region of interest (controller:
  :class:`~lasertwin.tasks.region.task.RegionController`).

Tasks use the physics and the bench; they never import control (a task states what its
controller must provide, control implements it), the loop or the front-ends.
"""
