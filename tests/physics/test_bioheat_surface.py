"""The top map's lateral modes from the stored state (lasertwin.physics.bioheat.surface): numpy's
products and sums to the bit, with and without the exchange's share."""

import numpy as np

from lasertwin.physics.bioheat.surface import top_modes


def test_top_modes_are_numpys_sums_of_products_to_the_bit():
    rng = np.random.default_rng(5)
    top_slow, w_l, qm, w_e, me = (rng.normal(size=(17, 13)) for _ in range(5))
    laser = top_modes(top_slow, w_l, qm, w_e, None)
    assert np.array_equal(laser, top_slow + w_l * qm)
    both = top_modes(top_slow, w_l, qm, w_e, me)
    expected = top_slow + w_l * qm
    expected += w_e * me
    assert np.array_equal(both, expected)
    assert laser.base is None and laser is not top_slow  # a new array
