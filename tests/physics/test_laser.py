"""The laser source (lasertwin.physics.laser): its limits and its slew, on exact arithmetic."""

from __future__ import annotations

import math

import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.laser import LaserConfig, LaserSource


def test_slew_moves_at_the_rate_and_stops_at_the_request() -> None:
    src = LaserSource(LaserConfig(max_power_w=30.0, slew_w_per_s=300.0), power_w=1.0)
    # 300 W/s over a 10 ms frame: 3 W per frame, up and down
    assert src.slew(10.0, 0.01) == pytest.approx(4.0, abs=1e-12)
    assert src.slew(10.0, 0.01) == pytest.approx(7.0, abs=1e-12)
    assert src.slew(10.0, 0.01) == pytest.approx(10.0, abs=1e-12)
    assert src.slew(10.0, 0.01) == pytest.approx(10.0, abs=1e-12)  # reached: stays
    assert src.slew(8.5, 0.01) == pytest.approx(8.5, abs=1e-12)  # within one frame's step
    assert src.slew(0.0, 0.01) == pytest.approx(5.5, abs=1e-12)
    assert src.power_w == pytest.approx(5.5, abs=1e-12)


def test_output_never_exceeds_the_rated_power() -> None:
    src = LaserSource(LaserConfig(max_power_w=2.0), power_w=0.5)  # no slew limit
    assert src.slew(100.0, 0.01) == 2.0
    assert src.slew(1.25, 0.01) == 1.25  # an unlimited slew steps within the frame


def test_the_step_scales_with_the_frame() -> None:
    src = LaserSource(LaserConfig(slew_w_per_s=50.0), power_w=0.0)
    assert src.slew(30.0, 0.1) == pytest.approx(5.0, abs=1e-12)
    assert src.slew(30.0, 0.02) == pytest.approx(6.0, abs=1e-12)


@pytest.mark.parametrize("kw, name", [
    (dict(max_power_w=0.0), "max_power_w"), (dict(max_power_w=250.0), "max_power_w"),
    (dict(slew_w_per_s=0.0), "slew_w_per_s"), (dict(slew_w_per_s=-1.0), "slew_w_per_s"),
    (dict(slew_w_per_s=math.nan), "slew_w_per_s"), (dict(slew_w_per_s=True), "slew_w_per_s"),
])
def test_bad_limits_name_the_parameter(kw: dict, name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        LaserConfig(**kw)
