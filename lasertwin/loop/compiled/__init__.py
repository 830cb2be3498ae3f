"""The compiled loop of the fast level (numba): the spot task under a built-in controller.

* :mod:`.ticks`: :func:`~lasertwin.loop.compiled.ticks.run_ticks`, the ticks, on the same law
  functions the Python classes call;
* :mod:`.pack`: the trial's state by field name (structured records) and its way in and out;
* :mod:`.run`: :func:`~lasertwin.loop.compiled.run.support` (can this run be compiled, else why
  not) and :func:`~lasertwin.loop.compiled.run.run_compiled`.
"""
