"""How a step ends an episode, the same for every environment: a trip or a runaway terminates
it with the trip penalty for every frame left; the profile's end truncates it; either way the
bench is released and ``info`` says why."""

from __future__ import annotations

from typing import Any

__all__ = ["end_of_step"]


def end_of_step(bench: Any, info: dict[str, Any], reward: float, *, tripped: bool, runaway: bool, frames_left: int,
                trip_penalty: float, at_end: bool) -> tuple[float, bool, bool]:
    """(reward, terminated, truncated) of a step, with ``info`` completed in place.

    Args:
        bench: the episode's bench (its interlock's event; released when the episode ends).
        info: the step's info dict; gains "interlock" on termination and "status" at the end.
        reward: the step's reward before any penalty.
        tripped, runaway: whether the interlock opened on this step, or the twin ran away.
        frames_left: frames of the profile not run, this one included (the penalty's count).
        trip_penalty: the penalty per frame left [K^2].
        at_end: the profile's last frame was run.
    """
    terminated = tripped or runaway
    if terminated:
        reward -= trip_penalty * frames_left  # every frame left, at the penalty: tripping early never pays
        ev = bench.interlock.event
        info["interlock"] = ev.as_dict() if ev is not None else None
    truncated = (not terminated) and at_end
    if terminated or truncated:
        bench.release()
        info["status"] = "runaway" if runaway else ("interlock" if bench.interlock.event is not None else "ok")
    return reward, terminated, truncated
