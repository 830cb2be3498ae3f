"""What passes between bench, task and controller: the command's checks and the latency queue's
rules (a frame arrives at the first tick at or after its arrival time, to 1 ns; the newest
arrived frame is given, older ones dropped).  (Gaps found by mutation testing, docs/testing.md.)
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.bench.signals import Command, FrameQueue


def _frame(arrival_s: float):
    return SimpleNamespace(arrival_time_s=arrival_s)


def test_a_frame_arrives_at_the_first_tick_at_or_after_its_arrival_time():
    q = FrameQueue()
    a, b, c = _frame(0.1 + 0.2), _frame(0.32), _frame(0.33)  # 0.1 + 0.2 = 0.30000000000000004
    q.push(a)
    q.push(None)  # a dropped frame: nothing queued
    q.push(b)
    q.push(c)
    assert q.arrived(0.29) is None
    assert q.arrived(0.3) is a  # 4e-17 s past the tick is the tick (1 ns rounding)
    assert q.arrived(0.3) is None  # given once
    assert q.arrived(0.3299999) is b
    q.push(_frame(0.34))
    q.push(_frame(0.35))
    newest = _frame(0.36)
    q.push(newest)
    assert q.arrived(0.4) is newest  # the older arrived ones are stale and dropped
    assert q.arrived(1.0) is None
    late = _frame(0.5 + 2e-9)
    q.push(late)
    assert q.arrived(0.5) is None and q.arrived(0.51) is late  # 2 ns late is late


def test_command_checks_name_the_value_and_unit():
    for kwargs, message in (
        (dict(d_f_m="0.3"), r"^d_f_m='0\.3' is invalid: allowed a finite distance \[m\]$"),
        (dict(d_f_m=np.inf), r"^d_f_m=inf is invalid: allowed a finite distance \[m\]$"),
        (dict(d_f_m=0.3, tip_xy_m=(0.0, np.nan)), r"^tip_xy_m=.* is invalid: allowed finite values \[m\]$"),
        (dict(d_f_m=0.3, tip_xy_m=(0.0, 0.0), tip_velocity_m_per_s=(1.0, 2.0, 3.0)),
         r"^tip_velocity_m_per_s='array of shape \(3,\)' is invalid: allowed shape \(2\)$"),
        (dict(d_f_m=0.3, power_w=-1.0), r"^power_w=-1\.0 is invalid: allowed a finite number >= 0 \[W\]$"),
    ):
        with pytest.raises(ParameterError, match=message):
            Command(**kwargs)
    c = Command(np.float32(0.25), tip_xy_m=[1, 2], tip_velocity_m_per_s=np.array([0.5, -0.5]), power_w=2)
    assert (c.d_f_m, c.tip_xy_m, c.tip_velocity_m_per_s, c.power_w) == (0.25, (1.0, 2.0), (0.5, -0.5), 2.0)
    assert type(c.d_f_m) is float and all(type(v) is float for v in c.tip_xy_m + c.tip_velocity_m_per_s)


class _Exposed:
    def __init__(self, k, dt, latency_s):
        self.exposure_time_s = k * dt
        self.arrival_time_s = k * dt + latency_s


@pytest.mark.parametrize("latency_s,lag_frames", [(0.0, 0), (0.005, 1), (0.01, 1), (0.015, 2), (0.03, 3)])
def test_the_queue_delays_a_frame_by_its_latency_rounded_up_to_whole_frames(latency_s, lag_frames):
    dt = 0.01
    q = FrameQueue()
    lags = []
    for k in range(50):
        q.push(_Exposed(k, dt, latency_s))
        got = q.arrived(k * dt)
        if got is not None:
            lags.append(round((k * dt - got.exposure_time_s) / dt))
    assert set(lags) == {lag_frames} and len(lags) == 50 - lag_frames


def test_has_arrived_and_the_validity_rule():
    from lasertwin.bench.signals import has_arrived, runaway

    assert has_arrived(0.3, 0.3) and has_arrived(0.3 + 5e-10, 0.3) and not has_arrived(0.3 + 2e-9, 0.3)
    assert not runaway(99.0, 99.9, 100.0)
    assert runaway(100.0, 50.0, 100.0) and runaway(50.0, 100.0, 100.0)  # either reaching the limit
    assert runaway(float("nan"), 50.0, 100.0) and runaway(50.0, float("nan"), 100.0)
