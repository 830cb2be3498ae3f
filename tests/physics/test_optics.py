import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate
from scipy.special import erf

from lasertwin.physics import optics
from lasertwin.exceptions import ParameterError, UnreachableError
from lasertwin.physics.layout import TissuePlane, default_tissue_plane
from lasertwin.physics.optics import DEFAULT_POWER_W, DEFAULT_WAIST_M, FAST_PATH_TOLERANCE, WATER_REFRACTIVE_INDEX, WAVELENGTH_M, BeamMissError, GaussianBeam, default_beam, footprint, fresnel_reflectance, gaussian_cell_average, normal_reflectance

P, W0, LAM = 0.88, 168e-6, 10.6e-6
ZR = math.pi * W0**2 / LAM
K = LAM / (math.pi * W0)
DOWN = np.diag([1.0, -1.0, -1.0])  # beam (z column) pointing down, world -z


def rot(axis, angle):
    """Rodrigues rotation about a unit axis (independent of the package)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def pose_towards(plane, spot_specimen_xy, tip_distance, rotation):
    """Tip position so that the beam axis (rotation z column) hits the given specimen point after
    ``tip_distance`` along the axis."""
    target = plane.to_world(np.array([spot_specimen_xy[0], spot_specimen_xy[1], 0.0]))
    return target - tip_distance * rotation[:, 2], rotation


def tilted(theta, axis=(0.0, 1.0, 0.0)):
    return rot(axis, theta) @ DOWN


def w_closed(d):
    return W0 * np.sqrt(1 + (d / ZR) ** 2)


def fine_power(fp, half_extent, n=1201):
    """Midpoint rule over a square around the ellipse centre (spectrally accurate for a Gaussian
    whose tails are negligible at the edges), independent of cell_average."""
    cx, cy = fp.ellipse_centre_m
    h = 2 * half_extent / n
    x = cx - half_extent + h * (np.arange(n) + 0.5)
    y = cy - half_extent + h * (np.arange(n) + 0.5)
    vals = fp.irradiance_w_per_m2(x[:, None], y[None, :])
    return vals.sum() * h * h, x, y, vals


# ------------------------------------------------------------------ beam closed forms
def test_defaults_are_the_documented_figures():
    beam = default_beam()
    assert (beam.power_w, beam.waist_m, beam.wavelength_m, beam.focal_distance_m) == (P, W0, LAM, 0.0)
    assert (DEFAULT_POWER_W, DEFAULT_WAIST_M, WAVELENGTH_M) == (P, W0, LAM)
    assert beam.delivery == "fibre"
    # parameters.md: Rayleigh range for w0 = 168 um is about 8.4 mm
    assert beam.rayleigh_range_m == pytest.approx(8.4e-3, rel=0.01)
    assert beam.focus_peak_intensity_w_per_m2 == pytest.approx(2 * P / (math.pi * W0**2), rel=1e-14)


def test_radius_matches_closed_form_and_is_symmetric():
    beam = default_beam()
    d = np.array([-0.3, -ZR, -1e-3, 0.0, 1e-3, ZR, 0.08, 0.35, 1.0])
    np.testing.assert_allclose(beam.radius_m(d), w_closed(d), rtol=1e-14)
    assert beam.radius_m(ZR) == pytest.approx(math.sqrt(2) * W0, rel=1e-14)
    assert beam.radius_m(-0.2) == beam.radius_m(0.2)
    # far field: w -> theta d with theta = lambda / (pi w0)
    assert beam.radius_m(10.0) == pytest.approx(beam.divergence_rad * 10.0, rel=1e-5)
    assert isinstance(beam.radius_m(0.1), float)


def test_peak_intensity_is_two_p_over_pi_w_squared():
    beam = GaussianBeam(power_w=2.0, waist_m=200e-6)
    for d in (0.0, 0.01, -0.05, 0.3):
        w = 200e-6 * math.sqrt(1 + (d / beam.rayleigh_range_m) ** 2)
        assert beam.peak_intensity_w_per_m2(d) == pytest.approx(2 * 2.0 / (math.pi * w**2), rel=1e-13)
    assert beam.peak_intensity_w_per_m2(beam.rayleigh_range_m) == pytest.approx(
        beam.focus_peak_intensity_w_per_m2 / 2, rel=1e-13
    )
    # the profile integrates to P over a normal plane: 2 pi int I(r) r dr
    d = 0.05
    w = beam.radius_m(d)
    total, _ = integrate.quad(lambda r: 2 * math.pi * r * beam.intensity_w_per_m2(r, d), 0, 8 * w, epsrel=1e-12)
    assert total == pytest.approx(2.0, rel=1e-10)


@pytest.mark.parametrize("focal", [0.0, 0.2])
def test_eq2_round_trip(focal):
    beam = GaussianBeam(focal_distance_m=focal)
    # intensity -> distance -> intensity: well conditioned everywhere
    for request in np.geomspace(10.0, 0.999 * beam.focus_peak_intensity_w_per_m2, 40):
        s = beam.distance_for_peak_intensity(request)
        assert not s.saturated
        assert beam.peak_intensity_w_per_m2(s.distance_m) == pytest.approx(request, rel=1e-12)
        assert s.peak_intensity_w_per_m2 == pytest.approx(request, rel=1e-12)
        assert s.tip_distance_m == pytest.approx(s.distance_m + focal, rel=1e-15, abs=1e-18)
    # distance -> intensity -> distance (d >= z_R/2: below it d^2 is lost in 1 + (d/z_R)^2)
    for d in np.geomspace(0.5 * ZR, 2.0, 40):
        back = beam.distance_for_peak_intensity(beam.peak_intensity_w_per_m2(d)).distance_m
        assert back == pytest.approx(d, rel=1e-12)


def test_eq2_equals_the_paper_formula_with_w_as_the_waist():
    beam = default_beam()
    for i_peak in (1e3, 1e4, 1e5, 1e6):
        paper = (math.pi * W0**2 / LAM) * math.sqrt(2 * P / (i_peak * math.pi * W0**2) - 1)
        assert beam.distance_for_peak_intensity(i_peak).distance_m == pytest.approx(paper, rel=1e-13)


def test_request_above_focus_saturates_with_flag():
    beam = GaussianBeam(focal_distance_m=0.1)
    i_max = beam.focus_peak_intensity_w_per_m2
    s = beam.distance_for_peak_intensity(3 * i_max)
    assert s.saturated and s.distance_m == 0.0 and s.tip_distance_m == 0.1
    assert s.peak_intensity_w_per_m2 == i_max and s.requested_w_per_m2 == 3 * i_max
    at = beam.distance_for_peak_intensity(i_max)
    assert not at.saturated and at.distance_m == 0.0


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf"), "lots", True, None])
def test_bad_intensity_request_names_the_parameter(bad):
    with pytest.raises(ParameterError, match="peak_intensity_w_per_m2"):
        default_beam().distance_for_peak_intensity(bad)


def test_unreachably_small_request_raises_instead_of_inf():
    with pytest.raises(ParameterError, match="peak_intensity_w_per_m2"):
        default_beam().distance_for_peak_intensity(1e-320)


@pytest.mark.parametrize(
    "field,value",
    [
        ("power_w", 0.0),
        ("power_w", -1.0),
        ("waist_m", float("nan")),
        ("waist_m", 5e-6),  # below one wavelength: not paraxial
        ("wavelength_m", 0.0),
        ("wavelength_m", float("inf")),
        ("focal_distance_m", -0.1),
    ],
)
def test_bad_beam_parameters_name_themselves(field, value):
    with pytest.raises(ParameterError, match=field):
        GaussianBeam(**{field: value})


def test_beam_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        default_beam().power_w = 2.0


@pytest.mark.parametrize("bad", [float("nan"), [0.1, float("inf")], "x"])
def test_bad_distances_name_the_parameter(bad):
    with pytest.raises(ParameterError, match="axial_distance_m"):
        default_beam().radius_m(bad)


def test_tip_distance_helpers():
    fibre = default_beam()
    assert fibre.tip_distance_for(0.25) == 0.25
    assert fibre.axial_distance_from_tip(0.25) == 0.25
    with pytest.raises(ParameterError, match="axial_distance_m"):
        fibre.tip_distance_for(-0.01)  # tissue behind the fibre tip
    free = GaussianBeam(focal_distance_m=0.35)
    assert free.delivery == "free"
    assert free.tip_distance_for(0.05) == pytest.approx(0.40, rel=1e-15)
    assert free.tip_distance_for(-0.05) == pytest.approx(0.30, rel=1e-15)  # before the waist
    assert free.axial_distance_from_tip(0.30) == pytest.approx(-0.05, rel=1e-14)
    assert free.peak_intensity_at_tip_distance(0.30) == pytest.approx(free.peak_intensity_w_per_m2(0.05), rel=1e-12)
    with pytest.raises(ParameterError, match="axial_distance_m"):
        free.tip_distance_for(-0.36)
    with pytest.raises(ParameterError, match="tip_distance_m"):
        free.axial_distance_from_tip(-0.1)


# ------------------------------------------------------------------ Fresnel
@pytest.mark.parametrize("index", [WATER_REFRACTIVE_INDEX, complex(1.5, 0.0), complex(2.4, 0.3)])
def test_normal_reflectance_closed_form(index):
    n, k = index.real, index.imag
    expected = ((n - 1) ** 2 + k**2) / ((n + 1) ** 2 + k**2)
    assert normal_reflectance(index) == pytest.approx(expected, rel=1e-14)
    assert fresnel_reflectance(0.0, index) == pytest.approx(expected, rel=1e-14)


def test_water_reflectance_is_under_one_percent():
    assert 0.007 < normal_reflectance() < 0.01


@pytest.mark.parametrize("deg", [20.0, 45.0, 70.0])
def test_fresnel_matches_snell_for_a_lossless_medium(deg):
    n, ti = 1.5, math.radians(deg)
    tt = math.asin(math.sin(ti) / n)
    rs = -math.sin(ti - tt) / math.sin(ti + tt)
    rp = math.tan(ti - tt) / math.tan(ti + tt)
    assert fresnel_reflectance(ti, 1.5) == pytest.approx(0.5 * (rs**2 + rp**2), rel=1e-12)


def test_fresnel_grazing_and_bad_inputs():
    assert fresnel_reflectance(math.pi / 2) == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ParameterError, match="incidence_angle_rad"):
        fresnel_reflectance(-0.1)
    with pytest.raises(ParameterError, match="refractive_index"):
        normal_reflectance(complex(1.2, -0.1))
    with pytest.raises(ParameterError, match="refractive_index"):
        normal_reflectance("water")


# ------------------------------------------------------------------ footprint geometry
def test_normal_footprint_matches_the_beam():
    plane = default_tissue_plane()
    beam = default_beam()
    pos, r = pose_towards(plane, (0.004, -0.002), 0.12, DOWN)
    fp = footprint(beam, pos, r, plane)
    np.testing.assert_allclose(fp.centre_m, [0.004, -0.002], atol=1e-15)
    assert fp.axial_distance_m == pytest.approx(0.12, rel=1e-14)
    assert fp.tip_distance_m == pytest.approx(0.12, rel=1e-14)
    assert fp.incidence_angle_rad == pytest.approx(0.0, abs=1e-12)
    assert fp.spot_radius_m == pytest.approx(w_closed(0.12), rel=1e-13)
    rn = normal_reflectance()
    assert fp.reflectance == pytest.approx(rn, rel=1e-12)
    assert fp.transmitted_power_w == pytest.approx(P * (1 - rn), rel=1e-14)
    assert fp.peak_irradiance_w_per_m2 == pytest.approx(2 * P * (1 - rn) / (math.pi * w_closed(0.12) ** 2), rel=1e-12)
    assert fp.uses_fast_path
    # pointwise: the Gaussian at the radial distance
    w = w_closed(0.12)
    val = fp.irradiance_w_per_m2(0.004 + 0.6 * w, -0.002 + 0.8 * w)
    assert float(val) == pytest.approx(fp.peak_irradiance_w_per_m2 * math.exp(-2.0), rel=1e-12)


def test_free_beam_before_and_after_the_waist():
    plane = default_tissue_plane()
    beam = GaussianBeam(focal_distance_m=0.2)
    for tip, d in ((0.25, 0.05), (0.15, -0.05)):
        fp = beam.footprint(*pose_towards(plane, (0.0, 0.0), tip, DOWN), plane)
        assert fp.axial_distance_m == pytest.approx(d, rel=1e-12)
        assert fp.spot_radius_m == pytest.approx(w_closed(0.05), rel=1e-12)


def test_footprint_depends_only_on_the_relative_pose():
    # move plane and tip by the same rigid motion: same footprint in specimen coordinates
    beam = default_beam()
    plane0 = default_tissue_plane()
    r0 = tilted(math.radians(20), axis=(1, 1, 0))
    pos0, _ = pose_towards(plane0, (0.003, 0.001), 0.1, r0)
    g = rot((0.3, -0.5, 0.8), 0.7)
    shift = np.array([0.1, -0.2, 0.05])
    plane1 = TissuePlane(g @ plane0.origin_m + shift, g @ plane0.rotation)
    a = beam.footprint(pos0, r0, plane0)
    b = beam.footprint(g @ pos0 + shift, g @ r0, plane1)
    np.testing.assert_allclose(b.centre_m, a.centre_m, atol=1e-13)
    assert b.axial_distance_m == pytest.approx(a.axial_distance_m, rel=1e-12)
    assert b.incidence_angle_rad == pytest.approx(a.incidence_angle_rad, rel=1e-10)
    edges = np.linspace(-0.01, 0.01, 31)
    np.testing.assert_allclose(
        b.cell_average_w_per_m2(edges, edges), a.cell_average_w_per_m2(edges, edges),
        rtol=0, atol=1e-9 * a.peak_irradiance_w_per_m2,
    )


def test_rotation_about_the_beam_axis_changes_nothing():
    beam = default_beam()
    plane = default_tissue_plane()
    r = tilted(math.radians(25), axis=(1, 2, 0))
    pos, _ = pose_towards(plane, (0.0, 0.0), 0.09, r)
    spun = r @ rot((0, 0, 1), 1.1)  # same z column
    a, b = beam.footprint(pos, r, plane), beam.footprint(pos, spun, plane)
    x = np.linspace(-0.005, 0.005, 11)
    np.testing.assert_allclose(
        b.irradiance_w_per_m2(x[:, None], x[None, :]), a.irradiance_w_per_m2(x[:, None], x[None, :]), rtol=1e-12
    )


def test_tilted_centre_is_where_the_axis_meets_the_plane():
    beam = default_beam()
    plane = default_tissue_plane()
    theta = math.radians(30)
    r = tilted(theta, axis=(0, 1, 0))
    np.testing.assert_allclose(r[:, 2], [-math.sin(theta), 0.0, -math.cos(theta)], atol=1e-15)
    tip = plane.origin_m + np.array([0.0, 0.0, 0.1])
    fp = beam.footprint(tip, r, plane)
    # independent geometry: the axis drops 0.1 m at angle theta from the vertical, towards -x
    assert fp.tip_distance_m == pytest.approx(0.1 / math.cos(theta), rel=1e-13)
    np.testing.assert_allclose(fp.centre_m, [-0.1 * math.tan(theta), 0.0], atol=1e-14)
    assert fp.incidence_angle_rad == pytest.approx(theta, rel=1e-13)
    np.testing.assert_allclose(fp.major_axis_direction, [-1.0, 0.0], atol=1e-14)
    assert fp.reflectance == pytest.approx(fresnel_reflectance(theta), rel=1e-12)
    assert fp.peak_irradiance_w_per_m2 == pytest.approx(
        beam.peak_intensity_w_per_m2(fp.axial_distance_m) * math.cos(theta) * (1 - fp.reflectance), rel=1e-12
    )


@pytest.mark.parametrize("deg", [30.0, 60.0])
def test_tilted_spot_is_the_exact_conic_section(deg):
    beam = default_beam()
    plane = default_tissue_plane()
    theta = math.radians(deg)
    r = tilted(theta, axis=(1, 1, 0))  # ellipse not aligned with the grid
    pos, _ = pose_towards(plane, (0.002, 0.001), 0.15, r)
    fp = beam.footprint(pos, r, plane)
    a, b = fp.ellipse_semi_axes_m
    ratio = 1 / math.sqrt(math.cos(theta) ** 2 - K**2 * math.sin(theta) ** 2)
    assert a / b == pytest.approx(ratio, rel=1e-12)
    # first order: 1/cos(theta); the divergence correction is (k tan theta)^2 / 2 relative
    assert a / b == pytest.approx(1 / math.cos(theta), rel=(K * math.tan(theta)) ** 2)
    assert a / b != pytest.approx(1 / math.cos(theta), rel=0.1 * (K * math.tan(theta)) ** 2)
    # the four vertices lie on the beam's 1/e^2 hyperboloid r = w(d), by world geometry
    e1 = fp.major_axis_direction
    e2 = np.array([-e1[1], e1[0]])
    u = r[:, 2]
    for offset in (a * e1, -a * e1, b * e2, -b * e2):
        q = plane.to_world(np.r_[fp.ellipse_centre_m + offset, 0.0])
        s = float((q - pos) @ u)
        radial = np.linalg.norm(q - pos - s * u)
        assert radial == pytest.approx(w_closed(s), rel=1e-9)
        # and the irradiance there is e^-2 of the local on-axis value, times cos(theta)(1-R)
        local = beam.peak_intensity_w_per_m2(s) * math.cos(theta) * (1 - fp.reflectance)
        assert float(fp.irradiance_w_per_m2(*(fp.ellipse_centre_m + offset))) == pytest.approx(
            local * math.exp(-2), rel=1e-9
        )


def test_tilted_spot_second_moments_ratio_is_one_over_cos():
    beam = default_beam()
    plane = default_tissue_plane()
    theta = math.radians(30)
    r = tilted(theta, axis=(0, 1, 0))
    fp = beam.footprint(*pose_towards(plane, (0.0, 0.0), 0.1, r), plane)
    total, x, y, vals = fine_power(fp, 6 * fp.ellipse_semi_axes_m[0], n=801)
    mx = (vals * x[:, None]).sum() / vals.sum()
    my = (vals * y[None, :]).sum() / vals.sum()
    sx = math.sqrt((vals * (x[:, None] - mx) ** 2).sum() / vals.sum())
    sy = math.sqrt((vals * (y[None, :] - my) ** 2).sum() / vals.sum())
    assert sx / sy == pytest.approx(1 / math.cos(theta), rel=1e-3)
    assert sy == pytest.approx(fp.spot_radius_m / 2, rel=1e-3)  # a Gaussian's SD is w/2


# ------------------------------------------------------------------ power conservation
@pytest.mark.parametrize("deg,d", [(0.0, 0.08), (0.0, 0.3), (30.0, 0.08), (30.0, 0.3), (60.0, 0.15)])
def test_power_on_the_plane_is_the_transmitted_power(deg, d):
    beam = default_beam()
    plane = default_tissue_plane()
    theta = math.radians(deg)
    r = tilted(theta, axis=(1, 0.4, 0))
    fp = beam.footprint(*pose_towards(plane, (0.001, -0.003), d, r), plane)
    total, *_ = fine_power(fp, 6 * fp.ellipse_semi_axes_m[0])
    pt = fp.transmitted_power_w
    assert total == pytest.approx(pt, rel=1e-3)
    # Second order in the paraxial model: the integral exceeds P_t by (k tan theta)^2 / 4
    # (expand exp(-2x^2/(1+e^2x^2))/sqrt(1+e^2x^2), e = k tan theta, to e^2).
    excess = (K * math.tan(theta)) ** 2 / 4
    assert total / pt - 1 == pytest.approx(excess, rel=0.02, abs=1e-9)
    # cell averages on a coarse grid (spot a few cells wide) hold the same power
    edges_x = np.linspace(fp.centre_m[0] - 0.04, fp.centre_m[0] + 0.04, 81)
    edges_y = np.linspace(fp.centre_m[1] - 0.04, fp.centre_m[1] + 0.04, 73)
    cells = fp.cell_average_w_per_m2(edges_x, edges_y)
    assert cells.shape == (80, 72)
    area = np.diff(edges_x)[:, None] * np.diff(edges_y)[None, :]
    assert (cells * area).sum() == pytest.approx(total, rel=1e-7)


def test_cell_average_at_focus_on_coarse_cells_keeps_power():
    # spot 0.17 mm on 1 mm cells, tilted: the quadrature must subdivide
    beam = default_beam()
    plane = default_tissue_plane()
    r = tilted(math.radians(30), axis=(1, 1, 0))
    fp = beam.footprint(*pose_towards(plane, (0.0003, -0.0002), 1e-3, r), plane)
    assert fp.spot_radius_m < 0.2e-3 and not fp.uses_fast_path
    edges = np.linspace(-0.04, 0.04, 81)
    cells = fp.cell_average_w_per_m2(edges, edges)
    total, *_ = fine_power(fp, 6 * fp.ellipse_semi_axes_m[0])
    assert (cells * 1e-6).sum() == pytest.approx(total, rel=1e-7)
    assert (cells * 1e-6).sum() == pytest.approx(fp.transmitted_power_w, rel=1e-3)


def test_tilted_cell_averages_match_adaptive_quadrature():
    beam = default_beam()
    plane = default_tissue_plane()
    r = tilted(math.radians(40), axis=(1, 2, 0))
    fp = beam.footprint(*pose_towards(plane, (0.0, 0.0), 0.05, r), plane)
    edges = np.linspace(-0.004, 0.004, 9)  # 1 mm cells, spot w ~ 1 mm
    cells = fp.cell_average_w_per_m2(edges, edges)
    f = lambda y, x: float(fp.irradiance_w_per_m2(x, y))  # noqa: E731
    for i, j in ((4, 4), (3, 5), (5, 2), (0, 7)):
        ref, _ = integrate.dblquad(f, edges[i], edges[i + 1], edges[j], edges[j + 1], epsabs=1e-10, epsrel=1e-12)
        assert cells[i, j] * 1e-6 == pytest.approx(ref, abs=1e-9 * fp.peak_irradiance_w_per_m2 * 1e-6)


@pytest.mark.parametrize("d,cell", [(0.0, 1e-3), (0.02, 1e-3), (0.3, 1e-3), (0.3, 0.1e-3)])
def test_quadrature_path_reproduces_the_exact_erf_form(d, cell):
    # force the tilted-path quadrature on a normal pose, where the erf form is exact
    beam = default_beam()
    plane = default_tissue_plane()
    fp = beam.footprint(*pose_towards(plane, (0.00037, -0.00021), d, DOWN), plane)
    half = min(0.04, 60 * cell)
    edges = np.arange(-half, half + cell / 2, cell)
    hx = np.diff(edges)
    exact = fp.cell_average_w_per_m2(edges, edges)
    quad = fp._tilted_cell_average(edges, edges, hx, hx)
    np.testing.assert_allclose(quad, exact, rtol=0, atol=2e-9 * fp.peak_irradiance_w_per_m2)


def test_gaussian_cell_average_is_exact():
    edges = np.array([-3.0, -1.0, -0.2, 0.5, 2.0, 4.0]) * 1e-3
    ye = np.array([-2.0, 0.0, 1.5]) * 1e-3
    c, w, p = (0.3e-3, -0.4e-3), 0.9e-3, 1.7
    got = gaussian_cell_average(edges, ye, c, w, p)
    s = math.sqrt(2) / w
    for i in range(5):
        for j in range(2):
            frac = 0.25 * (erf(s * (edges[i + 1] - c[0])) - erf(s * (edges[i] - c[0]))) * (
                erf(s * (ye[j + 1] - c[1])) - erf(s * (ye[j] - c[1]))
            )
            area = (edges[i + 1] - edges[i]) * (ye[j + 1] - ye[j])
            assert got[i, j] == pytest.approx(p * frac / area, rel=1e-13)


def test_fast_path_bound_holds_for_small_tilts():
    beam = default_beam()
    plane = default_tissue_plane()
    edges = np.linspace(-0.02, 0.02, 81)
    for tilt in (1e-4, 5e-4):
        r = tilted(tilt, axis=(1, 1, 0))
        fp = beam.footprint(*pose_towards(plane, (0.0, 0.0), 0.08, r), plane)
        assert fp.uses_fast_path
        hx = np.diff(edges)
        exact = fp._tilted_cell_average(edges, edges, hx, hx)
        fast = fp.cell_average_w_per_m2(edges, edges)
        err = np.abs(fast - exact).max() / fp.peak_irradiance_w_per_m2
        assert err <= FAST_PATH_TOLERANCE
        assert err <= fp.fast_path_error_bound + 1e-9
    big = beam.footprint(*pose_towards(plane, (0.0, 0.0), 0.08, tilted(0.01)), plane)
    assert not big.uses_fast_path
    normal = beam.footprint(*pose_towards(plane, (0.0, 0.0), 0.08, DOWN), plane)
    assert normal.fast_path_error_bound == 0.0


def test_reflection_modes():
    beam = default_beam()
    plane = default_tissue_plane()
    theta = math.radians(45)
    pose = pose_towards(plane, (0.0, 0.0), 0.1, tilted(theta))
    assert beam.footprint(*pose, plane, reflection="none").transmitted_power_w == P
    assert beam.footprint(*pose, plane, reflection="normal").reflectance == pytest.approx(normal_reflectance(), rel=1e-14)
    assert beam.footprint(*pose, plane).reflectance == pytest.approx(fresnel_reflectance(theta), rel=1e-12)
    glass = beam.footprint(*pose, plane, refractive_index=1.5)
    assert glass.reflectance == pytest.approx(fresnel_reflectance(theta, 1.5), rel=1e-12)
    with pytest.raises(ParameterError, match="reflection"):
        beam.footprint(*pose, plane, reflection="mirror")


def test_footprint_is_immutable():
    fp = default_beam().footprint(*pose_towards(default_tissue_plane(), (0, 0), 0.1, DOWN))
    with pytest.raises(AttributeError):
        fp.spot_radius_m = 1.0
    with pytest.raises(ValueError):
        fp.centre_m[0] = 1.0


# ------------------------------------------------------------------ bad poses and inputs
def test_beam_pointing_away_is_rejected():
    plane = default_tissue_plane()
    up = np.diag([1.0, 1.0, 1.0])
    pos = plane.origin_m + [0, 0, 0.1]
    with pytest.raises(BeamMissError, match="tip_rotation.*points away") as info:
        default_beam().footprint(pos, up, plane)
    assert isinstance(info.value, ParameterError) and isinstance(info.value, UnreachableError)


def test_beam_parallel_to_the_plane_is_rejected():
    plane = default_tissue_plane()
    sideways = rot((0, 1, 0), math.pi / 2) @ DOWN
    with pytest.raises(BeamMissError, match="tip_rotation.*parallel"):
        default_beam().footprint(plane.origin_m + [0, 0, 0.1], sideways, plane)


def test_too_oblique_and_tip_inside_tissue_are_rejected():
    plane = default_tissue_plane()
    with pytest.raises(BeamMissError, match="tip_rotation.*incidence angle"):
        default_beam().footprint(plane.origin_m + [0, 0, 0.1], tilted(math.radians(85)), plane)
    with pytest.raises(BeamMissError, match="tip_position_m.*inside the tissue"):
        default_beam().footprint(plane.origin_m - [0, 0, 0.001], DOWN, plane)


@pytest.mark.parametrize(
    "pos,r,name",
    [
        ([0.5, 0.0], DOWN, "tip_position_m"),
        ([0.5, float("nan"), 0.2], DOWN, "tip_position_m"),
        ([0.5, 0.0, 0.2], 2 * DOWN, "tip_rotation"),
        ([0.5, 0.0, 0.2], np.diag([1.0, 1.0, -1.0]), "tip_rotation"),  # reflection, det -1
        ([0.5, 0.0, 0.2], np.eye(2), "tip_rotation"),
    ],
)
def test_malformed_pose_names_the_parameter(pos, r, name):
    with pytest.raises(ParameterError, match=name):
        default_beam().footprint(pos, r)


def test_bad_plane_beam_and_edges():
    with pytest.raises(ParameterError, match="plane"):
        default_beam().footprint([0.5, 0, 0.2], DOWN, plane="table")
    with pytest.raises(ParameterError, match="beam"):
        footprint("laser", [0.5, 0, 0.2], DOWN)
    fp = default_beam().footprint([0.5, 0, 0.2], DOWN)
    good = np.linspace(-0.01, 0.01, 5)
    for bad in ([0.0], [0.0, 0.0, 1.0], [0.0, float("nan"), 1.0], [0.0, 1.0, float("inf")], np.zeros((2, 2))):
        with pytest.raises(ParameterError, match="x_edges_m"):
            fp.cell_average_w_per_m2(bad, good)
        with pytest.raises(ParameterError, match="y_edges_m"):
            fp.cell_average_w_per_m2(good, bad)
    with pytest.raises(ParameterError, match="x_m"):
        fp.irradiance_w_per_m2(float("nan"), 0.0)
    with pytest.raises(ParameterError, match="y_m"):
        fp.irradiance_w_per_m2(np.zeros(3), np.zeros(4))


def test_benchmark_reports_figures():
    from lasertwin.apps.perf.optics import run_benchmark

    figures = run_benchmark(quick=True)
    for key in ("us_normal_d8cm", "us_tilt_30deg_d30cm", "us_tilt_1e-4rad_d30cm"):
        assert figures[key] > 0
    assert figures["fast_path_tilt_1e-4rad_d30cm"] and not figures["fast_path_tilt_30deg_d30cm"]


def test_footprint_fast_path_is_the_validated_path_and_still_rejects_bad_poses():
    # float64 arrays skip only the validating copy: the same numbers as lists, the same errors
    beam = default_beam()
    plane = default_tissue_plane()
    r = tilted(math.radians(12), axis=(1, 2, 0))
    pos, _ = pose_towards(plane, (0.002, -0.001), 0.1, r)
    pos, r = np.array(pos, dtype=float), np.array(r, dtype=float)
    a = optics.footprint(beam, pos.tolist(), r.tolist(), plane)  # validated, copied
    b = optics.footprint(beam, pos, r, plane)  # the loop's fast path
    for name in ("tip_distance_m", "axial_distance_m", "spot_radius_m", "incidence_angle_rad",
                 "peak_irradiance_w_per_m2", "transmitted_power_w"):
        assert getattr(b, name) == getattr(a, name)
    assert np.array_equal(b.centre_m, a.centre_m)
    edges = np.linspace(-0.01, 0.01, 21)
    assert np.array_equal(b.cell_average_on(optics.CellEdges(edges, edges)), a.cell_average_w_per_m2(edges, edges))
    bad_pos = pos.copy()
    bad_pos[1] = np.nan
    with pytest.raises(ParameterError, match="tip_position_m"):
        optics.footprint(beam, bad_pos, r, plane)
    with pytest.raises(ParameterError, match="tip_rotation"):
        optics.footprint(beam, pos, 2.0 * r, plane)
    with pytest.raises(ParameterError, match="tip_position_m"):
        optics.footprint(beam, pos[:2].copy(), r, plane)
    with pytest.raises(ParameterError, match="edges"):
        b.cell_average_on((edges, edges))
    with pytest.raises(ParameterError, match="x_edges_m"):
        optics.CellEdges(edges[::-1], edges)


def test_the_focus_map_inverts_eq2_and_saturates_at_the_reach():
    from lasertwin.physics.optics.focus import FocusMap, distance_for_intensity

    beam = GaussianBeam()
    fm = FocusMap(beam, (0.01, 0.5))
    for d in (0.02, 0.1, 0.3, 0.49):
        got, side = fm.distance_m(beam.peak_intensity_w_per_m2(d))
        assert side == 0 and got == pytest.approx(d, rel=1e-9)  # I(d) -> d
    hi, lo = fm.limits.high_w_per_m2, fm.limits.low_w_per_m2
    assert fm.distance_m(2.0 * hi) == (0.01, 1)  # more light than the closest d_f gives
    assert fm.distance_m(0.5 * lo) == (0.5, -1)  # less than the farthest gives
    assert fm.distance_m(math.nan) == (0.5, -1)  # a NaN request: the safe end
    # the law on its own: I_0 / (1 + (d / z_R)^2) inverted, clipped into the reach
    i0, zr = beam.focus_peak_intensity_w_per_m2, beam.rayleigh_range_m
    d, side = distance_for_intensity(i0 / 5.0, i0, zr, 0.0, 10.0, 0.0, i0)
    assert side == 0 and d == pytest.approx(2.0 * zr, rel=1e-12)
    assert distance_for_intensity(i0 / 5.0, i0, zr, 0.0, zr, 0.0, i0) == (zr, 0)


# -- beam quality M^2 (the embedded-Gaussian convention) --

from lasertwin.physics.optics.focus import FocusMap  # noqa: E402


def test_m_squared_one_is_the_tem00_beam_exactly():
    beam = GaussianBeam(m_squared=1.0)
    assert beam == GaussianBeam()
    assert beam.rayleigh_range_m == math.pi * DEFAULT_WAIST_M**2 / WAVELENGTH_M
    assert beam.divergence_rad == WAVELENGTH_M / (math.pi * DEFAULT_WAIST_M)


@pytest.mark.parametrize("m2", [1.0, 1.3, 2.0])
def test_the_far_field_divergence_is_m2_lambda_over_pi_w0(m2):
    beam = GaussianBeam(m_squared=m2)
    theta = m2 * WAVELENGTH_M / (math.pi * DEFAULT_WAIST_M)  # ISO 11146's embedded-Gaussian divergence
    d = 1e4 * beam.rayleigh_range_m
    assert float(beam.radius_m(d)) / d == pytest.approx(theta, rel=1e-7)
    assert beam.divergence_rad == pytest.approx(theta, rel=1e-15)
    # w(z_R) = sqrt(2) w0 at z_R = pi w0^2 / (M^2 lambda): the waist is kept, the beam spreads faster
    z_r = math.pi * DEFAULT_WAIST_M**2 / (m2 * WAVELENGTH_M)
    assert float(beam.radius_m(z_r)) == pytest.approx(math.sqrt(2.0) * DEFAULT_WAIST_M, rel=1e-12)


def test_eq2_round_trips_with_m_squared():
    beam = GaussianBeam(m_squared=1.6)
    for d in (0.01, 0.05, 0.2, 0.4):
        i = float(beam.peak_intensity_w_per_m2(d))
        assert beam.distance_for_peak_intensity(i).distance_m == pytest.approx(d, rel=1e-10)
    focus = FocusMap(beam, (0.01, 0.548))
    d, side = focus.distance_m(float(beam.peak_intensity_w_per_m2(0.25)))
    assert side == 0 and d == pytest.approx(0.25, rel=1e-10)
    # the same request needs a shorter distance than with a TEM00 beam (a worse beam spreads faster)
    i = float(GaussianBeam().peak_intensity_w_per_m2(0.25))
    assert focus.distance_m(i)[0] == pytest.approx(0.25 / 1.6, rel=1e-3)


def test_the_footprint_and_the_fast_spot_follow_m_squared():
    from lasertwin.bench.config import BenchConfig
    from lasertwin.bench.fidelity import make_bench
    from lasertwin.bench.signals import Command

    beam = GaussianBeam(m_squared=1.8)
    plane = default_tissue_plane()
    tip = plane.origin_m + np.array([0.0, 0.0, 0.2])
    fp = footprint(beam, tip, np.diag([1.0, -1.0, -1.0]), plane)  # pointing straight down
    assert fp.spot_radius_m == pytest.approx(float(beam.radius_m(0.2)), rel=1e-9)
    fast = make_bench(BenchConfig(fidelity="fast", beam=beam))
    fast.reset(Command(d_f_m=0.2))
    d, w = fast.tick_state()["spot"]
    assert w == pytest.approx(float(beam.radius_m(d)), rel=1e-12)
    assert d == pytest.approx(0.2, abs=1e-4)


def test_m_squared_is_checked():
    with pytest.raises(ParameterError, match="m_squared"):
        GaussianBeam(m_squared=0.9)
def test_focus_map_of_a_free_beam_measures_d_f_from_the_focus():
    """A handpiece (waist f in front of the lens): Eq. 2 gives the distance from the focus, on
    the branch beyond it, and the robot is sent to the tip distance d_f + f; a fibre's map is
    the law itself, unchanged."""
    from lasertwin.physics.optics.focus import FocusMap, distance_for_intensity

    f, reach = 0.1, (0.01, 0.768)
    beam = GaussianBeam(power_w=1.0, waist_m=0.2e-3, focal_distance_m=f)
    fm = FocusMap(beam, reach)
    assert fm.waist_range_m == (0.0, reach[1] - f)
    assert fm.limits.high_w_per_m2 == beam.focus_peak_intensity_w_per_m2  # the focus is reachable
    for request in (2e4, 1e5, 1e6):
        tip, side = fm.distance_m(request)
        assert side == 0 and tip > f
        assert beam.peak_intensity_w_per_m2(tip - f) == pytest.approx(request, rel=1e-12)
    assert fm.distance_m(10 * beam.focus_peak_intensity_w_per_m2) == (f, 1)  # too much: at the focus
    assert fm.distance_m(1.0) == (reach[1], -1)  # too little: the farthest tip
    with pytest.raises(ParameterError, match="focal_distance_m"):
        FocusMap(GaussianBeam(focal_distance_m=0.9), reach)
    fibre = FocusMap(GaussianBeam(), reach)
    lim = fibre.limits
    for request in (5e3, 3e4, 2e5):
        assert fibre.distance_m(request) == distance_for_intensity(
            request, GaussianBeam().focus_peak_intensity_w_per_m2, GaussianBeam().rayleigh_range_m, *reach,
            lim.low_w_per_m2, lim.high_w_per_m2)


# ------------------------------------------------------------------ separable cell averages
def _normal_footprint(d_m: float = 0.1):
    from lasertwin.physics.layout import SPECIMEN_CENTRE_M

    return default_beam().footprint(np.array(SPECIMEN_CENTRE_M) + [0.0, 0.0, d_m], np.diag([1.0, -1.0, -1.0]))


def test_separable_cell_average_is_the_map_the_solver_got_before_bit_for_bit():
    from lasertwin.physics.bioheat import Grid
    from lasertwin.physics.optics import CellEdges, SeparableIrradiance

    g = Grid.default()
    edges = CellEdges(g.x_edges_m, g.y_edges_m)
    fp = _normal_footprint()
    assert fp.uses_fast_path
    sep = fp.cell_average_on(edges, separable=True)
    assert type(sep) is SeparableIrradiance and sep.shape == g.shape[:2]
    dense = fp.cell_average_on(edges)
    assert np.array_equal(sep.to_map(), dense)
    # scaling and the trapezoid's sum act on the terms; a plain map added gives a plain map
    other = _normal_footprint(0.2).cell_average_on(edges, separable=True)
    mean = 0.5 * (sep + other * 0.25)
    assert mean.x_factors.shape[0] == 2
    np.testing.assert_allclose(mean.to_map(), 0.5 * (dense + 0.25 * other.to_map()), rtol=1e-15, atol=0.0)
    mixed = dense + other
    assert type(mixed) is np.ndarray
    np.testing.assert_allclose(mixed, dense + other.to_map(), rtol=1e-15, atol=0.0)


def test_a_tilted_footprint_still_gives_a_map_when_asked_for_a_separable_one():
    from lasertwin.physics.bioheat import Grid
    from lasertwin.physics.layout import SPECIMEN_CENTRE_M
    from lasertwin.physics.optics import CellEdges

    g = Grid.default()
    t = 0.3
    rot = np.array([[1.0, 0.0, 0.0], [0.0, -math.cos(t), math.sin(t)], [0.0, -math.sin(t), -math.cos(t)]])
    fp = default_beam().footprint(np.array(SPECIMEN_CENTRE_M) + [0.0, -0.1 * math.tan(t), 0.1], rot)
    assert not fp.uses_fast_path
    q = fp.cell_average_on(CellEdges(g.x_edges_m, g.y_edges_m), separable=True)
    assert type(q) is np.ndarray and q.shape == g.shape[:2]


def test_separable_irradiance_refuses_bad_factors():
    from lasertwin.physics.optics import SeparableIrradiance

    good = np.ones((1, 4))
    for x, y in ((np.ones(4), np.ones(3)), (np.ones((2, 4)), np.ones((1, 3))), (-good, np.ones((1, 3))),
                 (good, np.full((1, 3), np.nan)), (good, np.full((1, 3), np.inf))):
        with pytest.raises(ParameterError):
            SeparableIrradiance(x, y)
    sep = SeparableIrradiance(good, np.ones((1, 3)))
    with pytest.raises(ParameterError):
        sep * -1.0
    with pytest.raises(ParameterError):
        sep + SeparableIrradiance(np.ones((1, 5)), np.ones((1, 3)))


def test_pose_footprints_are_the_footprint_of_the_numpy_pose_transform():
    # the loop's per-trial object works in floats; the reference transforms the pose with numpy
    from lasertwin.physics.optics import PoseFootprints
    from lasertwin.physics.optics.footprint import Footprint

    plane = TissuePlane(np.array([0.5, 0.01, 0.02]), rot((0.2, -0.4, 1.0), 0.3))
    beam = GaussianBeam(focal_distance_m=0.004)
    make = PoseFootprints(beam, plane)
    rng = np.random.default_rng(11)
    for theta in (0.0, 1e-4, 0.02, 0.6):
        r = plane.rotation @ rot(rng.normal(size=3), theta) @ DOWN
        pos, r = pose_towards(plane, rng.normal(0.0, 3e-3, 2), 0.05, r)
        p = plane.rotation.T @ (pos - plane.origin_m)
        u = plane.rotation.T @ r[:, 2]
        ref = Footprint.from_specimen_pose(beam, p, u / math.sqrt(float(u @ u)), "fresnel", WATER_REFRACTIVE_INDEX)
        got = make(pos, r)
        for name in ("tip_distance_m", "axial_distance_m", "spot_radius_m", "incidence_angle_rad",
                     "peak_irradiance_w_per_m2", "transmitted_power_w", "reflectance"):
            assert getattr(got, name) == pytest.approx(getattr(ref, name), rel=1e-14, abs=1e-18), name
        for name in ("centre_m", "ellipse_centre_m", "major_axis_direction"):
            np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=0.0, atol=1e-15)
            assert not getattr(got, name).flags.writeable
        assert got.uses_fast_path == ref.uses_fast_path == (theta < 1e-3)
        assert got.centre_m == pytest.approx(plane.to_specimen(pos + 0.05 * r[:, 2])[:2], abs=1e-12)
    # the pose is still checked on every call; the plane and the reflection model once
    pos, r = pose_towards(plane, (0.0, 0.0), 0.05, plane.rotation @ DOWN)
    with pytest.raises(ParameterError, match="tip_rotation"):
        make(pos, r @ np.diag([1.0, 1.0, -1.0]))  # det -1
    with pytest.raises(ParameterError, match="tip_rotation"):
        make(pos, r * (1.0 + 1e-5))
    with pytest.raises(ParameterError, match="tip_position_m"):
        make(np.array([pos[0], np.inf, pos[2]]), r)
    with pytest.raises(BeamMissError):
        make(plane.origin_m - 0.001 * plane.normal, r)
    with pytest.raises(ParameterError, match="plane"):
        PoseFootprints(beam, "plane")
    with pytest.raises(ParameterError, match="reflection"):
        PoseFootprints(beam, plane, reflection="mirror")


def test_separable_factors_are_the_numpy_expression_element_by_element():
    from lasertwin.physics.optics.cells import separable_factors

    def numpy_form(xe, ye, hx, hy, c, w, p):
        s = math.sqrt(2.0) / w
        fx, fy = erf(s * (xe - c[0])), erf(s * (ye - c[1]))
        return (fx[..., 1:] - fx[..., :-1]) * (0.5 * p) / hx, (fy[..., 1:] - fy[..., :-1]) * 0.5 / hy

    rng = np.random.default_rng(5)
    xe = np.cumsum(rng.uniform(1e-4, 1e-3, 41)) - 0.01
    ye = np.cumsum(rng.uniform(1e-4, 1e-3, 33)) - 0.008
    hx, hy = np.diff(xe), np.diff(ye)
    for _ in range(20):  # one spot: the same IEEE operations in the same order, so the same bits
        c, w, p = rng.normal(0.0, 2e-3, 2), float(rng.uniform(2e-4, 5e-3)), float(rng.uniform(0.1, 2.0))
        got, want = separable_factors(xe, ye, hx, hy, c, w, p), numpy_form(xe, ye, hx, hy, c, w, p)
        assert got[0].shape == (40,) and got[1].shape == (32,)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
    centres, radii, powers = rng.normal(0.0, 2e-3, (6, 2)), rng.uniform(2e-4, 5e-3, 6), rng.uniform(0.1, 2.0, 6)
    cols = (centres[:, :1], centres[:, 1:2])
    got = separable_factors(xe, ye, hx, hy, cols, radii[:, None], powers[:, None])
    want = numpy_form(xe, ye, hx, hy, cols, radii[:, None], powers[:, None])
    assert got[0].shape == (6, 40) and got[1].shape == (6, 32)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    # each strip's factor integrates the spot: the x factors carry the power, the y factors 1
    inside = separable_factors(np.linspace(-0.05, 0.05, 201), np.linspace(-0.05, 0.05, 101), np.full(200, 5e-4),
                               np.full(100, 1e-3), np.zeros(2), 1e-3, 0.8)
    assert float(inside[0] @ np.full(200, 5e-4)) == pytest.approx(0.8, rel=1e-12)
    assert float(inside[1] @ np.full(100, 1e-3)) == pytest.approx(1.0, rel=1e-12)


def test_separable_stack_refuses_bad_factors_and_takes_any_layout():
    from lasertwin.physics.optics import SeparableIrradiance
    from lasertwin.physics.optics.separable import SeparableStack

    x = np.asfortranarray(np.ones((2, 4)))[:, ::2]  # not contiguous: checked all the same
    assert SeparableIrradiance(x, np.ones((2, 3))).shape == (2, 3)
    bad = np.ones((2, 4))
    bad[1, 3] = -1e-300
    with pytest.raises(ParameterError, match="x_factors"):
        SeparableIrradiance(bad, np.ones((2, 3)))
    stack = np.ones((3, 2, 4))
    assert len(SeparableStack(stack, np.ones((3, 2, 5)))) == 3
    stack[2, 1, 0] = np.nan
    with pytest.raises(ParameterError, match="x_factors"):
        SeparableStack(stack, np.ones((3, 2, 5)))
