"""lasertwin.exceptions: the typed errors keep their fields through pickling, which is how a
worker process hands its error to the pool's parent (a failed unpickle breaks the whole pool)."""

from __future__ import annotations

import pickle

import pytest

from lasertwin.exceptions import ControllerLoadError, Interrupted, ParameterError, UnreachableError


def test_parameter_error_names_the_parameter_value_and_range_and_survives_pickling():
    err = ParameterError("waist_m", -1.0, "(0, 0.01] m", detail="a beam waist")
    assert str(err) == "waist_m=-1.0 is invalid: allowed (0, 0.01] m (a beam waist)"
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is ParameterError and str(back) == str(err)
    assert (back.name, back.value, back.allowed, back.detail) == ("waist_m", -1.0, "(0, 0.01] m", "a beam waist")
    assert isinstance(back, ValueError)


@pytest.mark.parametrize("err", [ControllerLoadError("no class Foo in x.py", "class-missing"),
                                 UnreachableError("d_f=2 m is outside"), Interrupted(15)])
def test_other_errors_survive_pickling(err):
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and str(back) == str(err)
    for field in ("reason", "signum"):
        assert getattr(back, field, None) == getattr(err, field, None)


def test_a_worker_process_can_raise_a_parameter_error_to_its_pool():
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1) as pool:
        future = pool.submit(_raise, "n_ticks", 0)
        with pytest.raises(ParameterError, match="n_ticks=0 is invalid"):
            future.result()


def _raise(name, value):
    raise ParameterError(name, value, "an integer >= 1")
