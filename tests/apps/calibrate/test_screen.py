"""The unknowns' screen (lasertwin.apps.calibrate.screen)."""

import numpy as np
import pytest

from lasertwin.apps.calibrate.screen import prcc, prcc_threshold, significant
from lasertwin.exceptions import ParameterError


def test_prcc_finds_the_unknowns_that_act_and_only_those():
    """y rises with a (strongly, through a monotone nonlinearity), falls with b, and ignores the
    other eight; PRCC ranks a and b far above the threshold and leaves the rest under it."""
    rng = np.random.default_rng(3)
    n, p = 300, 10
    x = rng.uniform(size=(n, p))
    y = np.exp(3 * x[:, 0]) - 4 * x[:, 1] + 0.3 * rng.standard_normal(n)
    c = prcc(x, y)
    thr = prcc_threshold(n, p)
    assert c[0] > 0.9 and c[1] < -0.7
    assert np.all(np.abs(c[2:]) < thr)
    assert significant([f"u{j}" for j in range(p)], [c], n) == ("u0", "u1")


def test_the_null_spread_matches_the_threshold():
    """With no effect at all, |PRCC| over 200 repeats has the SD the threshold assumes (1 / sqrt(N - p - 1))."""
    rng = np.random.default_rng(4)
    n, p = 60, 5
    cs = np.array([prcc(rng.uniform(size=(n, p)), rng.standard_normal(n))[0] for _ in range(200)])
    assert np.std(cs) == pytest.approx(prcc_threshold(n, p, 1.0), rel=0.2)


def test_bad_input_is_refused():
    with pytest.raises(ParameterError, match="draws"):
        prcc(np.zeros((4, 3)), np.zeros(4))
    with pytest.raises(ParameterError, match="x, y"):
        prcc(np.zeros((10, 2)), np.zeros(9))
