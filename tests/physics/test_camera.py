import math

import numpy as np
import pytest
from scipy.integrate import quad

from lasertwin.physics.camera import BAND_M, LENS_FOCAL_LENGTHS_M, WINDOW_MODES, CameraConfig, Frame, ThermalCamera, band_radiance, measure_eq3, peak_temperature, radiance_to_temperature, sample_surface, surface_laplacian
from lasertwin.exceptions import CameraError, ParameterError
from lasertwin.physics.layout import CAMERA_DISTANCE_M, CAMERA_TILT_RAD, camera_pose, default_tissue_plane

H, C, KB = 6.62607015e-34, 299792458.0, 1.380649e-23


def graded_axis(half_width_m=0.04, core_half_m=1.25e-3, core_cell_m=2e-4, growth=1.2, max_cell_m=4e-3):
    """Cell centres of a solver-like graded axis: the solver's own grid builder, lateral axis."""
    from lasertwin.physics.bioheat import Grid

    grid = Grid.graded(size_m=(2 * half_width_m, 2 * half_width_m, 0.02), core_half_width_m=core_half_m,
                       core_cell_m=core_cell_m, lateral_growth=growth, max_lateral_cell_m=max_cell_m)
    return grid.x_centres_m


X = graded_axis()
Y = graded_axis()
XX, YY = np.meshgrid(X, Y, indexing="ij")


def gaussian_field(amplitude_k, width_m, centre=(0.0, 0.0), base_c=21.0):
    return base_c + amplitude_k * np.exp(-2.0 * ((XX - centre[0]) ** 2 + (YY - centre[1]) ** 2) / width_m**2)


def make_camera(config=None, seed=0, **kwargs):
    pos, rot = camera_pose()
    return ThermalCamera(
        config or CameraConfig.ideal(), pos, rot, default_tissue_plane(), X, Y, np.random.default_rng(seed), **kwargs
    )


@pytest.fixture(scope="module")
def ideal():
    return make_camera()


def planck_band(t_c):
    t = t_c + 273.15
    f = lambda lam: 2 * H * C**2 / lam**5 / math.expm1(H * C / (lam * KB * t))
    return quad(f, *BAND_M, epsabs=0, epsrel=1e-12)[0]


def planck_inverse(radiance):
    lo, hi = -50.0, 500.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if planck_band(mid) < radiance else (lo, mid)
    return 0.5 * (lo + hi)


# --- geometry -----------------------------------------------------------------------------------


def test_specimen_centre_images_at_the_principal_point(ideal):
    u, v = ideal.project(np.zeros(2))
    assert u == pytest.approx(319.5, abs=1e-9) and v == pytest.approx(239.5, abs=1e-9)


def test_pixel_footprint_matches_pinhole_geometry(ideal):
    # Across the optical axis: D p / f along x; along y the 40 deg tilt stretches it by 1/cos.
    xy = ideal.plane_xy_m
    dx = np.mean(xy[239:241, 320, 0] - xy[239:241, 319, 0])  # rows straddling the axis
    dy = xy[239, 319, 1] - xy[240, 319, 1]  # image up = specimen +y
    along = CAMERA_DISTANCE_M * 17e-6 / 24.6e-3
    assert dx == pytest.approx(along, rel=1e-4)
    assert dy == pytest.approx(along / math.cos(CAMERA_TILT_RAD), rel=1e-3)


def test_project_inverts_the_pixel_rays(ideal):
    rng = np.random.default_rng(1)
    v = rng.integers(0, 480, 50)
    u = rng.integers(0, 640, 50)
    uv = ideal.project(ideal.plane_xy_m[v, u])
    np.testing.assert_allclose(uv, np.column_stack([u, v]), atol=1e-6)


