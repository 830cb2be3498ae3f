"""Both bench levels satisfy :class:`lasertwin.bench.protocol.BenchProtocol`, the surface the loop,
the tasks and the front-ends use; a reset bench is an instance of it."""

from __future__ import annotations

import inspect

import pytest

from lasertwin.bench.fast.bench import FastBench
from lasertwin.bench.full import Bench, BenchConfig
from lasertwin.bench.protocol import BenchProtocol
from lasertwin.bench.signals import Command
from lasertwin.tasks.protocol import protocol_methods


def _members() -> list[str]:
    own = set(vars(BenchProtocol).get("__annotations__", {})) | set(protocol_methods(BenchProtocol))
    props = {n for n, v in vars(BenchProtocol).items() if isinstance(v, property)}
    return sorted(own | props)


@pytest.mark.parametrize("cls", [Bench, FastBench])
def test_each_level_defines_the_protocols_methods_with_its_signatures(cls):
    for name in protocol_methods(BenchProtocol):
        ours, theirs = inspect.signature(getattr(BenchProtocol, name)), inspect.signature(getattr(cls, name))
        assert list(ours.parameters) == list(theirs.parameters), name
    for name, value in vars(BenchProtocol).items():
        if isinstance(value, property):
            assert isinstance(getattr(cls, name), property), name


@pytest.mark.parametrize("fidelity", ["fast", "full"])
def test_a_reset_bench_of_each_level_is_a_bench(fidelity):
    cls = FastBench if fidelity == "fast" else Bench
    bench = cls(BenchConfig(fidelity=fidelity))
    bench.reset(Command(0.2))
    assert isinstance(bench, BenchProtocol)
    missing = [n for n in _members() if not hasattr(bench, n)]
    assert missing == []
    bench.release()
