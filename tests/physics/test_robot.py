"""Tests of lasertwin.physics.robot: model consistency (MuJoCo vs Pinocchio), scene health, Cartesian
motion of the fibre along its axis, range handling and input validation."""

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from lasertwin.physics import layout
from lasertwin.exceptions import ParameterError, UnreachableError
from lasertwin.physics.robot import ARM_JOINTS, FocusCommand, LateralCommand, PandaTwin, RobotConfig, build_pinocchio_model, build_spec, load_model, panda_urdf_path, scene_paths


@pytest.fixture(scope="module")
def twin():
    return PandaTwin()


def _angle(r1, r2):
    return float(np.linalg.norm(pin.log3(r1.T @ r2)))


def _tilt_deg(rot):
    """Angle between the beam axis (site z) and the straight-down direction."""
    return math.degrees(math.atan2(math.hypot(rot[0, 2], rot[1, 2]), -rot[2, 2]))


def test_urdf_comes_from_the_installed_distribution():
    path = panda_urdf_path()
    assert path.is_file() and path.name == "panda.urdf"
    assert "example-robot-data" in path.as_posix()


def test_mujoco_and_pinocchio_agree_on_the_fibre_tip(twin):
    model = load_model()
    data = mujoco.MjData(model)
    pmodel = build_pinocchio_model()
    pdata = pmodel.createData()
    fid = pmodel.getFrameId("fibre_tip")
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "fibre_tip")
    assert pmodel.nq == 7 and [pmodel.names[i] for i in range(1, 8)] == list(ARM_JOINTS)
    rng = np.random.default_rng(1234)
    lo, hi = pmodel.lowerPositionLimit, pmodel.upperPositionLimit
    for _ in range(100):
        q = rng.uniform(lo, hi)
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        pin.forwardKinematics(pmodel, pdata, q)
        oMf = pin.updateFramePlacement(pmodel, pdata, fid)
        assert np.linalg.norm(data.site_xpos[site] - oMf.translation) < 1e-6
        assert _angle(data.site_xmat[site].reshape(3, 3), oMf.rotation) < 1e-5


def test_mujoco_and_pinocchio_agree_on_the_joint_space_inertia():
    # The feedforward torque comes from Pinocchio: it must see the same arm, holder included.
    model = load_model()
    data = mujoco.MjData(model)
    pmodel = build_pinocchio_model()
    pdata = pmodel.createData()
    armature = model.dof_armature.copy()
    assert np.all(armature == RobotConfig().armature_kg_m2)
    rng = np.random.default_rng(99)
    for _ in range(20):
        q = rng.uniform(pmodel.lowerPositionLimit, pmodel.upperPositionLimit)
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        full = np.zeros((7, 7))
        mujoco.mj_fullM(model, data, full)
        upper = pin.crba(pmodel, pdata, q)
        crba = np.triu(upper) + np.triu(upper, 1).T
        np.testing.assert_allclose(full - np.diag(armature), crba, atol=1e-9)


@pytest.mark.parametrize("scene", scene_paths(), ids=lambda p: p.parent.name + "/" + p.name)
def test_scene_compiles_and_steps_under_random_controls_without_warnings(scene):
    model = load_model(scene_path=scene)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(7)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    for _ in range(100):  # a new random control every 10 ms for 1 s
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data, nstep=10)
    assert data.time == pytest.approx(1.0)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


def test_assembled_model_saves_and_reloads_as_mjcf():
    spec_model = load_model()
    reloaded = mujoco.MjModel.from_xml_string(build_spec().to_xml())
    assert (reloaded.nq, reloaded.nu, reloaded.nkey, reloaded.nbody) == (7, 14, 1, spec_model.nbody)
    # to_xml prints about 6 significant digits: the saved model is for viewing.
    np.testing.assert_allclose(reloaded.body_mass, spec_model.body_mass, rtol=1e-5)
    np.testing.assert_allclose(reloaded.key_qpos, spec_model.key_qpos, atol=1e-5)