def test_window_modes_and_rates():
    assert {k: (m.height_px, m.frame_rate_hz) for k, m in WINDOW_MODES.items()} == {
        "640x480": (480, 50.0),
        "640x240": (240, 100.0),
        "640x120": (120, 200.0),
    }
    assert LENS_FOCAL_LENGTHS_M["25deg"] == 24.6e-3
    cam = make_camera(CameraConfig.ideal(window="640x120"))
    assert cam.frame_period_s == pytest.approx(0.005)
    assert cam.window_rows == (180, 300)  # centred on the optical axis (row 239.5)
    frame = cam.expose(0.0, gaussian_field(5.0, 4e-3), full=True)
    assert frame.image_c.shape == (120, 640) and frame.row0 == 180 and frame.col0 == 0


def test_pixels_beyond_the_specimen_read_the_background():
    cam = make_camera(CameraConfig.ideal(window="640x480", background_c=18.5))
    frame = cam.expose(0.0, gaussian_field(10.0, 4e-3), full=True)
    outside = ~frame.on_specimen
    # The 25 deg lens at 0.35 m sees ~155 mm across: the 80 mm specimen leaves both sides as table.
    assert outside[:, 0].all() and outside[:, -1].all()
    assert np.all(frame.image_c[outside] == 18.5)
    half = X[-1] + 0.5 * (X[-1] - X[-2])  # the grid's extent: half a spacing beyond the last centre
    xy = frame.plane_xy_m
    inside_geom = (np.abs(xy[..., 0]) < half - 1e-4) & (np.abs(xy[..., 1]) < half - 1e-4)
    assert np.all(frame.on_specimen[inside_geom])


@pytest.mark.parametrize("method", ["linear", "cubic"])
def test_noise_free_pixels_read_the_field_at_their_plane_point(method):
    # On the 0.2 mm core cells: bilinear errs by <= h^2/8 (|T_xx| + |T_yy|) <= h^2 A / W^2; the
    # 4-point cubic by <= 2 (9/16) h^4 max|d4T/dx4| / 24 (+ float32 weights, 1e-5 K).
    cam = make_camera(CameraConfig.ideal(interpolation=method))
    amp, width = 30.0, 3e-3
    frame = cam.expose(0.0, gaussian_field(amp, width), np.zeros(2))
    xy = frame.plane_xy_m
    core = np.all(np.abs(xy) < 1.2e-3, axis=-1)
    analytic = 21.0 + amp * np.exp(-2 * np.sum(xy**2, axis=-1) / width**2)
    err = np.abs(frame.image_c - analytic)[core]
    assert core.sum() > 60
    h = 2e-4
    if method == "linear":
        bound = h**2 * amp / width**2
        assert 0.3 * bound < np.max(err) <= bound  # the bound is tight, not vacuous
    else:
        d4 = 3 * amp * (4 / width**2) ** 2  # |d4/dx4| of the Gaussian at its centre
        assert np.max(err) <= 2 * 9 / 16 * h**4 * d4 / 24 + 1e-5


def test_sample_surface_reproduces_bilinear_functions_exactly():
    f = 3.0 + 200.0 * XX - 150.0 * YY + 4e4 * XX * YY
    rng = np.random.default_rng(2)
    pts = rng.uniform(-0.039, 0.039, (200, 2))
    # bilinear per cell and held flat beyond the outer centres: compare only inside the centres
    pts = pts[(np.abs(pts) < X[-1]).all(axis=1)]
    expect = 3.0 + 200.0 * pts[:, 0] - 150.0 * pts[:, 1] + 4e4 * pts[:, 0] * pts[:, 1]
    np.testing.assert_allclose(sample_surface(X, Y, f, pts), expect, rtol=0, atol=1e-12)
    assert sample_surface(X, Y, f, (0.001, 0.002)) == pytest.approx(3.0 + 0.2 - 0.3 + 0.08, abs=1e-12)
    with pytest.raises(ParameterError):
        sample_surface(X, Y, f, (0.05, 0.0))


# --- measurements of Eq. 3 -------------------------------------------------------------------------


