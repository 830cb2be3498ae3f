"""Test-wide settings: property-based tests draw the same examples on every run (a CI that is
red or green by chance tells nobody anything), and keep no example database in the tree."""

from hypothesis import settings

settings.register_profile("lasertwin", derandomize=True, database=None, print_blob=True)
settings.load_profile("lasertwin")


def pytest_sessionstart(session):
    """Build the fast level's compiled loop once, in the main process, before pytest-xdist starts
    its workers: on a fresh clone numba compiles it (10-25 s of CPU), and two workers compiling
    it at once in the middle of the suite starve the tests that time real processes (the signal
    and interrupt tests)."""
    if hasattr(session.config, "workerinput"):  # an xdist worker: the main process did it
        return
    from lasertwin.apps.trial import warm_up

    warm_up("fast")
