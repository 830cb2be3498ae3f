"""The switchable mechanisms of the bench, for an ablation: name -> the dotted overrides (paths
into :class:`lasertwin.bench.config.BenchConfig`) that switch it off.

Every mechanism here is off by default; a run switches one on by its own settings and an
ablation switches it off again with these overrides (``with_overrides(config, MECHANISMS[name])``).
"""

from __future__ import annotations

__all__ = ["MECHANISMS"]

MECHANISMS: dict[str, dict[str, object]] = {
    "evaporation": {"evaporation.enabled": False},
    "air_fluctuation": {"air.h_rms_w_per_m2_k": 0.0},
    "conductivity_temperature": {"specimen.conductivity_per_k": 0.0},
}
