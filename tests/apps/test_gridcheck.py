"""The grid accuracy contract (lasertwin.apps.gridcheck), in a cheap form."""

from __future__ import annotations

import pytest

from lasertwin.physics.bioheat import Grid
from lasertwin.exceptions import ParameterError
from lasertwin.apps.gridcheck import CONTRACT_ORDER, grid_error, spot_case

#: The cheap form: the default grid's grading on a 24 x 24 x 6 mm block.  The error on the 2w
#: disc is set by the cells near the spot (in 2 s heat spreads < 1 mm), and the worst case of the
#: full benchmark (the smallest spot, w = 1.6 mm, at 2 s) gives the same figure on this block as
#: on the 80 x 80 x 20 mm one at a fraction of the cost.
CHEAP_BLOCK_M = (0.024, 0.024, 0.006)


@pytest.mark.parametrize("radius_m", [1.6e-3])
def test_spot_grid_within_one_percent_on_its_disc(radius_m: float) -> None:
    """The spot task's default grading: the rise on the 2w disc and down to 3 mm within 1 % of
    the Richardson-extrapolated rise (the narrower, faster-growing grading of before is 1.3 %)."""
    grid = Grid.graded(size_m=CHEAP_BLOCK_M)
    err = grid_error(grid, spot_case(radius_m, times_s=(2.0,)), order=CONTRACT_ORDER)
    assert err.surface <= 0.01
    assert err.depth <= 0.01


def test_bad_levels_rejected() -> None:
    with pytest.raises(ParameterError, match="levels"):
        grid_error(Grid.default(), spot_case(1e-3), levels=4)
