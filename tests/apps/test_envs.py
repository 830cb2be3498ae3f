"""The Gymnasium environments: API conformance, the environment is the twin (bit for bit), seeds,
bad actions, vectorised use, rendering and recording."""

from __future__ import annotations

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lasertwin.apps.envs as envs
from lasertwin.physics.camera import CameraConfig
from lasertwin.control.builtin import AdaptiveController, PIController
from lasertwin.exceptions import ParameterError
from lasertwin.tasks.region.geometry import Region
from lasertwin.apps.study import StudyConfig, plan_trials
from lasertwin.tasks.spot import Profile, rmse
from lasertwin.apps.trial import run_trial

SHORT = Profile(target_c=40.0, ramp_s=0.3, hold_s=0.2)  # 50 frames


@pytest.fixture(scope="module")
def env():
    e = envs.SpotHeatingEnv(tissue="gelatin", profile=SHORT, action="d_f_m")
    yield e
    e.close()


def run_policy(env, policy, seed):
    obs, _ = env.reset(seed=seed, options=policy.reset_options())
    rows = []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rows.append(info)
        if terminated or truncated:
            return rows


def column(rows, key):
    return np.array([r[key] for r in rows], dtype=np.float64)  # None (no reading) -> NaN


SMALL_REGION = dict(region=Region.disc(radius_m=2e-3), margin_m=1e-3, camera=CameraConfig(roi_size_px=48),
                    profile=Profile(target_c=40.0, ramp_s=0.1, hold_s=0.1))


def test_check_env_passes_spot():
    for fidelity in ("fast", "full"):
        e = gym.make("lasertwin/SpotHeating-v0", profile=SHORT, fidelity=fidelity)
        check_env(e.unwrapped, skip_render_check=fidelity == "full")  # the full render: test_render_and_record
        e.close()


def test_check_env_passes_region():
    e = gym.make("lasertwin/RegionHeating-v0", **SMALL_REGION)
    check_env(e.unwrapped, skip_render_check=True)  # the same renderer as the spot task's
    e.close()


def test_the_region_env_interlock_watches_the_hottest_pixel_of_a_window_covering_its_reach():
    e = envs.RegionHeatingEnv(**SMALL_REGION)
    e.reset(seed=0)
    assert e.bench.config.safety.watch == "hottest"
    xy = e.bench.camera.plane_xy_m
    r0, c0 = e.bench.camera.roi_origin(e.centre_m)
    n = e.bench.config.camera.roi_size_px
    window = xy[r0:r0 + n, c0:c0 + n] - e.centre_m
    edge = np.concatenate([window[0], window[-1], window[:, 0], window[:, -1]])
    # every point the beam can reach (the reach circle, plus the spot-off-target limit) is inside
    assert np.hypot(*edge.T).min() > e.reach_m + e.bench.config.safety.max_spot_offset_m
    e.close()


def test_region_actions_stay_feasible():
    e = envs.RegionHeatingEnv(**SMALL_REGION)
    e.reset(seed=0)
    with pytest.raises(ParameterError, match="action="):
        e.step(np.array([0.0, np.nan, 0.0, 0.0]))
    dt = e.frame_period_s
    v_prev = np.zeros(2)
    for k in range(8):  # full speed one way, then the other: the velocity slews
        a = np.array([0.5, 3.0 if k < 4 else -1.0, 0.0, -0.5])
        obs, reward, terminated, truncated, info = e.step(a)
        assert info["action_clipped"] == (k < 4)
        v = e.lateral_velocity_m_per_s
        assert np.hypot(*(v - v_prev)) <= e.lateral_accel_m_per_s2 * dt * (1 + 1e-12)
        assert np.hypot(*(e.lateral_target_m - e.centre_m)) <= e.reach_m * (1 + 1e-12)
        v_prev = v
        assert all(np.all(np.isfinite(x)) for x in obs.values()) and math.isfinite(reward)
        if terminated or truncated:
            break
    e.close()


