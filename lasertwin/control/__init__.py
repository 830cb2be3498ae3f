"""Control: the laws that turn what a task observes into a command.

Each law satisfies its task's controller protocol (:class:`lasertwin.tasks.spot.Controller`,
:class:`lasertwin.tasks.region.task.RegionController`); control may use the tasks' public types
(the profile, the region, the measurements), never the loop or the front-ends.

* :mod:`.builtin`: the paper's adaptive law (Eq. 3), a PI and a fixed focus;
* :mod:`.plugins`: loading a user's controller by ``module:Class`` or ``file.py:Class``;
* :mod:`.region`: the region controllers and the planner on the linear twin.
"""