def test_bench_matches_the_layout(twin):
    plane = layout.default_tissue_plane()
    np.testing.assert_allclose(twin.tissue_plane.origin_m, plane.origin_m, atol=1e-12)
    np.testing.assert_allclose(twin.tissue_plane.rotation, plane.rotation, atol=1e-12)
    pos, rot = twin.camera_pose()
    want_pos, want_rot = layout.camera_pose()
    np.testing.assert_allclose(pos, want_pos, atol=1e-9)
    np.testing.assert_allclose(rot, want_rot, atol=1e-9)
    # The camera looks at the specimen centre: the centre lies on its -z axis.
    to_centre = np.array(layout.SPECIMEN_CENTRE_M) - pos
    assert np.linalg.norm(np.cross(to_centre, -rot[:, 2])) < 1e-9 and to_centre @ -rot[:, 2] > 0


def test_home_holds_the_fibre_vertical_over_the_centre_against_gravity(twin):
    twin.reset()
    cfg = twin.config
    for _ in range(3):
        p, r = twin.fibre_tip_pose()
        np.testing.assert_allclose(p[:2], layout.SPECIMEN_CENTRE_M[:2], atol=1e-9)
        assert twin.focus_distance_m() == pytest.approx(cfg.home_focus_distance_m, abs=1e-9)
        assert _tilt_deg(r) < 1e-6
        twin.step(1.0)  # gravity compensated exactly: nothing moves
    assert twin.time_s == pytest.approx(3.0)
    np.testing.assert_allclose(twin.spot_position_m(), layout.SPECIMEN_CENTRE_M, atol=1e-9)


@pytest.fixture(scope="module")
def touching_twin():
    """The arm with MuJoCo's contact detection on (RobotConfig.contacts)."""
    return PandaTwin(RobotConfig(contacts=True))


def test_focus_step_from_5_to_35_cm_settles_without_drift_or_tilt(touching_twin, twin):
    # With contacts on, so that a contact along the focus range would be counted; the same run
    # with contacts off (the default) must give the same joint angles bit for bit, which is why
    # a trial may skip the collision pass.
    cfg = touching_twin.config
    twin.reset()
    twin.command_focus_distance(0.05)
    twin.step(2.0)
    twin.command_focus_distance(0.35)
    q_off = np.empty((2000, 7))
    for i in range(2000):
        twin.step(cfg.timestep_s)
        q_off[i] = twin.data.qpos[:7]
    twin = touching_twin
    twin.reset()
    twin.command_focus_distance(0.05)
    twin.step(2.0)
    assert twin.focus_distance_m() == pytest.approx(0.05, abs=1e-5)
    target = 0.35
    assert twin.command_focus_distance(target) == FocusCommand(target, target, False)
    t0 = twin.time_s
    n = 2000
    d = np.empty(n)
    drift = np.empty(n)
    tilt = np.empty(n)
    contacts = 0
    for i in range(n):
        twin.step(cfg.timestep_s)
        p, r = twin.fibre_tip_pose()
        d[i] = twin.focus_distance_m()
        drift[i] = np.hypot(p[0] - layout.SPECIMEN_CENTRE_M[0], p[1] - layout.SPECIMEN_CENTRE_M[1])
        tilt[i] = _tilt_deg(r)
        contacts += twin.data.ncon
        assert np.array_equal(twin.data.qpos[:7], q_off[i])
    t = t0 + cfg.timestep_s * np.arange(1, n + 1) - t0
    assert drift.max() < 1e-4  # 0.1 mm
    assert tilt.max() < 0.1  # degrees
    assert contacts == 0
    outside = np.nonzero(np.abs(d - target) > 1e-3)[0]
    settle_s = t[outside[-1] + 1]
    # A trapezoidal profile over 0.30 m at 0.3 m/s and 2.4 m/s^2 takes L/v + v/a = 1.125 s to
    # arrive; it enters the 1 mm band sqrt(2 * 1 mm / a) = 29 ms earlier.  The arm cannot beat
    # the profile, and lags it by far less than 0.1 s.
    t_profile = 0.30 / cfg.max_speed_m_per_s + cfg.max_speed_m_per_s / cfg.max_accel_m_per_s2
    assert t_profile - math.sqrt(2e-3 / cfg.max_accel_m_per_s2) - 0.005 < settle_s < t_profile + 0.1
    speed = np.abs(np.diff(d)) / cfg.timestep_s
    assert speed.max() < 1.03 * cfg.max_speed_m_per_s
    assert abs(d[-1] - target) < 1e-5


