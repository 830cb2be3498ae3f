"""The grid contract against an independent solver (lasertwin.apps.gridref): the default depth
grading within 1 % of the axisymmetric reference where the section is read, the grading before
it outside, and the reference's own error small against 1 % at its measured order."""

from __future__ import annotations

import numpy as np
import pytest

from lasertwin.apps.gridref import (
    BEFORE_GRID_KW,
    CONTRACT,
    CONTRACT_DEPTHS_M,
    SPOT_RADII_M,
    AxisCase,
    contract_cases,
    depth_error,
    grid_profile,
    reference_convergence,
    reference_grid,
    reference_profile,
)
from lasertwin.exceptions import ParameterError
from lasertwin.physics.bioheat import Grid


def _worst_case() -> AxisCase:
    """The contract's worst case: the weak end of bone (least absorbing, least conducting) under
    the 1.6 mm spot, where the section's profile is steepest at 3-5 mm after 60 s."""
    return next(c for c in contract_cases() if c.tissue.name == "bone (weak end)" and c.spot_radius_m == SPOT_RADII_M[0])


@pytest.fixture(scope="module")
def worst_reference() -> tuple[AxisCase, np.ndarray]:
    case = _worst_case()
    return case, reference_profile(reference_grid(), case)


def test_default_grading_within_one_percent_of_the_reference(worst_reference) -> None:
    """Surface peak, 1, 3 and 5 mm below the spot, at 60 and 90 s: within the contract (0.46 %
    measured; the reference's own error is ~0.03 %, so this can fail by 0.5 % before it passes
    wrongly)."""
    case, ref = worst_reference
    err = depth_error(Grid.default(), case, reference_rise_k=ref)
    for z in CONTRACT_DEPTHS_M:
        assert err.at(z) <= CONTRACT, (z, err.errors)
    assert err.at(0.0) <= 0.002  # the surface peak: the depth grading's 1 um top cell


def test_contract_fails_on_the_grading_before(worst_reference) -> None:
    """The 30 % depth growth of before (85 x 85 x 35): 1.13 % off at 5 mm after 60 s, where its
    cells are 1.1-1.5 mm thick; the check sees what its two-level Richardson estimate did not."""
    case, ref = worst_reference
    before = Grid.graded(**BEFORE_GRID_KW)
    assert before.shape[2] == 35
    err = depth_error(before, case, reference_rise_k=ref)
    assert err.at(5e-3) > CONTRACT
    assert err.at(5e-3) > 2.0 * depth_error(Grid.default(), case, reference_rise_k=ref).at(5e-3)


def test_finer_depth_grading_is_closer_to_the_reference(worst_reference) -> None:
    """What the check measures is the depth grading: a gentler growth (1.15) halves the worst
    error below 1 mm, with the lateral grid unchanged."""
    case, ref = worst_reference
    deep = [z for z in CONTRACT_DEPTHS_M if z >= 3e-3]
    coarse = depth_error(Grid.graded(**BEFORE_GRID_KW), case, reference_rise_k=ref)
    fine = depth_error(Grid.graded(depth_growth=1.15), case, reference_rise_k=ref)
    assert max(fine.at(z) for z in deep) < 0.5 * max(coarse.at(z) for z in deep)


def test_linear_read_is_worse_than_cubic_between_coarse_centres(worst_reference) -> None:
    """Read linearly between cell centres (as a recording's section image), the default's 3 mm
    rise is a few per cent off: the interpolation's h^2/8 |T''| on 0.8 mm spacing, not the grid."""
    case, ref = worst_reference
    cubic = depth_error(Grid.default(), case, reference_rise_k=ref)
    linear = depth_error(Grid.default(), case, reference_rise_k=ref, method="linear")
    assert linear.at(3e-3) > 3.0 * cubic.at(3e-3)
    assert linear.at(0.0) == pytest.approx(cubic.at(0.0), abs=1e-15)  # the peak is read the same


def test_reference_converges_at_second_order() -> None:
    """Three levels of the reference's grading, 4x coarser than the reference and halved twice:
    order 2 (the scheme's), and the reference itself within 0.05 % of the extrapolated rise."""
    case = AxisCase(_worst_case().tissue, SPOT_RADII_M[0])
    conv = reference_convergence(case)
    assert 1.9 <= conv.order <= 2.1
    assert conv.base_error.max() > 0.002  # the coarse base is visibly off: the levels differ
    assert conv.error.max() < 5e-4
    ref = reference_profile(reference_grid(), case)
    coarse = reference_profile(reference_grid(4.0), case)
    fine = reference_profile(reference_grid(4.0).refined().refined(), case)
    extrapolated = fine + (fine - reference_profile(reference_grid(4.0).refined(), case)) / (2.0**conv.order - 1.0)
    assert np.max(np.abs(ref / extrapolated - 1.0)) < 5e-4
    assert np.max(np.abs(coarse / extrapolated - 1.0)) > 10.0 * np.max(np.abs(ref / extrapolated - 1.0))


def test_three_d_and_reference_read_the_same_points() -> None:
    """Both read the rise on the axis: it falls with depth and rises with time, and the surface
    peak is the largest value of the 3-D profile."""
    case = AxisCase(_worst_case().tissue, SPOT_RADII_M[2], depths_m=(0.0, 1e-3, 3e-3))
    g = Grid.graded(size_m=(0.04, 0.04, 0.02))
    mine, ref = grid_profile(g, case), reference_profile(reference_grid(2.0, (0.04, 0.04, 0.02)), case)
    for prof in (mine, ref):
        assert np.all(np.diff(prof, axis=1) < 0.0) and np.all(np.diff(prof, axis=0) > 0.0)


def test_bad_inputs_rejected() -> None:
    tissue = _worst_case().tissue
    with pytest.raises(ParameterError, match="times_s"):
        AxisCase(tissue, 1e-3, times_s=(60.0, 30.0))
    with pytest.raises(ParameterError, match="depths_m"):
        AxisCase(tissue, 1e-3, depths_m=(0.02,))
    with pytest.raises(ParameterError, match="grid"):
        grid_profile(Grid.uniform((0.02, 0.02, 0.01), (4, 4, 10)), AxisCase(tissue, 1e-3))
    with pytest.raises(ParameterError, match="grid"):
        reference_profile(Grid.default(), AxisCase(tissue, 1e-3))
    with pytest.raises(ParameterError, match="method"):
        grid_profile(Grid.default(), AxisCase(tissue, 1e-3), method="nearest")
