"""The fault matrix (lasertwin.apps.perf.faults) held to its bound: under every fault of
lasertwin.physics.faults.FAULT_SCENARIOS the hottest true surface of the whole specimen stays at or
under the interlock's limit + BOUND_K, on both tasks.

* The spot task runs each row on the fast level, with the full matrix's profile (20 s ramp, 70 s
  hold, the fault 10 s into the hold), where the fast level can represent the row; the push,
  which needs the MuJoCo arm, runs as a short trial on the full level.
* The region task exists only on the full level (its beam scans): every row runs as a short trial
  (4 s ramp, 2.5 s hold, the fault 0.5 s into the hold, its duration and size unchanged), about
  6 s of CPU each.

The full 90 s matrix is ``lasertwin bench faults``; its table is in docs/benchmarks.md.  The
region's in-range d_f = 2 cm row is the one the region task's interlock missed when it read the
fit at the disc's centre (105 degC on this short trial, a runaway): it must trip on over
temperature now, and so must the spot task's.
"""

from __future__ import annotations

import pytest

from lasertwin.apps.perf.faults import BOUND_K, region_fault_trial, scenario, spot_fault_trial
from lasertwin.bench.config import BenchConfig
from lasertwin.bench.fast.bench import FastBench
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FAULT_SCENARIOS
from lasertwin.physics.safety import SafetyConfig

LIMIT_C = SafetyConfig().max_temperature_c
ROWS = tuple(FAULT_SCENARIOS)
IN_RANGE = "d_f command 2 cm (in range)"
#: the short trials: ramp, hold, the faults' start [s]
SHORT = (4.0, 2.5, 4.5)


def _fast_represents(name: str) -> bool:
    try:
        FastBench(BenchConfig(fidelity="fast", faults=scenario(name)))
    except ParameterError:
        return False
    return True


def test_the_fast_level_represents_every_row_but_the_push() -> None:
    # docs/fidelity.md: the fast level refuses a push on the arm and nothing else of the matrix
    assert [name for name in ROWS if not _fast_represents(name)] == ["push 30 N"]


def test_scenario_moves_only_the_start() -> None:
    moved = scenario("d_f command 2 cm (in range)", 4.5)
    assert (moved.bad_command_start_s, moved.bad_command_s, moved.bad_command_m) == (4.5, 1.0, 0.02)
    assert scenario("dry patch (mu_a x0.5, kappa x0.5)", 4.5).property_step_s == 4.5
    assert scenario("power drift +1 %/s", 4.5) == scenario("power drift +1 %/s")


@pytest.mark.parametrize("name", ROWS)
def test_spot_row_stays_within_the_bound(name: str) -> None:
    if _fast_represents(name):
        _, res, hottest = spot_fault_trial(name, scenario(name), 20.0, 70.0, fidelity="fast")
    else:
        ramp, hold, start = SHORT
        _, res, hottest = spot_fault_trial(name, scenario(name, start), ramp, hold, fidelity="full")
    assert hottest <= LIMIT_C + BOUND_K, (name, hottest, res.interlock)
    assert res.status != "runaway"
    if name == IN_RANGE:
        assert res.interlock is not None and res.interlock["reason"] == "over temperature", res.interlock


@pytest.mark.parametrize("name", ROWS)
def test_region_row_stays_within_the_bound(name: str) -> None:
    ramp, hold, start = SHORT
    _, res, hottest = region_fault_trial(name, scenario(name, start), ramp, hold)
    assert hottest <= LIMIT_C + BOUND_K, (name, hottest, res.interlock)
    assert res.status != "runaway"
    if name == IN_RANGE:
        assert res.interlock is not None and res.interlock["reason"] == "over temperature", res.interlock
        assert start < res.interlock["time_s"] < start + 1.0  # within the bad command's second
