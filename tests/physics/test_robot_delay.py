"""The robot's command path (lasertwin.physics.robot.delay): a command reaches the arm its latency
later, with a uniform jitter, the newest sent winning; on the fast bench the arm's target moves
that late, and the interlock's retract is not delayed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from lasertwin.bench.config import BenchConfig
from lasertwin.bench.fidelity import make_bench
from lasertwin.bench.signals import Command
from lasertwin.exceptions import ParameterError
from lasertwin.physics.robot import CommandPath, RobotConfig, command_arrival_s, newest_arrived
from lasertwin.physics.safety import SafetyConfig

DT_S = 0.01


def test_a_command_arrives_exactly_its_latency_later():
    path = CommandPath(0.03, 0.0, DT_S, np.random.default_rng(0))
    path.send(0.0, 0.2)
    got = [path.deliver(k * DT_S) for k in range(5)]
    assert np.isnan(got[:3]).all() and got[3] == 0.2 and math.isnan(got[4])


def test_the_jitter_is_uniform_on_its_span():
    lat, jit = 0.02, 0.015
    path = CommandPath(lat, jit, DT_S, np.random.default_rng(1))
    delays = []
    for _ in range(20_000):
        path.send(0.0, 0.1)
        delays.append(path.arrival_s[(path.count - 1) % path.arrival_s.size])
    delays = np.array(delays)
    assert delays.min() >= lat and delays.max() < lat + jit
    assert stats.kstest((delays - lat) / jit, "uniform").pvalue > 1e-3
    assert delays.mean() == pytest.approx(lat + jit / 2, abs=5 * jit / math.sqrt(12 * 20_000))


def test_the_newest_sent_wins_and_an_older_late_one_is_ignored():
    arrivals = np.array([0.05, 0.02, 0.04, 0.0])  # seq 0 sent first but arrives last
    assert newest_arrived(arrivals, 0, 3, 0.03) == 1
    assert newest_arrived(arrivals, 2, 3, 0.03) == -1  # after seq 1 was delivered, head = 2
    assert newest_arrived(arrivals, 2, 3, 0.06) == 2  # seq 0 arrives too but is older than 1
    assert command_arrival_s(1.0, 0.02, 0.01, 0.5) == pytest.approx(1.025, abs=1e-15)


def test_delivered_commands_never_go_back_to_an_older_one():
    path = CommandPath(0.0, 0.05, DT_S, np.random.default_rng(2))
    last = -1.0
    for k in range(2000):
        path.send(k * DT_S, float(k))  # the value is the send's index
        d = path.deliver(k * DT_S)
        if not math.isnan(d):
            assert d > last
            last = d


def _fast(robot: RobotConfig, **kwargs):
    bench = make_bench(BenchConfig(fidelity="fast", robot=robot, safety=SafetyConfig(enabled=False), **kwargs))
    bench.reset(Command(d_f_m=0.30))
    return bench


@pytest.mark.parametrize("latency_s", [0.0, 0.02, 0.05])
def test_on_the_fast_bench_a_step_reaches_the_arm_latency_later(latency_s):
    bench = _fast(RobotConfig(command_latency_s=latency_s))
    targets = []
    for k in range(20):
        bench.step(Command(d_f_m=0.30 if k < 5 else 0.32))
        targets.append(bench.robot.focus_target_m)
    first = targets.index(0.32)
    assert first == 5 + round(latency_s / DT_S)
    assert (bench.command_path is None) == (latency_s == 0.0)


def test_with_jitter_the_arm_sees_each_command_within_latency_and_latency_plus_jitter():
    lat, jit = 0.02, 0.03
    bench = _fast(RobotConfig(command_latency_s=lat, command_jitter_s=jit), seed=4)
    seen = []
    for k in range(600):
        bench.step(Command(d_f_m=0.30 + 1e-5 * k))  # each command names its tick
        seen.append((k, round((bench.robot.focus_target_m - 0.30) / 1e-5)))
    ages = np.array([k - sent for k, sent in seen[10:]]) * DT_S
    # the arm's command is never fresher than the latency, nor older than latency + jitter + a tick
    assert ages.min() >= lat - 1e-9 and ages.max() <= lat + jit + DT_S + 1e-9
    assert np.all(np.diff([s for _, s in seen]) >= 0)  # never back to an older command


def test_the_interlock_retract_is_not_delayed():
    bench = make_bench(BenchConfig(fidelity="fast", robot=RobotConfig(command_latency_s=0.1)))
    bench.reset(Command(d_f_m=0.30))
    bench.step(Command(d_f_m=0.31))  # in flight for 0.1 s
    bench.step(Command(d_f_m=5.0))  # outside the reach: the gate trips at once
    assert not bench.laser_on
    far = bench.robot.focus_range_m[1]
    assert bench.robot.focus_target_m == far
    for _ in range(15):  # what was in flight never overrides the retract
        bench.step(Command(d_f_m=0.31))
        assert bench.robot.focus_target_m == far


def test_the_delays_are_checked():
    with pytest.raises(ParameterError, match="command_latency_s"):
        RobotConfig(command_latency_s=-0.01)
    with pytest.raises(ParameterError, match="command_jitter_s"):
        RobotConfig(command_jitter_s=1.0)
    assert not RobotConfig().command_delayed


def test_the_path_delivers_what_its_python_law_picks_command_for_command():
    """CommandPath.deliver calls a compiled copy of newest_arrived: the same command, tick for tick,
    as the Python function on the same arrivals, with jitter reordering the commands."""
    from lasertwin.physics.robot.delay import newest_arrived

    path = CommandPath(0.03, 0.04, 0.01, np.random.default_rng(4))
    delivered = 0
    for k in range(500):
        t = 0.01 * k
        path.send(t, 0.1 + 1e-4 * k)
        arrivals, head, count = path.arrival_s.copy(), path.head, path.count
        want = newest_arrived(arrivals, head, count, t)
        got = path.deliver(t)
        if want < 0:
            assert math.isnan(got) and path.head == head
        else:
            assert got == path.d_f_m[want % path.d_f_m.size] and path.head == want + 1
            delivered += 1
    assert 0 < delivered < 500  # some ticks see no new command (the jitter holds them back)
