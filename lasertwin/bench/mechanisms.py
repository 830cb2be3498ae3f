"""The twin's switchable mechanisms, for an ablation: name -> the dotted overrides (paths into
:class:`lasertwin.bench.config.BenchConfig`, as :func:`lasertwin.common.serial.with_overrides`
takes them) that switch it OFF.  Each is off by default, so these overrides are the defaults;
an ablation starts from a config with the mechanisms on and applies one entry at a time."""

from __future__ import annotations

__all__ = ["MECHANISMS"]

MECHANISMS: dict[str, dict[str, object]] = {
    # the laser's output fluctuation (physics/laser.py)
    "laser_noise": {"laser.power_noise_fraction": 0.0, "laser.power_wander_fraction": 0.0},
    # the delivered beam's quality (physics/optics/beam.py)
    "beam_m_squared": {"beam.m_squared": 1.0},
    # the microbolometer's thermal lag (physics/camera/lag.py)
    "detector_lag": {"camera.detector_time_constant_s": 0.0},
    # the robot command path's latency and jitter (physics/robot/delay.py)
    "command_delay": {"robot.command_latency_s": 0.0, "robot.command_jitter_s": 0.0},
    # the wet top face's evaporative sink (physics/evaporation.py)
    "evaporation": {"evaporation.enabled": False},
    # the fluctuating air over the top face (physics/air.py)
    "air_fluctuation": {"air.h_rms_w_per_m2_k": 0.0},
    # kappa(T) of water-rich tissue (physics/tissue.py, Tissue.conductivity_per_k)
    "conductivity_temperature": {"specimen.conductivity_per_k": 0.0},
}