@pytest.mark.parametrize("spot", [(0.0, 0.0), (0.1e-3, 0.05e-3), (0.37e-3, -0.61e-3)])
@pytest.mark.parametrize("width_m", [2.5e-3, 4e-3, 6e-3, 10e-3])
def test_peak_temperature_of_a_gaussian_field(ideal, spot, width_m):
    amp = 30.0
    frame = ideal.expose(0.0, gaussian_field(amp, width_m, spot), spot)
    assert peak_temperature(frame, spot, ideal) == pytest.approx(21.0 + amp, abs=0.02)


@pytest.mark.parametrize("spot", [(0.0, 0.0), (0.1e-3, 0.05e-3), (0.37e-3, -0.61e-3)])
@pytest.mark.parametrize("width_m", [2e-3, 3e-3, 4e-3, 6e-3, 10e-3])
def test_laplacian_of_a_gaussian_field(ideal, spot, width_m):
    # lap of A exp(-2 r^2 / W^2) at r = 0 is -8 A / W^2.
    amp = 30.0
    frame = ideal.expose(0.0, gaussian_field(amp, width_m, spot), spot)
    assert surface_laplacian(frame, spot, ideal) == pytest.approx(-8 * amp / width_m**2, rel=0.05)


def test_laplacian_of_an_anisotropic_quadratic_is_exact(ideal):
    # T = 30 + 2e5 x^2 - 5e4 y^2 + 3e4 x y: lap = 2 (2e5 - 5e4), independent of pixel anisotropy.
    surface = 30.0 + 2e5 * XX**2 - 5e4 * YY**2 + 3e4 * XX * YY
    spot = (1e-3, -2e-3)
    frame = ideal.expose(0.0, surface, spot)
    assert surface_laplacian(frame, spot, ideal) == pytest.approx(3e5, rel=1e-3)
    expect = 30.0 + 2e5 * 1e-6 - 5e4 * 4e-6 - 3e4 * 2e-6
    assert peak_temperature(frame, spot, ideal) == pytest.approx(expect, abs=1e-3)
    assert measure_eq3(frame, spot, ideal) == pytest.approx((expect, 3e5), rel=1e-3)


def test_measurement_noise_matches_the_fit_weights():
    # With NETD sigma, a linear estimator w.y has SD sigma |w|; the Monte Carlo agrees.
    cam = make_camera(CameraConfig.ideal(netd_k=0.03))
    surface = gaussian_field(30.0, 4e-3)
    spot = np.zeros(2)
    peaks, laps = [], []
    for i in range(1500):
        frame = cam.expose(i * 0.01, surface, spot)
        peaks.append(peak_temperature(frame, spot, cam))
        laps.append(surface_laplacian(frame, spot, cam))
    _, w_t, _ = cam.fit_weights(frame, spot, 0.9e-3, 4)
    _, _, w_l = cam.fit_weights(frame, spot, 1.2e-3, 4)
    assert np.std(peaks) == pytest.approx(0.03 * np.linalg.norm(w_t), rel=0.08)
    assert np.std(laps) == pytest.approx(0.03 * np.linalg.norm(w_l), rel=0.08)
    assert abs(np.mean(peaks) - 51.0) < 0.02


# --- radiometry --------------------------------------------------------------------------------------


@pytest.mark.parametrize("t_c", [-20.0, 21.0, 50.0, 150.0, 400.0])
def test_band_radiance_is_planck_integrated_over_the_band(t_c):
    assert band_radiance(t_c) == pytest.approx(planck_band(t_c), rel=1e-10)
    assert radiance_to_temperature(band_radiance(t_c)) == pytest.approx(t_c, abs=1e-4)