def test_the_environment_is_the_study_trial(env):
    """The paper's adaptive law as a policy over the environment gives the study's trial: the
    same specimen and seeds, the same series and RMSE to the last bit."""
    seed = 7
    policy = envs.ControllerPolicy(AdaptiveController(env.template.controller.adaptive), env)
    rows = run_policy(env, policy, seed)
    spec = plan_trials(StudyConfig(tissues=("gelatin",), trials=1, seed=seed, template=env.template))[0]
    assert env.trial_config == spec.config
    result = run_trial(spec.config)
    s = result.series
    assert len(rows) == len(s["time_s"]) == 50
    for key in ("t_true_c", "t_measured_c", "reference_measured_c", "d_f_command_m", "d_f_actual_m"):
        assert np.array_equal(column(rows, key), s[key], equal_nan=True), key
    got = rmse(column(rows, "t_measured_c"), column(rows, "reference_measured_c"))
    assert got == result.metrics["rmse_measured_k"]


def test_same_seed_same_episode_other_seed_other_specimen(env):
    actions = np.linspace(-0.9, 0.9, 20).reshape(-1, 1) * 0.1 + 0.3

    def episode(seed):
        obs, info = env.reset(seed=seed)
        out = [obs]
        for a in actions:
            out.append(env.step(a)[0])
        return info, env.trial_config.bench.specimen, out

    i1, s1, o1 = episode(11)
    i2, s2, o2 = episode(11)
    i3, s3, o3 = episode(12)
    assert s1 == s2 and s1 != s3
    assert all(all(np.array_equal(a[k], b[k]) for k in a) for a, b in zip(o1, o2))
    assert any(not np.array_equal(a["t_peak_c"], b["t_peak_c"]) for a, b in zip(o1, o3))


def test_random_tissue_is_drawn_from_the_seed():
    e = envs.SpotHeatingEnv(tissue=None, profile=SHORT, fidelity="fast")
    tissues = {e.reset(seed=s)[1]["tissue"] for s in range(6)}
    assert e.reset(seed=3)[1]["tissue"] == e.reset(seed=3)[1]["tissue"]
    assert len(tissues) > 1
    e.close()


def test_bad_actions_raise_or_clip_and_leave_no_nan(env):
    env.reset(seed=2)
    lo, hi = env.action_space.low[0], env.action_space.high[0]
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ParameterError, match="action="):
            env.step(np.array([bad]))
    with pytest.raises(ParameterError, match="shape"):
        env.step(np.array([0.1, 0.2]))
    # the rejected calls changed nothing: the episode is the one of a clean reset
    obs_a, *_ , info_a = env.step(np.array([hi + 5.0]))
    assert info_a["action_clipped"] and info_a["d_f_command_m"] == hi
    env.reset(seed=2)
    obs_b, *_, info_b = env.step(np.array([hi]))
    assert not info_b["action_clipped"]
    assert all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a)
    assert all(np.all(np.isfinite(v)) for v in obs_a.values())
    assert info_a["t_true_c"] == info_b["t_true_c"]
    assert env.observation_space.contains(obs_a)


def test_normalised_action_maps(env):
    lo, hi = env.focus.range_m
    e = envs.SpotHeatingEnv(profile=SHORT, action="d_f")
    assert e.d_f_for_action([-1.0])[0] == lo and e.d_f_for_action([1.0])[0] == hi
    assert math.isclose(e.d_f_for_action([0.0])[0], 0.5 * (lo + hi), rel_tol=1e-12)
    ei = envs.SpotHeatingEnv(profile=SHORT, action="intensity")
    i_lo, i_hi = ei.focus.limits.low_w_per_m2, ei.focus.limits.high_w_per_m2
    d_mid = ei.d_f_for_action([0.0])[0]
    # the geometric mean of the intensity limits, through Eq. 2
    assert math.isclose(ei.focus.beam.peak_intensity_w_per_m2(d_mid), math.sqrt(i_lo * i_hi), rel_tol=1e-9)
    for x in (-0.7, 0.2, 0.95):
        assert math.isclose(e.action_for_d_f(e.d_f_for_action([x])[0])[0], x, abs_tol=1e-12)
    e.close()
    ei.close()


