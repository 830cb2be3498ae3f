"""Derivative-free policy improvement on the twin: the cross-entropy method over a linear policy.

    python examples/cem_linear_policy.py                 # a few minutes on 2 cores (fast fidelity)
    python examples/cem_linear_policy.py --iterations 4  # a smoke run

The environment is ``lasertwin/SpotHeating-v0`` (the paper's spot task, fast fidelity level,
normalised d_f action in [-1, 1]).  The policy is linear in five features of the observation,

    a = clip(w . [1, e/10 K, E/(10 K s), (r - T0)/30 K, (dr/dt)/(5 K/s)], -1, 1)

with e = T_peak - r the measured tracking error on the newest frame, E its running integral (the
policy's one piece of state), r - T0 the reference's rise and dr/dt its slope.  A positive e (too
hot) should open the distance (a up), so w[1] and w[2] should come out positive.

CEM: each iteration draws ``population`` weight vectors from N(mu, diag(sigma^2)), scores each by
its mean return (the environment's: -sum of squared errors, and a trip costs 100 K^2 for every
frame it leaves out) over the same ``episodes`` specimens (common random numbers: the candidates are
compared on the same tissue draws), and refits mu, sigma to the ``elite`` best (sigma floored).
The curve shows the RMSE of the measured temperature against r(t) of the elite mean (the paper's
error, on held-out specimens) against the iteration, with the paper's adaptive law on the same
specimens as the reference.  Numpy only; no deep-learning dependency.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ENV = None


def make_env(fidelity: str, duration_s: float):
    import gymnasium as gym

    import lasertwin.apps.envs  # noqa: F401 - registers the ids
    from lasertwin.tasks.spot import Profile

    ramp = duration_s / 2.0
    return gym.make("lasertwin/SpotHeating-v0", tissue="gelatin", fidelity=fidelity,
                    profile=Profile(target_c=50.0, ramp_s=ramp, hold_s=duration_s - ramp), disable_env_checker=True)


def _init(fidelity: str, duration_s: float) -> None:
    global ENV
    ENV = make_env(fidelity, duration_s)


def features(obs: dict, integral: float, r0_c: float) -> np.ndarray:
    e = float(obs["t_peak_c"][0] - obs["reference_c"][0])
    rise = float(obs["reference_now_c"][0]) - r0_c
    return np.array([1.0, e / 10.0, integral / 10.0, rise / 30.0, float(obs["reference_slope_k_per_s"][0]) / 5.0])


def episode(weights: np.ndarray, seed: int) -> tuple[float, float]:
    """(return, RMSE [K] of the measured temperature against r) of one episode."""
    env = ENV
    obs, _ = env.reset(seed=int(seed))
    integral = 0.0
    r0 = float(obs["reference_now_c"][0])  # r(0): the specimen's initial temperature
    dt = env.unwrapped.frame_period_s
    total = 0.0
    sq, n = 0.0, 0
    while True:
        a = np.clip(weights @ features(obs, integral, r0), -1.0, 1.0)
        obs, reward, terminated, truncated, info = env.step(np.array([a]))
        total += reward
        if info["t_measured_c"] is not None:
            e = info["t_measured_c"] - info["reference_measured_c"]
            sq += e * e
            n += 1
            integral = float(np.clip(integral + e * dt, -50.0, 50.0))
        if terminated or truncated:
            return total, (math.sqrt(sq / n) if n else math.inf) + (1e3 if terminated else 0.0)


def score(args: tuple[np.ndarray, list[int]]) -> tuple[float, float]:
    weights, seeds = args
    runs = [episode(weights, s) for s in seeds]
    return float(np.mean([r for r, _ in runs])), float(np.mean([e for _, e in runs]))


def adaptive_rmse(seeds: list[int]) -> float:
    """The paper's adaptive law over the same episodes (lasertwin.apps.envs.ControllerPolicy)."""
    import lasertwin.apps.envs as envs
    from lasertwin.control.builtin import AdaptiveController

    env = ENV
    out = []
    for s in seeds:
        policy = envs.ControllerPolicy(AdaptiveController(), env)
        obs, _ = env.reset(seed=s, options=policy.reset_options())
        sq, n = 0.0, 0
        while True:
            obs, _, term, trunc, info = env.step(policy(obs))
            if info["t_measured_c"] is not None:
                sq += (info["t_measured_c"] - info["reference_measured_c"]) ** 2
                n += 1
            if term or trunc:
                break
        out.append(math.sqrt(sq / n))
    return float(np.mean(out))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--iterations", type=int, default=12)
    p.add_argument("--population", type=int, default=16)
    p.add_argument("--elite", type=int, default=4)
    p.add_argument("--episodes", type=int, default=2, help="specimens per candidate")
    p.add_argument("--duration", type=float, default=10.0, help="episode length [s] (half ramp to 50 degC, half hold)")
    p.add_argument("--fidelity", default="fast", choices=("fast", "full"))
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results/cem")
    args = p.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    dim = 5
    mu = np.zeros(dim)
    sigma = np.full(dim, 0.5)
    train_seeds = [1000 + i for i in range(args.episodes)]
    test_seeds = [2000 + i for i in range(3)]
    curve = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers, initializer=_init, initargs=(args.fidelity, args.duration)) as pool:
        _init(args.fidelity, args.duration)
        reference = adaptive_rmse(test_seeds)
        print(f"adaptive law (Eq. 3 MRAC) on the test specimens: RMSE {reference:.2f} K")
        for it in range(args.iterations):
            cands = mu + sigma * rng.standard_normal((args.population, dim))
            results = list(pool.map(score, [(w, train_seeds) for w in cands]))
            returns = np.array([r for r, _ in results])
            elite = cands[np.argsort(returns)[-args.elite:]]
            mu = elite.mean(axis=0)
            sigma = np.maximum(elite.std(axis=0), 0.05)
            _, test_rmse = score((mu, test_seeds))
            curve.append((it + 1, float(returns.max()), float(np.mean(returns)), test_rmse))
            print(f"iteration {it + 1:2d}: best return {returns.max():10.1f}, mean {returns.mean():10.1f}; "
                  f"elite mean on test specimens: RMSE {test_rmse:.2f} K  ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
    print("final weights [1, e, E, rise, slope]:", np.array2string(mu, precision=3))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = np.array(curve)
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    ax.plot(c[:, 0], np.minimum(c[:, 3], 20.0), "o-", color="tab:red", label="CEM elite mean (test specimens)")
    ax.axhline(reference, color="k", ls="--", lw=1.0, label=f"adaptive law, Eq. 3 ({reference:.2f} K)")
    ax.set_xlabel("CEM iteration")
    ax.set_ylabel("RMSE of T_peak against r(t) [K]")
    ax.set_title(f"Linear policy by CEM on lasertwin/SpotHeating-v0 ({args.fidelity}, {args.duration:g} s episodes)",
                 fontsize=9)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "cem_learning_curve.png", dpi=110)
    np.savetxt(out / "cem_learning_curve.csv", c, delimiter=",", header="iteration,best_return,mean_return,test_rmse_k")
    print(f"wrote {out / 'cem_learning_curve.png'} and .csv ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
