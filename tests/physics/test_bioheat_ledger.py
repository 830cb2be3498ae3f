"""The ledger's running integrals: add_scaled is numpy's ``total += dt * rate`` to the bit, for a
rate in float64 and in float32 (the product in the rate's precision, as numpy takes a Python
float), so the solver's energy ledger is the same as with the numpy form."""

from __future__ import annotations

import numpy as np
import pytest

from lasertwin.physics.bioheat.ledger import add_scaled


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_add_scaled_is_numpys_in_place_sum_to_the_bit(dtype):
    rng = np.random.default_rng(5)
    total = rng.standard_normal((13, 11))
    reference = total.copy()
    for k in range(40):
        rate = rng.standard_normal((13, 11)).astype(dtype)
        dt = 0.01 * (1 + k % 3)
        reference += dt * rate
        add_scaled(total, dt, rate)
    assert total.dtype == np.float64
    assert np.array_equal(total, reference)