@pytest.mark.parametrize("blur_px", [0.0, 0.5])  # two code paths: composed table, or blur between
@pytest.mark.parametrize(
    "eps_true, refl_true_c, t_c",
    [(0.95, 21.0, 50.0), (0.90, 21.0, 50.0), (0.98, 21.0, 50.0), (0.95, 35.0, 45.0), (0.92, 10.0, 80.0)],
)
def test_emissivity_and_reflection_errors_follow_planck(eps_true, refl_true_c, t_c, blur_px):
    cam = make_camera(CameraConfig.ideal(blur_sigma_px=blur_px), emissivity_true=eps_true, reflected_true_c=refl_true_c)
    surface = np.full_like(XX, t_c)
    frame = cam.expose(0.0, surface, np.zeros(2))
    detector = eps_true * planck_band(t_c) + (1 - eps_true) * planck_band(refl_true_c)
    expect = planck_inverse((detector - 0.05 * planck_band(21.0)) / 0.95)
    np.testing.assert_allclose(frame.image_c, expect, atol=2e-4)
    if refl_true_c == 21.0 and eps_true != 0.95:
        # a surface hotter than its surroundings reads low when eps_true < eps_set, by > 0.5 K here
        assert np.sign(expect - t_c) == np.sign(eps_true - 0.95) and abs(expect - t_c) > 0.5


def test_matched_emissivity_reads_true_temperature(ideal):
    surface = gaussian_field(30.0, 4e-3)
    cam = make_camera(emissivity_true=0.95, reflected_true_c=21.0)
    np.testing.assert_array_equal(
        cam.expose(0.0, surface, (0.0, 0.0)).image_c, ideal.expose(1.0, surface, (0.0, 0.0)).image_c
    )


# --- noise, blur, quantisation, bias ----------------------------------------------------------------


def test_netd_and_quantisation_statistics():
    cam = make_camera(CameraConfig.ideal(netd_k=0.03, quantisation_k=0.01))
    surface = np.full_like(XX, 40.0)
    imgs = np.array([cam.expose(i * 0.01, surface, (0.0, 0.0)).image_c for i in range(100)])
    assert np.allclose(imgs * 100, np.round(imgs * 100), atol=1e-6)
    sd_expect = math.sqrt(0.03**2 + 0.01**2 / 12)
    assert np.std(imgs) == pytest.approx(sd_expect, rel=0.02)
    assert abs(np.mean(imgs) - 40.0) < 4 * sd_expect / math.sqrt(imgs.size)
    # white: neighbouring pixels and successive frames uncorrelated
    d = imgs - 40.0
    assert abs(np.mean(d[:, :, 1:] * d[:, :, :-1])) / np.var(d) < 0.02
    assert abs(np.mean(d[1:] * d[:-1])) / np.var(d) < 0.02


def test_quantisation_error_is_uniform_over_a_step():
    cam = make_camera(CameraConfig.ideal(quantisation_k=0.01, window="640x480", roi_size_px=480))
    surface = 20.0 + 3000.0 * XX + 1700.0 * YY  # a ramp: the fractional parts spread evenly
    frame = cam.expose(0.0, surface, (0.0, 0.0), full=True)
    ref = make_camera(CameraConfig.ideal(window="640x480")).expose(0.0, surface, (0.0, 0.0), full=True)
    err = (frame.image_c - ref.image_c)[frame.on_specimen]
    assert np.max(np.abs(err)) <= 0.005 + 1e-9
    assert np.std(err) == pytest.approx(0.01 / math.sqrt(12), rel=0.05)
    assert abs(np.mean(err)) < 0.05 * 0.01 / math.sqrt(12)


