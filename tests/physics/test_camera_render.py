"""The camera's compiled per-frame passes (lasertwin.physics.camera.render) against the numpy forms
they replace (scipy's CSR product, the tables, the readout's array operations), bit for bit, and
the buffers they fill: a frame never shares its image with the next, nor the lag its state with
the caller."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import sparse

from lasertwin.physics.camera import CameraConfig, DetectorLag, ThermalCamera
from lasertwin.physics.camera.radiometry import UniformTable, radiance_table
from lasertwin.physics.camera.render import EMPTY, gather_pass, readout_pass, readout_value, table_args
from lasertwin.physics.layout import camera_pose, default_tissue_plane
from lasertwin.physics.safety import Interlock, SafetyConfig


def _stencils(rng, n_px=300, k=16, n_cells=2000):
    indices = rng.integers(0, n_cells, size=n_px * k).astype(np.uintp)
    weights = rng.standard_normal(n_px * k).astype(np.float32).astype(np.float64)  # the pixel map's float32
    mat = sparse.csr_matrix((weights, indices.astype(np.int64), np.arange(0, n_px * k + 1, k)), shape=(n_px, n_cells))
    return indices, weights, k, mat


def test_gather_pass_is_the_csr_product_plus_background_through_the_table_bit_for_bit():
    rng = np.random.default_rng(5)
    indices, weights, k, mat = _stencils(rng)
    surface = 20.0 + 30.0 * rng.random(2000)
    bg = np.where(rng.random(300) < 0.2, 0.3 * rng.random(300), 0.0)
    plain = np.empty(300)
    total = gather_pass(indices, weights, k, surface, EMPTY, *table_args(None), plain)
    assert np.array_equal(plain, mat @ surface)
    assert total == pytest.approx(plain.sum(), rel=1e-12)
    with_bg = np.empty(300)
    gather_pass(indices, weights, k, surface, bg, *table_args(None), with_bg)
    assert np.array_equal(with_bg, mat @ surface + bg)
    table = radiance_table()
    to_det = UniformTable(table.t0, table.inv_dt, 0.95 * table.l_grid + 0.05 * 4.0)
    tabled = np.empty(300)
    gather_pass(indices, weights, k, surface, bg, *table_args(to_det), tabled)
    assert np.array_equal(tabled, to_det(mat @ surface + bg))


def test_gather_pass_total_is_not_finite_only_when_a_read_cell_is_not():
    rng = np.random.default_rng(6)
    indices, weights, k, _ = _stencils(rng, n_px=50, n_cells=5000)
    surface = np.full(5000, 25.0)
    unread = np.setdiff1d(np.arange(5000), indices)[0]
    surface[unread] = np.nan
    out = np.empty(50)
    assert np.isfinite(gather_pass(indices, weights, k, surface, EMPTY, *table_args(None), out))
    surface[indices[7 * k + 3]] = np.inf
    assert not np.isfinite(gather_pass(indices, weights, k, surface, EMPTY, *table_args(None), out))


def test_readout_value_adds_the_scaled_noise_and_bias_then_rounds_to_the_step():
    assert readout_value(30.0, 2.0, 0.05, 0.0, 0.0) == 30.1
    assert readout_value(30.0, 2.0, 0.0, 0.0, 0.0) == 30.0  # NETD 0: the noise is not read
    assert readout_value(30.0, 0.0, 0.0, -0.25, 0.0) == 29.75
    assert readout_value(30.004, 0.0, 0.0, 0.0, 0.01) == pytest.approx(30.0, abs=1e-12)
    assert readout_value(30.006, 0.0, 0.0, 0.0, 0.01) == pytest.approx(30.01, abs=1e-12)
    assert readout_value(0.125, 0.0, 0.0, 0.0, 0.25) == 0.0  # a tie goes to the even step (np.rint)
    assert readout_value(0.375, 0.0, 0.0, 0.0, 0.25) == 0.5


def test_readout_pass_is_the_array_readout_bit_for_bit():
    rng = np.random.default_rng(7)
    image = 20.0 + 30.0 * rng.random(576)
    noise = rng.standard_normal(576)
    netd, bias, q = 0.05, 0.137, 0.01
    expected = np.rint((image + noise * netd + bias) * (1.0 / q)) * q  # the numpy readout's operations
    out = np.empty(576)
    readout_pass(image, *table_args(None), noise, netd, bias, q, out)
    assert np.array_equal(out, expected)
    table = radiance_table()
    from_det = UniformTable(float(table.l_grid[0] ** 0.25), 1.0e3, 20.0 + np.arange(5000) * 1e-2, root4=True)
    readout_pass(image, *table_args(from_det), EMPTY, 0.0, 0.0, 0.0, out)
    assert np.array_equal(out, from_det(image))


def _camera(config, seed=0):
    x = np.linspace(-0.04, 0.04, 81)
    pos, rot = camera_pose()
    return ThermalCamera(config, pos, rot, default_tissue_plane(), x, x, np.random.default_rng(seed)), x


@pytest.mark.parametrize("config", [CameraConfig(), CameraConfig(blur_sigma_px=0.0), CameraConfig(roi_size_px=96)])
def test_a_frames_image_is_its_own_after_the_next_exposure(config):
    cam, x = _camera(config)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    first = cam.expose(0.0, 30.0 + 10.0 * np.exp(-(xx**2 + yy**2) / 1e-5), np.zeros(2))
    kept = first.image_c.copy()
    second = cam.expose(0.01, np.full((81, 81), 45.0), np.zeros(2))
    assert not np.shares_memory(first.image_c, second.image_c)
    assert not first.image_c.flags.writeable
    np.testing.assert_array_equal(first.image_c, kept)
    assert abs(second.image_c.mean() - 45.0) < 0.1  # the second frame read its own scene


def test_the_lags_step_is_its_state_and_the_call_a_copy_independent_of_the_scene():
    lag = DetectorLag(0.01, 0.01)
    scene = np.full((3, 4), 20.0)
    lag.step(scene)
    scene[:] = 99.0  # the caller reuses its array: the lag kept its own copy of the scene
    a, b0, b1 = lag.coefficients
    stepped = lag.step(np.full((3, 4), 30.0))
    assert stepped is lag.reading
    np.testing.assert_allclose(stepped, a * 20.0 + b0 * 20.0 + b1 * 30.0, rtol=0, atol=1e-12)
    copy = lag(np.full((3, 4), 30.0))
    assert copy is not lag.reading and not np.shares_memory(copy, lag.reading)
    copy[:] = 0.0
    assert lag.reading.min() > 20.0
    again = lag.step(lag.reading)  # its own state as the scene: read before it is overwritten
    assert np.all(np.isfinite(again))


def test_is_fresh_judges_repeats_as_array_equal_does():
    lock = Interlock(SafetyConfig())
    frame = lambda image: type("F", (), {"image_c": image})()  # noqa: E731 - the one field it reads
    img = np.full((24, 24), 30.0)
    assert lock.is_fresh(frame(img)) and not lock.is_fresh(frame(img.copy()))  # a bit-for-bit repeat
    assert lock.is_fresh(frame(img[:20]))  # another shape is a new image
    nan = img.copy()
    nan[3, 3] = np.nan
    assert lock.is_fresh(frame(nan)) and lock.is_fresh(frame(nan.copy()))  # NaN never equals NaN
    assert lock.is_fresh(frame(img.astype(np.float32) + np.float32(0.1)))


def test_gather_pass_widens_float32_weights_and_takes_16_bit_indices_to_the_same_sums():
    rng = np.random.default_rng(8)
    indices, weights, k, mat = _stencils(rng, n_cells=2000)
    surface = 20.0 + 30.0 * rng.random(2000)
    want = np.empty(300)
    gather_pass(indices, weights, k, surface, EMPTY, *table_args(None), want)
    got = np.empty(300)
    gather_pass(indices.astype(np.uint16), weights.astype(np.float32), k, surface, EMPTY, *table_args(None), got)
    assert np.array_equal(got, want) and np.array_equal(got, mat @ surface)


def test_the_last_region_shortcut_follows_the_spot():
    # frames around one spot, another, then the first again: each is the frame a fresh camera
    # takes of that spot (the cached region is the one asked for, not the last one used)
    config = CameraConfig.ideal(roi_size_px=24, blur_sigma_px=0.5)
    cam, x = _camera(config)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    surface = 30.0 + 10.0 * np.exp(-((xx - 0.002) ** 2 + yy**2) / 1e-5) + 100.0 * xx
    spots = (np.array([0.0, 0.0]), np.array([0.006, -0.004]), np.array([0.0, 0.0]))
    frames = [cam.expose(0.01 * i, surface, s) for i, s in enumerate(spots)]
    assert (frames[0].row0, frames[0].col0) != (frames[1].row0, frames[1].col0)
    for i, (frame, spot) in enumerate(zip(frames, spots)):
        fresh = _camera(config)[0].expose(0.01 * i, surface, spot)
        assert (frame.row0, frame.col0) == (fresh.row0, fresh.col0)
        np.testing.assert_array_equal(frame.image_c, fresh.image_c)
    np.testing.assert_array_equal(frames[0].image_c, frames[2].image_c)


def test_the_lag_steps_a_state_that_was_replaced():
    # the compiled loop puts a lag's state back by assigning new arrays: the next step reads those
    lag = DetectorLag(0.01, 0.01)
    lag.step(np.full((3, 4), 20.0))
    lag.step(np.full((3, 4), 25.0))
    reading, scene = np.full((3, 4), 40.0), np.full((3, 4), 50.0)
    lag.reading, lag.scene = reading, scene
    a, b0, b1 = lag.coefficients
    out = lag.step(np.full((3, 4), 60.0))
    assert out is reading
    np.testing.assert_allclose(out, a * 40.0 + b0 * 50.0 + b1 * 60.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(lag.scene, 60.0)