def test_focus_range_is_reachable_and_commands_outside_are_saturated(twin):
    lo, hi = twin.focus_range_m
    assert lo == pytest.approx(twin.config.min_clearance_m)
    assert 0.35 < hi < 0.855  # reaches the hold distances; less than the Panda's 855 mm reach
    twin.reset()
    cmd = twin.command_focus_distance(1.0)
    assert cmd.saturated and cmd.accepted_m == hi and cmd.requested_m == 1.0
    twin.step(2.0)
    assert twin.focus_distance_m() == pytest.approx(hi, abs=1e-5)
    p, r = twin.fibre_tip_pose()
    assert np.hypot(*(p[:2] - layout.SPECIMEN_CENTRE_M[:2])) < 1e-5 and _tilt_deg(r) < 0.01
    cmd = twin.command_focus_distance(-0.5)
    assert cmd.saturated and cmd.accepted_m == lo
    twin.step(2.5)
    assert twin.focus_distance_m() == pytest.approx(lo, abs=1e-5)
    # At the smallest d_f the holder (its lowest point is the tip) clears the tissue.
    model, data = twin.model, twin.data
    holder = [g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name == "fibre_holder"]
    assert holder
    assert data.ncon == 0
    assert twin.fibre_tip_pose()[0][2] - twin.tissue_plane.origin_m[2] > lo - 1e-5


def test_unreachable_command_can_raise_and_leaves_state_unchanged():
    twin = PandaTwin(RobotConfig(on_unreachable="raise"))
    twin.command_focus_distance(0.2)
    with pytest.raises(UnreachableError):
        twin.command_focus_distance(twin.focus_range_m[1] + 0.01)
    assert twin.focus_target_m == 0.2
    with pytest.raises(ParameterError):
        twin.command_focus_distance(float("nan"))
    assert twin.focus_target_m == 0.2


@pytest.mark.parametrize(
    "kwargs",
    [
        {"timestep_s": -0.001},
        {"timestep_s": float("nan")},
        {"control_period_s": 0.0105},
        {"ik_period_s": 0.02},
        {"max_speed_m_per_s": 2.0},  # above Franka's 1.7 m/s
        {"max_speed_m_per_s": 0.0},
        {"max_accel_m_per_s2": 20.0},  # above Franka's 13 m/s^2
        {"target_xy_m": (0.7, 0.0)},  # off the specimen
        {"target_xy_m": (0.5,)},
        {"home_focus_distance_m": 0.005},
        {"on_unreachable": "ignore"},
        {"servo_bandwidth_hz": True},
    ],
)
def test_bad_config_raises_parameter_error(kwargs):
    with pytest.raises(ParameterError):
        RobotConfig(**kwargs)


def test_bad_step_durations_raise_and_leave_time_unchanged(twin):
    twin.reset()
    for bad in (0.0015, -0.01, float("inf"), None):
        with pytest.raises(ParameterError):
            twin.step(bad)
    assert twin.time_s == 0.0
    with pytest.raises(ParameterError):
        PandaTwin(config="fast")


def test_an_off_centre_target_is_held_and_the_home_key_sits_over_it():
    cfg = RobotConfig(target_xy_m=(0.52, -0.03))
    twin = PandaTwin(cfg)
    p, _ = twin.fibre_tip_pose()
    np.testing.assert_allclose(p[:2], [0.52, -0.03], atol=1e-9)
    twin.command_focus_distance(0.25)
    twin.step(1.0)
    p, r = twin.fibre_tip_pose()
    assert twin.focus_distance_m() == pytest.approx(0.25, abs=1e-5)
    np.testing.assert_allclose(p[:2], [0.52, -0.03], atol=1e-5)
    assert _tilt_deg(r) < 0.01


# ------------------------------------------------------------------------ lateral motion
def _settled_at(twin, d_f):
    twin.reset()
    twin.command_focus_distance(d_f)
    twin.step(1.0)