def test_other_controllers_run_as_policies(env):
    policy = envs.ControllerPolicy(PIController(env.template.controller.pi), env)
    rows = run_policy(env, policy, 4)
    cfg = env.trial_config
    result = run_trial(replace(cfg, controller=replace(cfg.controller, spec="pi")))
    assert np.array_equal(column(rows, "t_true_c"), result.series["t_true_c"])


def test_vector_envs():
    kwargs = dict(profile=Profile(target_c=40.0, ramp_s=0.05, hold_s=0.05), fidelity="fast")
    fns = [lambda: gym.make("lasertwin/SpotHeating-v0", **kwargs) for _ in range(2)]
    for vec_cls in (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv):
        vec = vec_cls(fns)
        obs, info = vec.reset(seed=[1, 2])
        assert obs["t_peak_c"].shape == (2, 1)
        for _ in range(12):  # past the end: the envs reset themselves
            obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 1)))
            assert np.all(np.isfinite(reward))
        vec.close()


def test_render_and_record(tmp_path):
    e = envs.SpotHeatingEnv(profile=Profile(target_c=40.0, ramp_s=0.1, hold_s=0.1), render_mode="rgb_array",
                            record=str(tmp_path / "ep.rrd"), image=True)  # rendering after heating: the spot shows
    obs, _ = e.reset(seed=0)
    assert obs["image"].shape == (e.template.bench.camera.roi_size_px,) * 2
    done = False
    while not done:
        obs, r, term, trunc, info = e.step(np.array([0.0]))
        done = term or trunc
    img = e.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.std() > 0
    e.close()
    assert (tmp_path / "ep.rrd").stat().st_size > 1000


def test_a_rejected_reset_leaves_the_episode_as_it_was(env):
    env.reset(seed=5)
    env.step(np.array([0.3]))
    for options in ({"d_f_m": np.nan}, {"unknown": 1}, {"preposition": 3}):
        with pytest.raises(ParameterError, match="options"):
            env.reset(seed=6, options=options)
    assert env.trial_config == plan_trials(StudyConfig(tissues=("gelatin",), trials=1, seed=5, template=env.template))[0].config
    second = env.step(np.array([0.3]))[4]
    assert second["time_s"] == env.frame_period_s and math.isfinite(second["t_true_c"])  # the episode goes on


def test_end_of_step_penalises_every_frame_left_and_says_why() -> None:
    from types import SimpleNamespace

    from lasertwin.apps.envs.episode import end_of_step

    released = []
    event = SimpleNamespace(as_dict=lambda: {"rule": "rate"})
    bench = SimpleNamespace(interlock=SimpleNamespace(event=event), release=lambda: released.append(True))
    info: dict = {}
    reward, term, trunc = end_of_step(bench, info, -2.0, tripped=True, runaway=False, frames_left=7,
                                      trip_penalty=100.0, at_end=False)
    assert (reward, term, trunc) == (-702.0, True, False)
    assert info == {"interlock": {"rule": "rate"}, "status": "interlock"} and released == [True]
    bench.interlock.event = None
    info = {}
    assert end_of_step(bench, info, -1.0, tripped=False, runaway=False, frames_left=1, trip_penalty=100.0,
                       at_end=True) == (-1.0, False, True)
    assert info == {"status": "ok"} and len(released) == 2
    info = {}
    assert end_of_step(bench, info, -1.0, tripped=False, runaway=False, frames_left=5, trip_penalty=100.0,
                       at_end=False) == (-1.0, False, False)
    assert info == {} and len(released) == 2
    assert end_of_step(bench, info, 0.0, tripped=False, runaway=True, frames_left=3, trip_penalty=10.0,
                       at_end=False) == (-30.0, True, False)
    assert info["status"] == "runaway"
