"""The task contract: each task names what its controller must provide and checks it when it
starts (one ParameterError naming ``controller``, its type and what it lacks); the runner checks
nothing about controllers; the controllers of the package satisfy their task's protocol."""

from __future__ import annotations

import numpy as np
import pytest

from lasertwin.apps.region.trial import region_grid
from lasertwin.control.builtin import AdaptiveController, FixedIntensityController, PIController
from lasertwin.control.region.controller import DefocusController, PlannedController
from lasertwin.exceptions import ParameterError
from lasertwin.loop.runner import run
from lasertwin.tasks.protocol import Task, check_controller, protocol_methods
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.task import RegionController, RegionTask
from lasertwin.tasks.spot import Controller, Profile, SpotTask

PROFILE = Profile(target_c=40.0, ramp_s=1.0, hold_s=1.0)
REGION = Region.disc((0.0, 0.0), 2.5e-3)


def _region_task() -> RegionTask:
    grid = region_grid(REGION, 2e-3, cell_m=1e-3)
    return RegionTask(REGION, PROFILE, 21.0, grid, 2e-3, 1.0, None, np.array([0.0, 0.5, 1.0]))


def test_both_tasks_are_tasks_and_name_their_controllers_protocol():
    spot, region = SpotTask(PROFILE, 21.0), _region_task()
    assert isinstance(spot, Task) and isinstance(region, Task)
    assert SpotTask.controller_type is Controller and RegionTask.controller_type is RegionController
    assert protocol_methods(Controller) == ("reset", "update", "state")
    assert protocol_methods(RegionController) == ("first_command", "observe", "command", "state")


@pytest.mark.parametrize("cls", [AdaptiveController, PIController, FixedIntensityController])
def test_the_builtin_laws_are_spot_controllers(cls):
    assert all(callable(getattr(cls, m, None)) for m in protocol_methods(Controller))


@pytest.mark.parametrize("cls", [PlannedController, DefocusController])
def test_the_region_controllers_are_region_controllers_and_nothing_else(cls):
    assert all(callable(getattr(cls, m, None)) for m in protocol_methods(RegionController))
    assert not hasattr(cls, "update")  # no stub of the spot task's protocol


class OnlyUpdate:
    def update(self, m, limits):
        return 0.0


@pytest.mark.parametrize("task,controller,missing", [
    (SpotTask(PROFILE, 21.0), OnlyUpdate(), "reset(), state()"),
    (SpotTask(PROFILE, 21.0), object(), "reset(), update(), state()"),
    (_region_task(), OnlyUpdate(), "first_command(), observe(), command(), state()"),
])
def test_a_task_refuses_a_controller_that_lacks_its_methods_when_it_starts(task, controller, missing):
    wanted = ", ".join(f"{m}()" for m in protocol_methods(task.controller_type))
    name = f"{task.controller_type.__module__}.{task.controller_type.__qualname__}"
    message = f"controller='{type(controller).__name__}' is invalid: allowed a {name} ({wanted}) (missing {missing})"
    with pytest.raises(ParameterError) as err:
        task.start(object(), controller)  # refused before the bench is touched
    assert str(err.value) == message and err.value.name == "controller"


def test_check_controller_returns_it_and_names_the_parameter_it_was_given_as():
    law = PIController()
    assert check_controller(law, Controller) is law
    with pytest.raises(ParameterError, match=r"^options\.preposition='int' is invalid"):
        check_controller(3, Controller, "options.preposition")


def test_the_runner_hands_the_controller_to_the_task_without_looking_at_it():
    seen = []

    class Bench:
        frame_period_s = 0.5
        config = type("C", (), {"validity_limit_c": 100.0})()
        interlock = type("I", (), {"event": None})()
        timings_s: dict = {}
        energy = None

        def reset(self, first):
            return first

        def release(self):
            pass

    class Task:
        columns = ()
        duration_s = 0.0

        def start(self, bench, controller):
            seen.append(controller)
            return "first"

        def finish(self, series, dt):
            return {}

    controller = object()
    out = run(Bench(), Task(), controller)
    assert seen == [controller] and out.status == "ok"


def test_the_plugin_loader_asks_for_the_spot_tasks_methods():
    from lasertwin.control import plugins

    assert set(plugins.REQUIRED_METHODS) == set(protocol_methods(SpotTask.controller_type))


@pytest.mark.parametrize("returned,shown", [
    (float("nan"), "returned nan (float)"), (float("inf"), "returned inf (float)"), ("hot", "returned 'hot' (str)"),
    (None, "returned None (NoneType)"), (np.array([1.0, 2.0]), "(ndarray)"), (True, "returned True (bool)"),
])
def test_a_request_that_is_not_a_finite_real_number_is_a_failure_naming_tick_time_and_value(returned, shown):
    from lasertwin.exceptions import ControllerFailure
    from lasertwin.tasks.protocol import checked_request

    with pytest.raises(ControllerFailure) as info:
        checked_request(lambda *a: returned, 301, 3.01)
    err = info.value
    assert (err.tick, err.time_s) == (301, 3.01) and shown in err.returned and "at tick 301 (t = 3.01 s)" in str(err)


def test_a_controller_that_raises_is_a_failure_and_a_good_request_passes_unchanged():
    from lasertwin.exceptions import ControllerFailure, TrialTimeout
    from lasertwin.tasks.protocol import checked_request

    def boom(*a):
        raise RuntimeError("boom")

    with pytest.raises(ControllerFailure, match="raised RuntimeError: boom"):
        checked_request(boom, 5, 0.05)
    value = np.float64(1.5e5)
    assert checked_request(lambda m, lim: value, 0, 0.0, "m", "lim") is value  # the same object back
    assert checked_request(lambda: 3, 0, 0.0) == 3  # an int is a real number

    def stuck(*a):
        raise TrialTimeout(1.0)

    with pytest.raises(TrialTimeout):  # the watchdog's exception is not the controller's failure
        checked_request(stuck, 0, 0.0)
