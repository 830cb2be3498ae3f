import math

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import TISSUE_NAMES, TISSUE_RANGES, get_tissue, sample_specimen


@pytest.mark.parametrize("name", TISSUE_NAMES)
def test_defaults_lie_in_their_ranges_and_have_sources(name):
    tissue = get_tissue(name)
    for prop, rng in TISSUE_RANGES[name].items():
        assert rng.low <= getattr(tissue, prop) <= rng.high
        assert rng.source


def test_water_rich_tissues_absorb_more_than_bone():
    # mu_a at 10.6 um scales with water content: bone (10-20 % water) absorbs least.
    bone = get_tissue("bone").absorption_per_m
    assert all(get_tissue(n).absorption_per_m > 3 * bone for n in ("gelatin", "liver", "muscle"))


def test_diffusivity_is_kappa_over_cv():
    t = get_tissue("gelatin")
    assert math.isclose(t.diffusivity_m2_per_s, 0.57 / 4.2e6, rel_tol=1e-12)
    assert math.isclose(t.absorption_depth_m, 1 / 8.1e4, rel_tol=1e-12)


@pytest.mark.parametrize("name", TISSUE_NAMES)
def test_specimens_are_seeded_and_inside_ranges(name):
    a = [sample_specimen(name, np.random.default_rng(7)) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(1)
    draws = [sample_specimen(name, rng) for _ in range(200)]
    for prop, r in TISSUE_RANGES[name].items():
        values = np.array([getattr(d, prop) for d in draws])
        assert values.min() >= r.low and values.max() <= r.high
        # uniform draws: 200 samples span most of the range
        assert values.max() - values.min() > 0.9 * (r.high - r.low)
    assert len({d.conductivity_w_per_m_k for d in draws}) == 200


def test_unknown_tissue_names_the_choices():
    with pytest.raises(ParameterError, match="tissue='kidney'.*'gelatin'"):
        get_tissue("kidney")


@pytest.mark.parametrize(
    "field,value",
    [
        ("conductivity_w_per_m_k", 0.0),
        ("conductivity_w_per_m_k", -0.5),
        ("heat_capacity_j_per_m3_k", float("nan")),
        ("absorption_per_m", float("inf")),
        ("emissivity", 1.2),
        ("emissivity", 0.0),
        ("initial_temperature_c", float("nan")),
    ],
)
def test_bad_properties_raise_naming_field_value_and_range(field, value):
    base = get_tissue("liver")
    with pytest.raises(ValueError) as err:
        base.with_(**{field: value})
    msg = str(err.value)
    assert field in msg and "allowed" in msg and repr(value) in msg


def test_sample_needs_a_generator():
    with pytest.raises(ParameterError, match="rng"):
        sample_specimen("bone", 42)  # type: ignore[arg-type]


def test_kappa_temperature_coefficient_and_wet_fraction_are_off_and_not_drawn():
    """The two later properties default to off (beta 0, fully wet), are validated, have a prior
    per tissue, and leave every specimen draw of the other properties as it was."""
    import numpy as np

    from lasertwin.physics.tissue import EXTRA_RANGES, TISSUE_NAMES, TISSUE_RANGES, Tissue, get_tissue, sample_specimen

    for name in TISSUE_NAMES:
        t = get_tissue(name)
        assert t.conductivity_per_k == 0.0 and t.wet_fraction == 1.0
        assert set(EXTRA_RANGES[name]) == {"conductivity_per_k", "wet_fraction"}
        assert "conductivity_per_k" not in TISSUE_RANGES[name]
        s = sample_specimen(name, np.random.default_rng(3))
        rng = np.random.default_rng(3)
        order = ("conductivity_w_per_m_k", "heat_capacity_j_per_m3_k", "absorption_per_m", "emissivity", "initial_temperature_c")
        drawn = {p: float(rng.uniform(TISSUE_RANGES[name][p].low, TISSUE_RANGES[name][p].high)) for p in order}
        assert {p: getattr(s, p) for p in drawn} == drawn  # the same draws, in the same order
        assert s.conductivity_per_k == 0.0 and s.wet_fraction == 1.0
    assert EXTRA_RANGES["gelatin"]["wet_fraction"].low == 1.0  # agar gel stays wet
    with pytest.raises(ParameterError, match="conductivity_per_k"):
        get_tissue("liver").with_(conductivity_per_k=0.05)
    with pytest.raises(ParameterError, match="wet_fraction"):
        Tissue("x", 0.5, 4e6, 1e4, 0.95, wet_fraction=1.5)
