"""Would a second interlock channel that never looks at the camera close the margin a camera
bias leaves?  The channel: the delivered power and spot radius (a power meter and the arm's
pose), against a bound on the surface rise derived from the tissue's property range alone.

The bound: a Gaussian spot (1/e^2 radius w, a = w / sqrt(2)) absorbed at the surface of an
insulated semi-infinite medium raises its centre, from rest, by

    s(t) P = P / (pi^1.5 kappa a) * arctan(2 sqrt(alpha t) / a),   -> P / (2 sqrt(pi) kappa a)  (t -> inf)

(Carslaw & Jaeger, Conduction of Heat in Solids, 2nd ed. 1959, §10.5, the disc source's Gaussian
form; the steady limit is P (1 - R) / (sqrt(2 pi) kappa w)).  Light absorbed below the surface,
convection and the arm's motion all lower the surface, and superposition over the delivered
history (each tick's power at its own radius) bounds the hottest surface point of a stationary
or moving beam, with kappa at its range's lowest, alpha at its highest and the start
temperature at the room range's top (the channel cannot use the camera's reading of it).

For the spot task on the fast level (nominal tissue, the matrix's 90 s profile) it prints the
hottest true temperature, the largest bound, and the bound's excess over the truth, with and
without the matrix's -5 K camera bias:

    python experiments/irradiance_bound.py
"""

from __future__ import annotations

import math

import numpy as np

from lasertwin.apps.perf.faults import scenario
from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.tissue import TISSUE_NAMES, TISSUE_RANGES

EVERY = 10  # evaluate the bound every 10 ticks (0.1 s)


def step_kernel(t_s: np.ndarray, a_m: np.ndarray, kappa: float, alpha: float) -> np.ndarray:
    """s(t) [K/W] of the module docstring (0 for t <= 0)."""
    t = np.maximum(t_s, 0.0)
    return np.arctan(2.0 * np.sqrt(alpha * t) / a_m) / (math.pi ** 1.5 * kappa * a_m)


def bound_series(time_s: np.ndarray, power_w: np.ndarray, radius_m: np.ndarray, dt_s: float, kappa: float,
                 alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, the bound on the surface rise [K]) from the delivered power per tick."""
    a = radius_m / math.sqrt(2.0)
    p = np.nan_to_num(power_w)
    out_t, out = [], []
    for k in range(EVERY, time_s.size + 1, EVERY):
        t = time_s[k - 1] + dt_s
        tau = t - time_s[:k]
        rise = p[:k] * (step_kernel(tau, a[:k], kappa, alpha) - step_kernel(tau - dt_s, a[:k], kappa, alpha))
        out_t.append(t)
        out.append(rise.sum())
    return np.array(out_t), np.array(out)


def main() -> None:
    rows = [(name, "none") for name in TISSUE_NAMES] + [("gelatin", "bias -5 K")]
    print(f"{'tissue':<8} {'fault':<10} {'hottest true':>12} {'bound':>8} {'bound - true':>12}")
    for tissue, fault in rows:
        r = TISSUE_RANGES[tissue]
        kappa = r["conductivity_w_per_m_k"].low
        alpha = r["conductivity_w_per_m_k"].high / r["heat_capacity_j_per_m3_k"].low
        t0 = r["initial_temperature_c"].high
        _, res, hottest = _spot(tissue, scenario(fault) if fault != "none" else FaultConfig())
        s = res.series
        power = s["i_delivered_w_per_m2"] * math.pi * s["spot_radius_m"] ** 2 / 2.0  # transmitted, all absorbed
        _, rise = bound_series(s["time_s"], power, s["spot_radius_m"], 0.01, kappa, alpha)
        bound = t0 + rise.max()
        print(f"{tissue:<8} {fault:<10} {hottest:>10.2f} C {bound:>6.2f} C {bound - hottest:>10.2f} K")


def _spot(tissue: str, faults: FaultConfig):
    from lasertwin.apps.perf.faults import HottestSurface
    from lasertwin.apps.trial import SpotTaskConfig, Trial, TrialConfig
    from lasertwin.bench.config import BenchConfig
    from lasertwin.physics.tissue import get_tissue
    from lasertwin.tasks.spot import Profile

    cfg = TrialConfig(bench=BenchConfig(specimen=get_tissue(tissue), faults=faults, fidelity="fast"),
                      task=SpotTaskConfig(Profile(ramp_s=20.0, hold_s=70.0)))
    trial = Trial(cfg)
    probe = HottestSurface(trial.task)
    trial.task = probe
    res = trial.run()
    return tissue, res, probe.hottest_c


if __name__ == "__main__":
    main()
