"""exp_map_in_place: exp to within the algorithm's half ulp everywhere, libm's bits where libm is
glibc's FMA build (x86-64 with FMA), libm's own path outside the fast domain; its table against
2^(i/N) in exact decimal arithmetic."""

from __future__ import annotations

import platform
from decimal import Decimal, localcontext
from pathlib import Path

import numpy as np
import pytest

from lasertwin.common.vexp import FAST_DOMAIN, exp_map_in_place, power_of_two_table


def _glibc_with_fma() -> bool:
    name, version = platform.libc_ver()
    if name != "glibc" or platform.machine() != "x86_64" or tuple(map(int, version.split(".")[:2])) < (2, 28):
        return False
    cpuinfo = Path("/proc/cpuinfo")
    return cpuinfo.exists() and " fma " in cpuinfo.read_text()


def _arguments() -> np.ndarray:
    rng = np.random.default_rng(11)
    rows = [rng.uniform(-s, s, 20_000) for s in (1e-300, 1e-20, 1e-8, 1e-3, 0.5, 1.0, 8.0, 100.0, 511.999)]
    edges = [0.0, -0.0, 5e-324, 2.0 ** -54, -(2.0 ** -54), np.log(2.0), 1.0, -1.0, 0.5 * np.log(2.0) / 128]
    return np.concatenate([np.concatenate(rows), np.resize(edges, 20_000)]).reshape(-1, 400)


def test_within_half_an_ulp_of_exp_plus_libms_own_error():
    # libm and the algorithm are each within ~0.51 ulp of exp: two roundings apart at most 1 ulp
    x = _arguments()
    got = x.copy()
    exp_map_in_place(got)
    ref = np.exp(x)
    assert np.all(np.abs(got - ref) <= np.spacing(ref))


@pytest.mark.skipif(not _glibc_with_fma(), reason="libm's bits are glibc's FMA build's")
def test_libms_bits_on_glibc_with_fma():
    x = _arguments()
    got = x.copy()
    exp_map_in_place(got)
    assert np.array_equal(got, np.exp(x))


def test_a_map_with_a_value_outside_the_fast_domain_is_libms_throughout():
    x = np.array([[1.0, -2.5, FAST_DOMAIN, -800.0, 710.0, np.inf, -np.inf, np.nan]])
    got = x.copy()
    exp_map_in_place(got)
    with np.errstate(over="ignore"):
        ref = np.exp(x)
    np.testing.assert_array_equal(got, ref)  # NaN in the same place, overflow inf, underflow 0
    assert got[0, 4] == np.inf and got[0, 3] == 0.0


def test_the_table_reproduces_the_powers_of_two():
    # scale_i (1 + tail_i) = 2^(i/N) with the tail's rounding only, ~2^-106 relative, and
    # scale_i is 2^(i/N) rounded to the nearest double
    tab = power_of_two_table()
    n = tab.size // 2
    with localcontext() as ctx:
        ctx.prec = 60
        ln2 = Decimal(2).ln()
        for i in range(n):
            exact = (Decimal(i) / n * ln2).exp()
            scale = float(np.int64(tab[2 * i + 1] + (i << 45)).view(np.float64))
            tail = float(np.int64(tab[2 * i]).view(np.float64))
            assert abs(Decimal(scale) - exact) <= Decimal(np.spacing(scale)) / 2
            assert abs(Decimal(scale) * (1 + Decimal(tail)) - exact) / exact < Decimal(2) ** -104
