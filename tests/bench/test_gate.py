"""The safety gate (lasertwin.bench.gate): which d_f reaches the arm, when the shutter closes, and
where the fibre goes then."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.bench.fast.arm import DEFAULT_FOCUS_RANGE_M, KinematicArm
from lasertwin.bench.gate import gate_command, gate_law
from lasertwin.physics.faults import FaultConfig, FaultInjector
from lasertwin.physics.safety import Interlock, SafetyConfig

LO, HI = 0.01, 0.5


def test_a_passing_command_inside_the_reach_is_sent_as_it_is():
    assert gate_law(True, True, False, True, 0.3, math.nan, LO, HI) == (0.3, False, True, 0.3)


def test_a_fault_override_replaces_the_command():
    send, outside, on, d = gate_law(True, True, False, True, 0.3, 0.2, LO, HI)
    assert send == 0.2 and not outside and on and d == 0.3


@pytest.mark.parametrize("d_f_m", [0.005, 0.6])
def test_a_command_outside_the_reach_trips_and_retracts_the_fibre(d_f_m):
    send, outside, on, d = gate_law(True, True, False, True, d_f_m, math.nan, LO, HI)
    assert send == d_f_m and outside and not on and d == HI
    # with the interlock's trips disabled the command is only clipped (by the arm)
    send, outside, on, d = gate_law(True, True, False, False, d_f_m, math.nan, LO, HI)
    assert outside and on and d == d_f_m


def test_a_trip_closes_the_shutter_for_good_and_then_the_arm_holds_the_retracted_fibre():
    send, outside, on, d = gate_law(True, False, True, True, 0.3, math.nan, LO, HI)
    assert math.isnan(send) and not on and d == HI
    send, outside, on, d = gate_law(False, False, True, True, HI, math.nan, LO, HI)
    assert math.isnan(send) and not on and d == HI


def test_gate_command_on_a_bench_s_parts():
    arm = KinematicArm()
    lo, hi = DEFAULT_FOCUS_RANGE_M
    il = Interlock(SafetyConfig())
    faults = FaultInjector(FaultConfig(), np.random.default_rng(0))
    assert gate_command(0.0, 0.3, True, True, 30.0, 0.0, il, faults, arm) == (True, 0.3)
    assert arm.focus_target_m == 0.3
    # an over-temperature reading: shutter closed, the arm sent to the far end
    assert gate_command(0.01, 0.3, True, True, 90.0, 0.0, il, faults, arm) == (False, hi)
    assert il.event.reason == "over temperature" and arm.focus_target_m == hi
    # outside the workspace: the interlock trips with the command as its value
    il = Interlock(SafetyConfig())
    assert gate_command(0.0, lo / 2, True, True, 30.0, 0.0, il, faults, KinematicArm()) == (False, hi)
    assert il.event.reason == "command outside workspace" and il.event.value == lo / 2


def test_a_command_the_interlock_stops_is_neither_sent_nor_outside_the_workspace():
    send_m, outside, laser_on, d_f_m = gate_law(True, False, True, True, 5.0, math.nan, 0.1, 0.5)
    assert math.isnan(send_m) and outside is False  # nothing sent, nothing judged
    assert laser_on is False and d_f_m == 0.5  # the trip retracts the fibre to the far end
    send_m, outside, laser_on, d_f_m = gate_law(False, False, False, True, 0.3, math.nan, 0.1, 0.5)
    assert math.isnan(send_m) and outside is False and laser_on is False and d_f_m == 0.3  # shutter closed: held


def test_the_fibre_waits_at_the_start_pose_clipped_into_the_reach_or_at_the_first_command():
    from lasertwin.bench.gate import start_distance_m

    assert start_distance_m(None, (0.01, 0.548), 0.23) == 0.23  # no start pose: the law's first request
    assert start_distance_m(0.3, (0.01, 0.548), 0.23) == 0.3
    assert start_distance_m(0.9, (0.01, 0.548), 0.23) == 0.548  # beyond the reach: its end
    assert start_distance_m(0.001, (0.01, 0.548), 0.23) == 0.01