def test_blur_lowers_a_gaussian_peak_as_convolution_predicts():
    # A Gaussian field of SD s_i px (per axis) convolved with the PSF (sigma^2 + 1/12 px^2, the
    # pixel aperture included) keeps its volume: the peak drops by prod 1/sqrt(1 + s_b^2/s_i^2).
    # A 1 K field keeps radiance linear in T (to 1e-4); 20 um cells make interpolation exact enough.
    fine = graded_axis(core_cell_m=20e-6, core_half_m=3e-3)
    fx_, fy_ = np.meshgrid(fine, fine, indexing="ij")
    pos, rot = camera_pose()
    sigma = 0.8
    cams = [
        ThermalCamera(CameraConfig.ideal(blur_sigma_px=b), pos, rot, default_tissue_plane(), fine, fine, np.random.default_rng(0))
        for b in (0.0, sigma)
    ]
    xy = cams[0].plane_xy_m
    centre = tuple(xy[240, 320])  # a pixel centre
    amp, width = 1.0, 1.5e-3
    surface = 21.0 + amp * np.exp(-2 * ((fx_ - centre[0]) ** 2 + (fy_ - centre[1]) ** 2) / width**2)
    sharp, blurred = (c.expose(0.0, surface, centre) for c in cams)
    i, j = 240 - sharp.row0, 320 - sharp.col0
    fx = 0.5 * (xy[240, 321, 0] - xy[240, 319, 0])
    fy = 0.5 * (xy[239, 320, 1] - xy[241, 320, 1])
    s_b2 = sigma**2 + 1 / 12
    factor = 1 / math.sqrt((1 + s_b2 / (width / 2 / fx) ** 2) * (1 + s_b2 / (width / 2 / fy) ** 2))
    drop = sharp.image_c[i, j] - blurred.image_c[i, j]
    assert drop == pytest.approx(amp * (1 - factor), rel=0.01)


def test_blur_spreads_radiance_not_temperature():
    # The PSF conserves the radiance over the region (the field is flat at its edges) ...
    sharp_cam, cam = (make_camera(CameraConfig.ideal(blur_sigma_px=b, roi_size_px=48)) for b in (0.0, 0.8))
    centre = (0.0, 0.0)
    surface = gaussian_field(30.0, 1.5e-3, centre)
    sharp, blurred = sharp_cam.expose(0.0, surface, centre), cam.expose(0.0, surface, centre)
    assert band_radiance(blurred.image_c).sum() == pytest.approx(band_radiance(sharp.image_c).sum(), rel=1e-7)
    # ... and so, Planck being convex, not the temperature excess (by ~0.6 % for a 30 K spot)
    excess = (blurred.image_c - 21.0).sum() / (sharp.image_c - 21.0).sum() - 1.0
    assert excess > 0.003


def test_roi_equals_the_same_pixels_of_the_full_frame():
    cam = make_camera(CameraConfig(netd_k=0.0, quantisation_k=0.0, drop_probability=0.0), emissivity_true=0.97)
    surface = gaussian_field(30.0, 3e-3, (2e-3, 1e-3))
    roi = cam.expose(0.0, surface, (2e-3, 1e-3))
    full = cam.expose(0.0, surface, full=True)
    r, c = roi.row0 - full.row0, roi.col0 - full.col0
    n = roi.image_c.shape[0]
    np.testing.assert_allclose(roi.image_c, full.image_c[r : r + n, c : c + n], atol=1e-9)
    np.testing.assert_array_equal(roi.plane_xy_m, full.plane_xy_m[r : r + n, c : c + n])


def test_footprint_subsampling_keeps_a_linear_field():
    surface = 20.0 + 800.0 * XX - 500.0 * YY
    one = make_camera().expose(0.0, surface, (0.0, 0.0))
    three = make_camera(CameraConfig.ideal(footprint_subsamples=3)).expose(0.0, surface, (0.0, 0.0))
    np.testing.assert_allclose(three.image_c, one.image_c, atol=1e-4)


def test_calibration_bias():
    surface = np.full_like(XX, 40.0)
    fixed = make_camera(CameraConfig.ideal(calibration_bias_k=-1.25))
    np.testing.assert_allclose(fixed.expose(0.0, surface, (0.0, 0.0)).image_c, 38.75, atol=1e-9)
    drawn = make_camera(CameraConfig.ideal(calibration_bias_sd_k=1.0), seed=7)
    # drawn once, at construction, as the Generator's first N(0, sd) draw
    assert drawn.bias_k == np.random.default_rng(7).normal(0.0, 1.0)
    np.testing.assert_allclose(drawn.expose(0.0, surface, (0.0, 0.0)).image_c, 40.0 + drawn.bias_k, atol=1e-9)
    assert make_camera(CameraConfig()).bias_k == 0.0  # off by default


