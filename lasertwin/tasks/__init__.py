"""Tasks: the goal of a trial, what its controller must provide, and its metrics.

* :mod:`.spot`: the paper's task, one spot held on r(t) (:class:`~lasertwin.tasks.spot.Profile`,
  :class:`~lasertwin.tasks.spot.SpotTask`);
* :mod:`.region`: heating a region of interest.

Tasks use the physics and the bench; they never import the loop or the front-ends.
"""
