"""The loop: one runner steps a bench under a task and a controller.

* :mod:`.runner`: :func:`~lasertwin.loop.runner.run`, the Python loop;
* :mod:`.compiled`: the fast level's spot trial as one numba loop, tick for tick the numbers of
  the Python loop.
"""