# --- timing: latency and drops --------------------------------------------------------------------


def test_latency_and_receive():
    cam = make_camera(CameraConfig.ideal(latency_s=0.015))
    surface = np.full_like(XX, 30.0)
    period = cam.frame_period_s
    frames = [cam.expose(k * period, surface, (0.0, 0.0)) for k in range(5)]
    for k, f in enumerate(frames):
        assert f.exposure_time_s == pytest.approx(k * period)
        assert f.arrival_time_s == pytest.approx(k * period + 0.015)
    assert cam.receive(0.0149) is None
    assert cam.receive(0.0151) is frames[0]
    assert cam.receive(0.0151) is None  # nothing new
    assert cam.receive(0.0451) is frames[3]  # 1 and 2 arrived too, only the newest is kept
    assert cam.receive(1.0) is frames[4]


def test_dropped_frames_occur_at_the_configured_rate():
    cam = make_camera(CameraConfig.ideal(drop_probability=0.1, roi_size_px=8))
    surface = np.full_like(XX, 30.0)
    n = 60000
    dropped = np.array([cam.expose(k * 0.01, surface, (0.0, 0.0)) is None for k in range(n)])
    # binomial: SD sqrt(n p (1 - p)) = 73 frames; 5 % of 6000 is 4 SD
    assert dropped.sum() == pytest.approx(0.1 * n, rel=0.05)
    assert dropped[1:][dropped[:-1]].mean() == pytest.approx(0.1, abs=0.02)  # independent


def test_same_seed_same_frames():
    cfg = CameraConfig(drop_probability=0.2)
    a, b = make_camera(cfg, seed=3), make_camera(cfg, seed=3)
    surface = gaussian_field(20.0, 4e-3)
    for k in range(20):
        fa, fb = a.expose(k * 0.01, surface, (0.0, 0.0)), b.expose(k * 0.01, surface, (0.0, 0.0))
        assert (fa is None) == (fb is None)
        if fa is not None:
            np.testing.assert_array_equal(fa.image_c, fb.image_c)


# --- errors -------------------------------------------------------------------------------------------


def test_spot_out_of_view_raises_camera_error():
    big = np.linspace(-0.3, 0.3, 121)
    pos, rot = camera_pose()
    cam = ThermalCamera(
        CameraConfig.ideal(window="640x120"), pos, rot, default_tissue_plane(), big, big, np.random.default_rng(0)
    )
    surface = np.full((121, 121), 30.0)
    with pytest.raises(CameraError, match="field of view"):
        cam.expose(0.0, surface, (0.2, 0.0))  # 155 mm field across: 200 mm is out
    with pytest.raises(CameraError, match="window"):
        cam.expose(0.0, surface, (0.0, 0.03))  # in view, but beyond the 120-row band (+-19 mm)
    on_small = make_camera()
    with pytest.raises(CameraError, match="specimen"):
        on_small.expose(0.0, np.full_like(XX, 30.0), (0.06, 0.0))  # in view, off the 80 mm block


def test_measurement_outside_the_frame_raises(ideal):
    frame = ideal.expose(0.0, gaussian_field(10.0, 4e-3), (0.0, 0.0))
    with pytest.raises(CameraError):
        peak_temperature(frame, (0.02, 0.0), ideal)  # 80 px away: outside the 32 px ROI
    with pytest.raises(ParameterError):
        peak_temperature(None, (0.0, 0.0), ideal)
    with pytest.raises(ParameterError):
        surface_laplacian(frame, (0.0, 0.0), ideal, radius_m=-1.0)