def test_lateral_jump_is_time_optimal_within_limits_and_keeps_the_beam_vertical(twin):
    cfg = twin.config
    _settled_at(twin, 0.2)
    c = cfg.target_xy
    goal = c + np.array([0.004, -0.003])  # 5 mm away
    cmd = twin.command_tip_xy(goal)
    assert cmd == LateralCommand(tuple(goal), tuple(goal), (0.0, 0.0), False)
    ref = []
    tilt = []
    for _ in range(40):
        twin.step(cfg.ik_period_s)
        ref.append(twin.tip_xy_reference_m)
        tilt.append(_tilt_deg(twin.fibre_tip_pose()[1]))
    ref = np.array(ref)
    v = np.diff(np.vstack([c, ref]), axis=0) / cfg.ik_period_s
    acc = np.diff(np.vstack([[0.0, 0.0], v]), axis=0) / cfg.ik_period_s
    assert np.hypot(*v.T).max() <= cfg.max_speed_m_per_s * (1 + 1e-9)
    assert np.hypot(*acc.T).max() <= cfg.max_accel_m_per_s2 * (1 + 1e-9)
    # rest-to-rest over L = 5 mm at a = 2.4 m/s^2 takes at least 2 sqrt(L/a) = 91 ms; braking at
    # half the limit costs at most a factor sqrt(2) more on the way in, and there is no overshoot
    along = (ref - c) @ (goal - c) / 0.005
    arrive = np.nonzero(np.abs(along - 0.005) < 1e-9)[0][0] + 1
    assert 2 * math.sqrt(0.005 / cfg.max_accel_m_per_s2) - 0.01 <= arrive * cfg.ik_period_s <= 0.2
    assert np.all(np.diff(along) >= -1e-15) and along.max() <= 0.005 + 1e-12
    twin.step(0.3)
    np.testing.assert_allclose(twin.spot_position_m()[:2], goal, atol=2e-5)
    assert twin.focus_distance_m() == pytest.approx(0.2, abs=1e-4)
    assert max(tilt) < 0.05


def test_a_3_hz_circle_within_the_limits_is_tracked_to_a_tenth_of_a_mm(twin):
    cfg = twin.config
    _settled_at(twin, 0.25)
    c = cfg.target_xy
    r, f = 0.003, 3.0  # 57 mm/s, 1.07 m/s^2 centripetal: inside 0.3 m/s and 2.4 m/s^2
    w = 2 * math.pi * f
    twin.command_tip_xy(c + [r, 0.0])
    twin.step(0.3)
    twin.lateral_limited_periods = 0
    err, rad = [], []
    for k in range(1, 201):
        t = k * cfg.ik_period_s
        p = c + r * np.array([math.cos(w * t), math.sin(w * t)])
        v = r * w * np.array([-math.sin(w * t), math.cos(w * t)])
        twin.command_tip_xy(p, v)
        twin.step(cfg.ik_period_s)
        if k > 50:  # after the run-in from rest onto the circle
            s = twin.spot_position_m()[:2]
            err.append(np.hypot(*(s - p)))
            rad.append(np.hypot(*(s - c)))
            np.testing.assert_allclose(twin.tip_xy_reference_m, p, atol=1e-12)  # exact chords
    assert max(err) < 1e-4
    assert np.mean(rad) == pytest.approx(r, rel=0.01)
    assert twin.lateral_limited_periods <= 5  # only the run-in from rest touches the limits
    assert twin.focus_distance_m() == pytest.approx(0.25, abs=1e-4)


def test_lateral_commands_beyond_limits_are_rejected_or_clipped():
    twin = PandaTwin(RobotConfig(on_unreachable="raise"))
    c = twin.config.target_xy
    twin.command_tip_xy(c + [0.001, 0.0])
    before = twin.command_tip_xy(c + [0.001, 0.0])
    for bad in ((float("nan"), 0.0), (0.5,), "here"):
        with pytest.raises(ParameterError):
            twin.command_tip_xy(bad)
    with pytest.raises(ParameterError):
        twin.command_tip_xy(c, (0.5, 0.0))  # faster than max_speed
    with pytest.raises(UnreachableError):
        twin.command_tip_xy(c + [0.1, 0.0])  # beyond the specimen
    twin.step(0.5)
    np.testing.assert_allclose(twin.tip_xy_reference_m, before.accepted_m, atol=1e-12)
    sat = PandaTwin().command_tip_xy(c + [0.1, 0.0])
    assert sat.saturated and sat.accepted_m[0] == pytest.approx(layout.SPECIMEN_CENTRE_M[0] + layout.SPECIMEN_SIZE_M[0] / 2)


