"""The microbolometer's thermal lag (lasertwin.physics.camera.lag) against the closed forms of a
first-order lag, and in the camera: a step through one exposure, tau = 0 unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.camera import CameraConfig, DetectorLag, ThermalCamera, lag_coefficients
from lasertwin.physics.layout import camera_pose, default_tissue_plane

TAU_S = 0.010


def _run(lag: DetectorLag, scene_at, n: int) -> np.ndarray:
    """The lagged reading at exposures 0 .. n - 1 of the scalar scene ``scene_at(t)``."""
    h = lag.period_s
    return np.array([lag(np.array([scene_at(k * h)]))[0] for k in range(n)])


def test_coefficients_pass_a_constant_scene_and_decay_as_exp():
    a, b0, b1 = lag_coefficients(0.01, TAU_S)
    assert a == pytest.approx(math.exp(-1.0), rel=1e-15)
    assert a + b0 + b1 == pytest.approx(1.0, abs=1e-15)
    # a vanishing lag follows the scene: b1 -> 1, a, b0 -> 0
    a, b0, b1 = lag_coefficients(0.01, 1e-6)
    assert (a, b0, b1) == pytest.approx((0.0, 1e-4, 1.0 - 1e-4), abs=1e-12)


def test_the_step_response_reaches_1_minus_1_over_e_one_tau_after_the_step():
    h = 1e-4  # a fine tick: the step is a ramp over one tick, so the crossing is tau + h/2
    lag = DetectorLag(TAU_S, h)
    y = _run(lag, lambda t: 0.0 if t < 0.5 * h else 1.0, 400)
    t = np.arange(y.size) * h
    k = int(np.argmax(y >= 1.0 - math.exp(-1.0)))
    crossing = np.interp(1.0 - math.exp(-1.0), y[k - 1:k + 1], t[k - 1:k + 1])
    assert crossing == pytest.approx(TAU_S + 0.5 * h, abs=0.05 * h)
    # and the whole response is the closed form of the lag of that ramp, to round-off
    after = t >= h
    closed = 1.0 - (TAU_S / h) * (math.exp(h / TAU_S) - 1.0) * np.exp(-t[after] / TAU_S)
    np.testing.assert_allclose(y[after], closed, atol=1e-12)


def test_at_the_camera_frame_period_a_step_is_still_exact_at_every_frame():
    h = 0.01  # the A655sc's 100 Hz, one tau a frame
    lag = DetectorLag(TAU_S, h)
    y = _run(lag, lambda t: 0.0 if t < 0.5 * h else 1.0, 10)
    t = np.arange(10) * h
    closed = 1.0 - (TAU_S / h) * (math.exp(h / TAU_S) - 1.0) * np.exp(-t[1:] / TAU_S)
    np.testing.assert_allclose(y[1:], closed, atol=1e-12)
    assert y[0] == 0.0  # the detector starts in equilibrium with the first scene


def test_a_ramp_lags_by_exactly_tau():
    rate = 250.0  # K/s, about what the spot's centre sees at the start of the paper's ramp
    lag = DetectorLag(TAU_S, 0.01)
    y = _run(lag, lambda t: 20.0 + rate * t, 30)  # 30 frames = 30 tau: the start has decayed (e^-30)
    t = 29 * 0.01
    assert (20.0 + rate * t - y[-1]) / rate == pytest.approx(TAU_S, rel=1e-9)


def _camera(tau_s: float) -> ThermalCamera:
    x = np.linspace(-0.04, 0.04, 81)
    pos, rot = camera_pose()
    cfg = CameraConfig.ideal(detector_time_constant_s=tau_s)
    return ThermalCamera(cfg, pos, rot, default_tissue_plane(), x, x, np.random.default_rng(0), emissivity_true=0.95)


def test_the_camera_reads_the_lagged_scene_through_a_step():
    lagged, plain = _camera(TAU_S), _camera(0.0)
    assert plain.lag is None and lagged.lag is not None
    cold, hot = np.full((81, 81), 30.0), np.full((81, 81), 50.0)
    spot = np.zeros(2)
    first = lagged.expose(0.0, cold, spot)
    np.testing.assert_array_equal(first.image_c, plain.expose(0.0, cold, spot).image_c)  # equilibrium at the start
    b1 = lag_coefficients(0.01, TAU_S)[2]
    frame = lagged.expose(0.01, hot, spot)  # the scene rose linearly to 50 over the frame
    # the reading is the lagged temperature 30 + 20 b1 (the ideal camera reads its scene to ~1 mK)
    np.testing.assert_allclose(frame.image_c, 30.0 + 20.0 * b1, atol=2e-3)
    assert plain.expose(0.01, hot, spot).image_c == pytest.approx(50.0, abs=2e-3)


def test_the_time_constant_is_checked():
    with pytest.raises(ParameterError, match="detector_time_constant_s"):
        CameraConfig(detector_time_constant_s=-0.001)
    with pytest.raises(ParameterError, match="detector_time_constant_s"):
        CameraConfig(detector_time_constant_s=0.5)
    assert CameraConfig().detector_time_constant_s == 0.0


def test_the_pixels_keep_following_the_scene_through_a_dropped_frame():
    x = np.linspace(-0.04, 0.04, 81)
    pos, rot = camera_pose()
    cfg = CameraConfig.ideal(detector_time_constant_s=TAU_S, drop_probability=0.99)
    cam = ThermalCamera(cfg, pos, rot, default_tissue_plane(), x, x, np.random.default_rng(0), emissivity_true=0.95)
    lag = DetectorLag(TAU_S, 0.01)  # the same lag, never dropped
    for k, level in enumerate((30.0, 50.0, 50.0, 40.0)):
        scene = np.full((81, 81), level)
        cam.expose(k * 0.01, scene, np.zeros(2))
        expected = lag(scene)
        np.testing.assert_array_equal(cam.lag.reading, expected)
