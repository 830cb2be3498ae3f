"""The two-axis galvanometer scanner on the beam, one concept per file:

* :mod:`.config`: :class:`AxisConfig` (one mirror's servo) and :class:`ScannerConfig` (two axes,
  the mirrors' positions on the beam, the sub-steps, the watchdog's limits);
* :mod:`.servo`: one sub-step of a mirror's second-order servo with its slew limit and stop
  (:func:`servo_step`, a law), a run of them (:func:`servo_track`) and the reference a frame's
  samples give the servo at each of its steps (:func:`held_references`);
* :mod:`.geometry`: the deflected beam's pose from the tip pose and the two angles, the spot's
  centre on the specimen plane, and the inverse map (offsets -> angle references);
* :mod:`.watchdog`: the mirrors' position watchdog (:func:`watchdog_scan`).

The bench runs it (:mod:`lasertwin.bench.scanhead`); docs/physics.md describes the model.
"""

from .config import REFERENCE_HOLDS, SPOT_MODELS, AxisConfig, ScannerConfig
from .geometry import deflected_pose, deflected_poses, mirror_angles_rad, spot_centres_m
from .servo import held_references, servo_step, servo_track, settling_time_s, step_overshoot
from .watchdog import REASON, watchdog_scan

__all__ = ["REFERENCE_HOLDS", "SPOT_MODELS", "AxisConfig", "ScannerConfig", "deflected_pose", "deflected_poses", "mirror_angles_rad",
           "spot_centres_m", "held_references", "servo_step", "servo_track", "settling_time_s", "step_overshoot", "REASON", "watchdog_scan"]
