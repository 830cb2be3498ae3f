"""The compiled loop of the fast level (numba): the spot task under a built-in controller."""
