"""Control: the laws that turn what a task observes into a command.

* :mod:`.builtin`: the paper's adaptive law (Eq. 3), a PI and a fixed focus;
* :mod:`.plugins`: loading a user's controller by ``module:Class`` or ``file.py:Class``;
* :mod:`.region`: the region controllers and the planner on the linear twin.
"""