def test_the_scene_the_plane_and_the_camera_follow_the_layout():
    """A specimen moved (lower, to the side) and a camera closer: the MuJoCo scene, the tissue
    plane and the camera pose of both levels are the layout's; the default layout is today's."""
    from lasertwin.bench.fast.arm import KinematicArm
    from lasertwin.physics import layout as lay

    default = lay.Layout()
    assert default.tissue_plane().origin_m.tolist() == list(lay.SPECIMEN_CENTRE_M)
    assert all(np.array_equal(a, b) for a, b in zip(default.camera_pose(), lay.camera_pose()))
    moved = lay.Layout(specimen_centre_m=(0.45, 0.05, -0.1), camera_distance_m=0.25)
    cfg = RobotConfig(layout=moved)
    twin = PandaTwin(cfg)
    np.testing.assert_allclose(twin.tissue_plane.origin_m, moved.specimen_centre_m, atol=1e-12)
    np.testing.assert_allclose(twin.spot_position_m(), moved.specimen_centre_m, atol=1e-4)  # over the new centre
    pos, rot = twin.camera_pose()
    want_pos, want_rot = moved.camera_pose()
    np.testing.assert_allclose(pos, want_pos, atol=1e-9)
    np.testing.assert_allclose(rot, want_rot, atol=1e-9)
    assert np.linalg.norm(pos - np.array(moved.specimen_centre_m)) == pytest.approx(0.25)
    arm = KinematicArm(cfg)
    assert arm.tissue_plane.origin_m.tolist() == list(moved.specimen_centre_m)
    np.testing.assert_allclose(arm.camera_pose()[0], want_pos, atol=0)
    with pytest.raises(ParameterError, match="specimen_centre_m"):
        lay.Layout(specimen_centre_m=(0.05, 0.0, 0.02))  # on the arm's base


def test_contacts_are_detected_only_when_switched_on(touching_twin, twin):
    # The shoulder pitched forward until the fibre's tip is 1 cm below the table's top: with
    # contacts on MuJoCo finds the holder in the table (so the focus-range test above can fail);
    # off (the default), nothing.
    for arm, expected in ((touching_twin, True), (twin, False)):
        arm.reset()
        for _ in range(100):
            mujoco.mj_forward(arm.model, arm.data)
            if arm.fibre_tip_pose()[0][2] < layout.TABLE_TOP_Z_M - 0.01:
                break
            arm.data.qpos[1] += 0.01
        assert arm.fibre_tip_pose()[0][2] < layout.TABLE_TOP_Z_M - 0.01
        assert (arm.data.ncon > 0) is expected
        arm.reset()
    with pytest.raises(ParameterError, match="contacts"):
        RobotConfig(contacts=1)


def test_a_lateral_command_after_the_reference_came_to_rest_moves_it_again():
    # The reference skips its rest test once it has come to rest on a command; the next command
    # must wake it (a second jump from rest is followed like the first, and back again).
    twin = PandaTwin()
    cfg = twin.config
    c = cfg.target_xy
    for goal in (c + np.array([0.003, 0.0]), c + np.array([0.003, 0.002]), c):
        twin.command_tip_xy(goal)
        twin.step(0.4)
        np.testing.assert_array_equal(twin.tip_xy_reference_m, goal)  # the reference ends on the point exactly
        np.testing.assert_array_equal(twin.tip_xy_velocity_m_per_s, 0.0)
        np.testing.assert_allclose(twin.spot_position_m()[:2], goal, atol=2e-5)


def test_the_ik_steps_q_is_next_q_and_its_errors_are_the_residual_at_q(twin):
    from lasertwin.physics.robot.ik import IK, beam_rotation

    ik, q_home = IK(twin.config), twin.home_posture

    r_des = beam_rotation()
    p0, _ = ik.pose(q_home)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = q_home + rng.normal(0.0, 0.05, 7)
        p_des = p0 + rng.normal(0.0, 0.01, 3)
        q_new, ep, er = ik.step(q, p_des, r_des, q_home, 0.02)
        np.testing.assert_array_equal(ik.next_q(q, p_des, r_des, q_home, 0.02), q_new)
        p, r = ik.pose(q)
        assert ep == pytest.approx(np.linalg.norm(p_des - p), rel=1e-12)
        assert er == pytest.approx(np.linalg.norm(pin.log3(r_des @ r.T)), rel=1e-9)
        # the Newton step cuts the residual by far more than half (quadratic convergence)
        p1, r1 = ik.pose(q_new)
        assert np.linalg.norm(p_des - p1) < 0.1 * ep
    # a target out of reach: the step stops at the joints' limits (with their margin), never beyond
    far = ik.next_q(q_home, p0 + np.array([2.0, 0.0, 0.0]), r_des, q_home, 0.0)
    assert np.all(far >= ik.lo) and np.all(far <= ik.hi)
    assert np.any((far == ik.lo) | (far == ik.hi))