def test_rejected_calls_leave_the_camera_unchanged():
    cam = make_camera(CameraConfig())
    surface = np.full_like(XX, 30.0)
    cam.expose(1.0, surface, (0.0, 0.0))
    state = cam.rng.bit_generator.state
    bad_surface = surface.copy()
    bad_surface[(np.abs(XX) < 1e-3) & (np.abs(YY) < 1e-3)] = np.nan  # a patch the camera reads
    for args in [
        (2.0, surface[:-1], (0.0, 0.0)),  # wrong shape
        (2.0, bad_surface, (0.0, 0.0)),  # NaN where the camera looks
        (2.0, surface, (0.0, 0.0, 0.0)),  # spot not 2-D
        (2.0, surface, None),  # ROI without a spot
        (float("nan"), surface, (0.0, 0.0)),
    ]:
        with pytest.raises(ParameterError):
            cam.expose(*args)
    with pytest.raises(CameraError):
        cam.expose(2.0, surface, (0.06, 0.0))
    assert cam.rng.bit_generator.state == state


@pytest.mark.parametrize(
    "field, value",
    [
        ("window", "320x240"),
        ("netd_k", -0.01),
        ("emissivity_setting", 0.0),
        ("emissivity_setting", 1.2),
        ("blur_sigma_px", float("nan")),
        ("drop_probability", 1.0),
        ("roi_size_px", 4),
        ("roi_size_px", 32.0),
        ("footprint_subsamples", 9),
        ("latency_s", -0.001),
    ],
)
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ParameterError, match=field):
        CameraConfig(**{field: value})


def test_camera_rejects_bad_pose_and_grid():
    pos, rot = camera_pose()
    plane = default_tissue_plane()
    rng = np.random.default_rng(0)
    with pytest.raises(ParameterError, match="rotation"):
        ThermalCamera(CameraConfig(), pos, 2 * rot, plane, X, Y, rng)
    with pytest.raises(ParameterError, match="x_centres_m"):
        ThermalCamera(CameraConfig(), pos, rot, plane, X[::-1], Y, rng)
    with pytest.raises(ParameterError, match="position_m"):
        ThermalCamera(CameraConfig(), pos * np.array([1, 1, -1]), rot, plane, X, Y, rng)
    with pytest.raises(ParameterError, match="emissivity_true"):
        ThermalCamera(CameraConfig(), pos, rot, plane, X, Y, rng, emissivity_true=1.5)
    with pytest.raises(ParameterError, match="rng"):
        ThermalCamera(CameraConfig(), pos, rot, plane, X, Y, 42)


def test_surface_probe_equals_sample_surface_and_follows_the_point():
    from lasertwin.physics.camera import SurfaceProbe, sample_surface

    x = np.cumsum(np.linspace(1e-4, 3e-4, 41)); x -= x.mean()
    y = np.cumsum(np.linspace(2e-4, 1e-4, 37)); y -= y.mean()
    field = 21.0 + 30.0 * np.exp(-2 * (x[:, None] ** 2 + y[None, :] ** 2) / 2e-3**2)
    probe = SurfaceProbe(x, y)
    for p in ([0.0, 0.0], [1.3e-4, -2.2e-4], [1.3e-4, -2.2e-4], [-1e-3, 5e-4]):
        assert probe(field, p) == pytest.approx(sample_surface(x, y, field, np.array(p)), abs=1e-12)
    with pytest.raises(ParameterError, match="points_xy_m"):
        probe(field, [1.0, 0.0])
    with pytest.raises(ParameterError, match="surface_c"):
        probe(field[:-1], [0.0, 0.0])


def test_hottest_pixel_is_the_frames_maximum_and_refuses_a_dropped_frame():
    from lasertwin.physics.camera import Frame, hottest_pixel

    image = np.full((24, 24), 30.0)
    image[10, 12] = 31.5  # the spot
    image[2, 20] = 44.0  # one planted hot pixel, far from it
    frame = Frame(image, 0.0, 0.015, 0, 0, np.zeros((24, 24, 2)), np.ones((24, 24), dtype=bool))
    assert hottest_pixel(frame) == 44.0
    with pytest.raises(ParameterError):
        hottest_pixel(None)
