"""The grid accuracy contract (lasertwin.gridcheck), in a cheap form."""

from __future__ import annotations

import pytest

from lasertwin.bioheat import Grid
from lasertwin.exceptions import ParameterError
from lasertwin.gridcheck import SPOT_CANDIDATE_GRID_KW, grid_error, spot_case

#: The cheap form: the spot grid's grading on a 24 x 24 x 6 mm block.  The error on the 2w disc
#: is set by the cells near the spot (in 2 s heat spreads < 1 mm), and the worst case of the full
#: benchmark's smallest spot (w = 1.6 mm at 2 s) gives the same figure on this block as on the
#: 80 x 80 x 20 mm one (0.75 % against 0.76 %) at a fraction of the cost.
CHEAP_BLOCK_M = (0.024, 0.024, 0.006)


@pytest.mark.parametrize("radius_m", [1.6e-3])
def test_spot_grid_within_one_percent_on_its_disc(radius_m: float) -> None:
    """The spot task's grid (SPOT_CANDIDATE_GRID_KW until it is the task's default): the rise on
    the 2w disc and down to 3 mm within 1 % of the Richardson-extrapolated rise."""
    grid = Grid.graded(size_m=CHEAP_BLOCK_M, **SPOT_CANDIDATE_GRID_KW)
    err = grid_error(grid, spot_case(radius_m, times_s=(2.0,)))
    assert err.surface <= 0.01
    assert err.depth <= 0.01


def test_bad_levels_rejected() -> None:
    with pytest.raises(ParameterError, match="levels"):
        grid_error(Grid.default(), spot_case(1e-3), levels=4)