def _numpy_newton(ik, q, p_des, r_des, q_post, null_gain):
    """The damped Newton step written with numpy and scipy's LAPACK (the reference the compiled
    kernels must reproduce bit for bit); returns (q_new, err, damped)."""
    from scipy.linalg.lapack import dpotrf, dpotrs

    jac = pin.computeFrameJacobian(ik.model, ik.data, q, ik.fid, pin.LOCAL_WORLD_ALIGNED)
    oMf = ik.data.oMf[ik.fid]
    err = np.concatenate([p_des - oMf.translation, pin.log3(r_des @ oMf.rotation.T)])
    jjt = jac @ jac.T
    z = null_gain * (q_post - q)
    rhs = err - jac @ z
    chol, info = dpotrf(jjt, lower=1, clean=0)
    w = float(np.prod(chol.diagonal())) if info == 0 else 0.0
    damped = w < ik.w0
    if damped:
        jjt[np.diag_indices(6)] += ik.lam_max**2 * (1.0 - w / ik.w0) ** 2 + 1e-12
        chol, info = dpotrf(jjt, lower=1, clean=0)
    y, _ = dpotrs(chol, rhs, lower=1)
    dq = z + jac.T @ y
    dq += q
    return np.minimum(np.maximum(dq, ik.lo), ik.hi), err, damped


def test_the_compiled_ik_step_is_the_numpy_step_bit_for_bit(twin):
    from lasertwin.physics.robot.ik import IK, beam_rotation

    ik, q_home, r_des = IK(twin.config), twin.home_posture, beam_rotation()
    p0, _ = ik.pose(q_home)
    rng = np.random.default_rng(11)
    straight = q_home.copy()
    straight[3] = 0.0  # elbow stretched: J J^T near singular, the damped branch
    cases = [(q_home + rng.normal(0.0, 0.3, 7), p0 + rng.normal(0.0, 0.05, 3)) for _ in range(200)]
    cases += [(straight + rng.normal(0.0, 1e-3, 7), p0) for _ in range(5)]
    damped = 0
    for q, p_des in cases:
        want, want_err, was_damped = _numpy_newton(ik, q, p_des, r_des, q_home, 0.02)
        got, got_err = ik._newton(q, p_des, r_des, q_home, 0.02)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(got_err, want_err)
        damped += was_damped
    assert 0 < damped < len(cases)  # both branches of the damping were taken


def test_the_segments_servo_and_damper_commands_are_the_numpy_formulas():
    from lasertwin.physics.robot.panda import _damper_command, _servo_reference

    rng = np.random.default_rng(3)
    for _ in range(50):
        q, q_prev, qdot_prev, act, tau, damping, kv = (rng.normal(size=7) for _ in range(7))
        kv = np.abs(kv) + 0.5
        period, armature = 0.01, float(rng.uniform(0.0, 1.0))
        ctrl = np.full(14, np.nan)
        qdot, qddot = _servo_reference(q, q_prev, qdot_prev, np.append(act, 9.0), period, ctrl)
        np.testing.assert_array_equal(qdot, (q - q_prev) / period)
        np.testing.assert_array_equal(qddot, ((q - q_prev) / period - qdot_prev) / period)
        np.testing.assert_array_equal(ctrl[:7], (q - act) / period)
        assert np.isnan(ctrl[7:]).all()  # the dampers' half is left alone
        want_tau = tau + (damping * qdot + armature * qddot)
        _damper_command(tau, qdot, qddot, damping, armature, kv, ctrl)
        np.testing.assert_array_equal(tau, want_tau)
        np.testing.assert_array_equal(ctrl[7:], qdot + want_tau / kv)


def test_a_changed_step_duration_is_checked_again(twin):
    twin.reset()
    twin.step(0.01)
    assert twin.time_s == pytest.approx(0.01, abs=1e-12)
    with pytest.raises(ParameterError):
        twin.step(0.0105)  # not a multiple of the timestep, after a valid tick
    twin.step(0.02)
    assert twin.time_s == pytest.approx(0.03, abs=1e-12)
    twin.step(0.01)
    assert twin.time_s == pytest.approx(0.04, abs=1e-12)
