"""The Franka Panda that holds the CO2-laser fibre: a MuJoCo twin driven by a Pinocchio IK.

What it models
--------------
The fibre is held vertical over a spot of the specimen and moved along its own axis; the
distance d_f from the fibre tip to the tissue plane (along the beam axis) sets the spot size.  The
controller of the twin commands d_f at 100 Hz.  For scanning a region (lasertwin.roi) the spot's
lateral position can be commanded too (:meth:`PandaTwin.command_tip_xy`: a streamed path point
and its velocity, followed under the same speed and acceleration limits on the lateral path;
the beam stays vertical); here

* a 1-D trapezoidal profile limits the fibre's Cartesian speed and acceleration (defaults 0.3 m/s
  and 2.4 m/s^2: the limits the lab's own Panda controller applies, comet-lab/Laser-Stylus-MQP;
  Franka's hardware limits 1.7 m/s and 13 m/s^2 bound what may be configured);
* a damped-least-squares IK on a Pinocchio model of the same URDF turns the profile into joint
  targets, one per IK period (default 10 ms, the command rate), holding the beam axis vertical over
  the target spot, with joint-limit clamping and a nullspace pull toward the home posture;
* MuJoCo runs the arm at 1 kHz (Franka's control rate): per joint an ``intvelocity`` servo
  (proportional) whose activation integrates the commanded joint velocity, so the position target
  is interpolated linearly inside ``mj_step(..., nstep=k)`` with no Python per 1 kHz step, and a
  ``velocity`` actuator (the servo's damping, on the velocity error) whose reference also carries
  the feedforward torque (joint damping, inertia and Coriolis torque of the reference motion, from
  Pinocchio's RNEA at the IK rate).  Splitting P and D keeps each actuator's force small, so the
  Franka torque limits (87 / 12 N m) stay meaningful.  Gravity is compensated exactly by MuJoCo's body ``gravcomp`` (Franka's controller also
  compensates gravity internally, so a position servo need not fight it).

What reaches the optics is the *measured* fibre-tip pose from MuJoCo (``data.site_xpos``), with
the servo's lag.

Chosen values and where they come from
--------------------------------------
* URDF, meshes, joint limits, effort and velocity limits: example-robot-data's ``panda.urdf``
  (franka_description), collision STL meshes only (MuJoCo cannot read the DAE visuals).
* Armature 0.1 kg m^2 and damping 1 N m s/rad per arm joint: mujoco_menagerie's
  franka_emika_panda (the URDF's damping 0.003 is a placeholder).
* Servo bandwidth 20 Hz, damping ratio 1: a stiff position-controlled arm (Franka's joint
  impedance controller is far below its internal loop); gains are set per joint from the joint-space
  inertia at the home posture, kp = (2 pi f)^2 M_ii, kv = 2 zeta (2 pi f) M_ii.
* Fibre holder: a 10 mm radius aluminium tube gripped by the fingers, tip 0.18 m from the flange
  (models/panda_laser/fibre_holder.xml; our design, the paper gives none).
* Reachable range: minimum d_f = holder clearance (10 mm); maximum from a sweep with the fibre
  vertical over the target, stopping where a joint comes within ``joint_limit_margin_rad`` of its
  limit, the IK no longer converges, the manipulability falls under the IK's damping threshold, or
  the fibre's maximum speed would need more than 80 % of a joint's velocity limit.  For the
  default layout (spot at the specimen centre, 0.5 m in front of the base) this gives
  d_f in [0.010, 0.548] m; the upper end is set by joint 4's speed as the arm stretches, far from
  any joint's position limit.

Bench poses (specimen, camera) come from lasertwin.layout only.
"""

from __future__ import annotations

import importlib.metadata
import math
import re
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dpotrs as _dpotrs

from . import _validate as check
from . import layout
from .exceptions import ParameterError, UnreachableError

__all__ = [
    "RobotConfig",
    "FocusCommand",
    "LateralCommand",
    "PandaTwin",
    "ARM_JOINTS",
    "MODELS_DIR",
    "SCENE_PATH",
    "FRANKA_MAX_SPEED_M_PER_S",
    "FRANKA_MAX_ACCEL_M_PER_S2",
    "panda_urdf_path",
    "trapezoid_advance",
    "build_spec",
    "load_model",
    "build_pinocchio_model",
    "scene_paths",
]

def _models_dir() -> Path:
    from importlib.resources import files

    return Path(str(files("lasertwin.models")))


#: The models/ folder, shipped as the package ``lasertwin.models`` (editable or wheel install).
MODELS_DIR = _models_dir()
SCENE_PATH = MODELS_DIR / "panda_laser" / "scene.xml"
HOLDER_PATH = MODELS_DIR / "panda_laser" / "fibre_holder.xml"

_ROBOT_DATA = "cmeel.prefix/share/example-robot-data/robots/panda_description"
_PACKAGE_MESHES = "package://example-robot-data/robots/panda_description/meshes/"

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
#: Franka hardware Cartesian limits (Franka control parameters documentation).
FRANKA_MAX_SPEED_M_PER_S = 1.7
FRANKA_MAX_ACCEL_M_PER_S2 = 13.0
#: Franka's "ready" posture: hand pointing down, the usual start of the home IK.
_READY_Q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
#: Franka joint torque [N m] and velocity [rad/s] limits (Franka documentation; the URDF agrees).
_EFFORT_N_M = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
_VMAX_RAD_PER_S = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
#: Share of a joint's velocity limit that the fastest fibre motion may use within the focus range.
_JOINT_SPEED_FRACTION = 0.8
#: Fingers closed on the holder tube: each finger joint equals the tube radius [m].
_HOLDER_GRIP_M = 0.01


@dataclass(frozen=True)
class RobotConfig:
    """Configuration of :class:`PandaTwin` (SI units)."""

    #: physics step [s] (Franka's 1 kHz loop)
    timestep_s: float = 0.001
    #: period at which the focus controller commands d_f [s] (used by the benchmark)
    control_period_s: float = 0.01
    #: period of the IK update: joint targets are interpolated linearly in between [s]
    ik_period_s: float = 0.01
    #: Cartesian speed limit of the fibre along its axis [m/s] (the lab's own limit)
    max_speed_m_per_s: float = 0.3
    #: Cartesian acceleration limit [m/s^2] (the lab's own limit)
    max_accel_m_per_s2: float = 2.4
    #: spot on the specimen (world x, y) [m]; None: the specimen centre
    target_xy_m: tuple[float, float] | None = None
    #: d_f of the `home` keyframe [m]
    home_focus_distance_m: float = 0.15
    #: smallest d_f: clearance of the holder tip above the tissue [m]
    min_clearance_m: float = 0.01
    #: margin kept from every joint limit [rad]
    joint_limit_margin_rad: float = 0.1
    #: servo bandwidth [Hz] and damping ratio of the joint position servos
    servo_bandwidth_hz: float = 20.0
    servo_damping_ratio: float = 1.0
    #: joint armature [kg m^2] and viscous damping [N m s/rad] (menagerie Panda)
    armature_kg_m2: float = 0.1
    joint_damping_n_m_s_per_rad: float = 1.0
    #: "saturate": clip d_f into the reachable range and flag it; "raise": UnreachableError
    on_unreachable: str = "saturate"
    #: gain of the nullspace pull toward the home posture [1/s]
    nullspace_gain_per_s: float = 2.0

    def __post_init__(self) -> None:
        dt = check.positive("timestep_s", self.timestep_s, "s")
        check.in_range("timestep_s", dt, 1e-5, 0.01, "s")
        for name in ("control_period_s", "ik_period_s"):
            period = check.positive(name, getattr(self, name), "s")
            ratio = period / dt
            if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
                raise ParameterError(name, period, f"a positive multiple of timestep_s={dt:g} [s]")
        if self.ik_period_s > self.control_period_s + 1e-12:
            raise ParameterError("ik_period_s", self.ik_period_s, f"<= control_period_s={self.control_period_s:g} [s]")
        check.in_range("max_speed_m_per_s", self.max_speed_m_per_s, 0.0, FRANKA_MAX_SPEED_M_PER_S, "m/s", lo_open=True)
        check.in_range("max_accel_m_per_s2", self.max_accel_m_per_s2, 0.0, FRANKA_MAX_ACCEL_M_PER_S2, "m/s^2", lo_open=True)
        if self.target_xy_m is not None:
            xy = check.array("target_xy_m", self.target_xy_m, (2,), unit="m")
            centre = np.array(layout.SPECIMEN_CENTRE_M[:2])
            half = np.array(layout.SPECIMEN_SIZE_M[:2]) / 2
            if np.any(np.abs(xy - centre) > half):
                raise ParameterError(
                    "target_xy_m", xy.tolist(), f"a point on the specimen's top face, |xy - {centre.tolist()}| <= {half.tolist()} [m]"
                )
            object.__setattr__(self, "target_xy_m", (float(xy[0]), float(xy[1])))
        check.in_range("min_clearance_m", self.min_clearance_m, 0.002, 0.1, "m")
        check.in_range("home_focus_distance_m", self.home_focus_distance_m, self.min_clearance_m, 0.4, "m")
        check.in_range("joint_limit_margin_rad", self.joint_limit_margin_rad, 0.0, 0.5, "rad")
        check.in_range("servo_bandwidth_hz", self.servo_bandwidth_hz, 0.5, 0.1 / self.timestep_s, "Hz")
        check.in_range("servo_damping_ratio", self.servo_damping_ratio, 0.1, 5.0)
        check.in_range("armature_kg_m2", self.armature_kg_m2, 0.0, 10.0, "kg m^2")
        check.in_range("joint_damping_n_m_s_per_rad", self.joint_damping_n_m_s_per_rad, 0.0, 100.0, "N m s/rad")
        check.choice("on_unreachable", self.on_unreachable, ("saturate", "raise"))
        check.in_range("nullspace_gain_per_s", self.nullspace_gain_per_s, 0.0, 50.0, "1/s")
        for name in _FLOAT_FIELDS:  # store plain floats (validated above)
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def target_xy(self) -> np.ndarray:
        """The target spot (world x, y) [m]."""
        if self.target_xy_m is None:
            return np.array(layout.SPECIMEN_CENTRE_M[:2], dtype=np.float64)
        return np.array(self.target_xy_m, dtype=np.float64)


_FLOAT_FIELDS = (
    "timestep_s", "control_period_s", "ik_period_s", "max_speed_m_per_s", "max_accel_m_per_s2",
    "home_focus_distance_m", "min_clearance_m", "joint_limit_margin_rad", "servo_bandwidth_hz",
    "servo_damping_ratio", "armature_kg_m2", "joint_damping_n_m_s_per_rad", "nullspace_gain_per_s",
)


@dataclass(frozen=True)
class FocusCommand:
    """Outcome of :meth:`PandaTwin.command_focus_distance`: what was asked, what the arm will
    follow [m], and whether it was clipped into the reachable range."""

    requested_m: float
    accepted_m: float
    saturated: bool


@dataclass(frozen=True)
class LateralCommand:
    """Outcome of :meth:`PandaTwin.command_tip_xy`: the point asked for (world x, y) [m], its path
    velocity [m/s], and whether it lies beyond the specimen's top face (then clipped onto it)."""

    requested_m: tuple[float, float]
    accepted_m: tuple[float, float]
    velocity_m_per_s: tuple[float, float]
    saturated: bool


# ----------------------------------------------------------------------------------------------
# Model assembly


def panda_urdf_path() -> Path:
    """The Panda URDF of the installed example-robot-data distribution."""
    dist = importlib.metadata.distribution("example-robot-data")
    path = Path(str(dist.locate_file(f"{_ROBOT_DATA}/urdf/panda.urdf")))
    if not path.is_file():
        raise FileNotFoundError(f"panda.urdf not found in example-robot-data at {path}")
    return path


def _panda_urdf_text() -> str:
    """The URDF with its package:// mesh paths made absolute and MuJoCo compiler options added."""
    path = panda_urdf_path()
    meshes = path.parent.parent / "meshes"
    text = path.read_text().replace(_PACKAGE_MESHES, meshes.as_posix() + "/")
    # discardvisual: MuJoCo cannot read the DAE visuals; fusestatic off keeps panda_hand a body to
    # attach the holder to.
    extension = '<mujoco><compiler discardvisual="true" fusestatic="false" strippath="false"/></mujoco>'
    text, n = re.subn(r"(<robot\b[^>]*>)", r"\1" + extension, text, count=1)
    if n != 1:
        raise RuntimeError("unexpected URDF: no <robot> element")
    return text


def _tip_in_hand() -> tuple[np.ndarray, np.ndarray]:
    """Pose (position [m], rotation) of the fibre_tip site in the panda_hand frame, read from
    fibre_holder.xml (the holder body sits at the hand's origin)."""
    import mujoco

    holder = mujoco.MjSpec.from_file(str(HOLDER_PATH)).compile()
    data = mujoco.MjData(holder)
    mujoco.mj_kinematics(holder, data)
    sid = mujoco.mj_name2id(holder, mujoco.mjtObj.mjOBJ_SITE, "fibre_tip")
    return data.site_xpos[sid].copy(), data.site_xmat[sid].reshape(3, 3).copy()


def _holder_inertia() -> tuple[float, np.ndarray, np.ndarray]:
    """Mass [kg], centre of mass in the hand frame [m], rotational inertia about it [kg m^2]."""
    import mujoco

    holder = mujoco.MjSpec.from_file(str(HOLDER_PATH)).compile()
    b = mujoco.mj_name2id(holder, mujoco.mjtObj.mjOBJ_BODY, "fibre_holder")
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, holder.body_iquat[b])
    rot = rot.reshape(3, 3)
    inertia = rot @ np.diag(holder.body_inertia[b]) @ rot.T
    return float(holder.body_mass[b]), holder.body_ipos[b].copy(), inertia


def _robot_spec(config: RobotConfig):
    """The Panda from the URDF: fingers welded closed on the holder tube, arm joints with
    armature and damping."""
    import mujoco

    robot = mujoco.MjSpec.from_string(_panda_urdf_text())
    for name in FINGER_JOINTS:
        robot.delete(robot.joint(name))
    # Fingers closed on the tube: the left finger moves along +y, the right along -y.
    for body, sign in (("panda_leftfinger", 1.0), ("panda_rightfinger", -1.0)):
        b = robot.body(body)
        b.pos = np.asarray(b.pos) + np.array([0.0, sign * _HOLDER_GRIP_M, 0.0])
    for name in ARM_JOINTS:
        j = robot.joint(name)
        j.armature = config.armature_kg_m2
        j.damping = [config.joint_damping_n_m_s_per_rad, 0.0, 0.0]  # linear term only
    return robot


#: Attach prefixes of the robot and of the holder (each attached spec's default classes keep
#: theirs, so the two must differ).
_PREFIXES = ("robot:", "holder:")


def _strip_prefix(scene) -> None:
    """Give attached elements their own names back (an empty attach prefix is discouraged by
    MuJoCo; the names of the URDF and holder do not clash with the scene's)."""

    def strip(name: str) -> str:
        for prefix in _PREFIXES:
            if name.startswith(prefix):
                return name[len(prefix):]
        return name

    groups = (scene.bodies, scene.joints, scene.geoms, scene.sites, scene.meshes, scene.frames)
    for group in groups:
        for element in group:
            element.name = strip(element.name)
    for geom in scene.geoms:
        geom.meshname = strip(geom.meshname)


def _style_robot_geoms(scene) -> None:
    """Give the URDF's collision geoms the `robot` class's collision settings and add a visual
    copy of each (the STL collision meshes are the only shapes the URDF offers MuJoCo)."""
    col = scene.find_default("robot").geom
    vis = scene.find_default("robot_visual").geom
    for body_name in [b.name for b in scene.bodies if b.name.startswith("panda_")]:
        body = scene.body(body_name)
        for g in list(body.geoms):
            g.contype, g.conaffinity, g.condim, g.group = col.contype, col.conaffinity, col.condim, col.group
            copy = body.add_geom()
            copy.type, copy.size, copy.pos, copy.quat = g.type, g.size, g.pos, g.quat
            copy.meshname = g.meshname
            copy.contype, copy.conaffinity, copy.group, copy.rgba = vis.contype, vis.conaffinity, vis.group, vis.rgba
            copy.density = 0.0
        body.gravcomp = 1.0


def build_spec(config: RobotConfig = RobotConfig(), scene_path: Path | str = SCENE_PATH):
    """The full bench as a :class:`mujoco.MjSpec`: scene.xml with the Panda (URDF), the fibre
    holder on its hand, the specimen and camera at their layout poses, servos and `home` key."""
    import mujoco

    if not isinstance(config, RobotConfig):
        raise ParameterError("config", config, "a RobotConfig")
    scene_path = Path(scene_path)
    if not scene_path.is_file():
        raise ParameterError("scene_path", str(scene_path), "an existing MJCF scene file")
    scene = mujoco.MjSpec.from_file(str(scene_path))
    scene.option.timestep = config.timestep_s

    # Bench poses from the layout (single source).
    size = np.array(layout.SPECIMEN_SIZE_M)
    centre = np.array(layout.SPECIMEN_CENTRE_M)
    spec_body = scene.body("specimen")
    spec_body.pos = centre - np.array([0.0, 0.0, size[2] / 2])
    scene.geom("specimen").size = size / 2
    scene.site("tissue_plane").pos = np.array([0.0, 0.0, size[2] / 2])
    cam_pos, cam_rot = layout.camera_pose()
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(cam_rot).ravel())
    mount = scene.body("thermal_camera_mount")
    mount.pos, mount.quat = cam_pos, quat
    housing = cam_pos + cam_rot @ np.asarray(scene.geom("camera_housing").pos)
    post = scene.worldbody.add_geom()
    post.name, post.type, post.size = "camera_post", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.008, 0.0, 0.0]
    post.fromto = [housing[0], housing[1], layout.TABLE_TOP_Z_M, housing[0], housing[1], housing[2]]
    visual = scene.find_default("bench_visual").geom
    post.contype, post.conaffinity, post.group, post.rgba = visual.contype, visual.conaffinity, visual.group, [0.6, 0.6, 0.6, 1]

    robot = _robot_spec(config)
    scene.attach(robot, prefix=_PREFIXES[0], site=scene.site("robot_mount"))
    holder = mujoco.MjSpec.from_file(str(HOLDER_PATH))
    frame = scene.body(_PREFIXES[0] + "panda_hand").add_frame()
    holder_body = frame.attach_body(holder.body("fibre_holder"), _PREFIXES[1], "")
    holder_body.gravcomp = 1.0
    _strip_prefix(scene)

    _style_robot_geoms(scene)
    q_home = np.array(_home_and_range_cached(config)[0])
    gains = _servo_gains(scene, q_home, config)
    # Per joint: a proportional servo on the interpolated reference (intvelocity: ctrl = reference
    # velocity, act = reference position) and a damper on the velocity error (velocity actuator:
    # ctrl = reference velocity + feedforward torque / kv).  Splitting P and D keeps each force
    # small in operation, so the torque limits stay meaningful.
    for i, (name, (kp, kv)) in enumerate(zip(ARM_JOINTS, gains)):
        joint = scene.joint(name)
        effort, vmax = _EFFORT_N_M[i], _VMAX_RAD_PER_S[i]
        servo = scene.add_actuator()
        servo.name, servo.target, servo.trntype = f"servo{i + 1}", name, mujoco.mjtTrn.mjTRN_JOINT
        servo.set_to_intvelocity(kp=kp)
        servo.actlimited, servo.actrange = 1, joint.range
        servo.ctrllimited, servo.ctrlrange = 1, [-vmax, vmax]
        servo.forcelimited, servo.forcerange = 1, [-effort, effort]
    for i, (name, (kp, kv)) in enumerate(zip(ARM_JOINTS, gains)):
        effort = _EFFORT_N_M[i]
        damper = scene.add_actuator()
        damper.name, damper.target, damper.trntype = f"damper{i + 1}", name, mujoco.mjtTrn.mjTRN_JOINT
        damper.set_to_velocity(kv=kv)
        reach = _VMAX_RAD_PER_S[i] + effort / kv
        damper.ctrllimited, damper.ctrlrange = 1, [-reach, reach]
        damper.forcelimited, damper.forcerange = 1, [-effort, effort]
    scene.add_key(name="home", qpos=q_home, act=q_home, ctrl=np.zeros(14))
    return scene


def _servo_gains(scene, q_home: np.ndarray, config: RobotConfig) -> list[tuple[float, float]]:
    """kp = w^2 M_ii, kv = 2 zeta w M_ii with M the joint-space inertia (with armature) at home."""
    import mujoco

    model = scene.copy().compile()
    data = mujoco.MjData(model)
    data.qpos[:7] = q_home
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    w = 2 * np.pi * config.servo_bandwidth_hz
    return [(w * w * mass[i, i], 2 * config.servo_damping_ratio * w * mass[i, i]) for i in range(7)]


def load_model(config: RobotConfig = RobotConfig(), scene_path: Path | str = SCENE_PATH):
    """The compiled :class:`mujoco.MjModel` of :func:`build_spec`."""
    return build_spec(config, scene_path).compile()


def scene_paths() -> list[Path]:
    """Every scene of models/ (the files named scene*.xml)."""
    return sorted(MODELS_DIR.glob("*/scene*.xml"))


# ----------------------------------------------------------------------------------------------
# Pinocchio model and IK


def build_pinocchio_model():
    """Pinocchio model of the same URDF: the 7 arm joints (fingers locked closed on the holder),
    the holder's inertia on joint 7, and a `fibre_tip` frame placed as the MuJoCo site (a copy:
    the caller may change it)."""
    return _pinocchio_model().copy()


@lru_cache(maxsize=1)
def _pinocchio_model():
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(panda_urdf_path()))
    q_ref = pin.neutral(full)
    lock = []
    for name in FINGER_JOINTS:
        jid = full.getJointId(name)
        lock.append(jid)
        q_ref[full.joints[jid].idx_q] = _HOLDER_GRIP_M
    model = pin.buildReducedModel(full, lock, q_ref)
    hand = model.frames[model.getFrameId("panda_hand")]
    pos, rot = _tip_in_hand()
    placement = hand.placement * pin.SE3(rot, pos)
    model.addFrame(pin.Frame("fibre_tip", hand.parentJoint, model.getFrameId("panda_hand"), placement, pin.FrameType.OP_FRAME))
    mass, com, inertia = _holder_inertia()
    model.appendBodyToJoint(hand.parentJoint, pin.Inertia(mass, com, inertia), hand.placement)
    return model


class _IK:
    """Damped-least-squares IK of the fibre tip (position and full orientation) on Pinocchio."""

    def __init__(self, config: RobotConfig) -> None:
        import pinocchio as pin

        self.pin = pin
        self.model = _pinocchio_model()
        self.data = self.model.createData()
        self.fid = self.model.getFrameId("fibre_tip")
        margin = config.joint_limit_margin_rad
        self.lo = self.model.lowerPositionLimit + margin
        self.hi = self.model.upperPositionLimit - margin
        self.vlim = self.model.velocityLimit.copy()
        # Manipulability under which damping sets in, and the largest damping: the Panda's
        # manipulability with the hand down over the specimen is about 0.1.
        self.w0 = 0.01
        self.lam_max = 0.05

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin = self.pin
        pin.forwardKinematics(self.model, self.data, q)
        oMf = pin.updateFramePlacement(self.model, self.data, self.fid)
        return oMf.translation.copy(), oMf.rotation.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        pin = self.pin
        return pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED)

    def step(
        self, q: np.ndarray, p_des: np.ndarray, r_des: np.ndarray, q_post: np.ndarray, null_gain: float
    ) -> tuple[np.ndarray, float, float]:
        """One damped Newton step toward (p_des, r_des) with a nullspace pull toward q_post;
        returns (q_new, position error [m], orientation error [rad]) at q (before the step)."""
        pin = self.pin
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED)
        oMf = self.data.oMf[self.fid]
        err = np.concatenate((p_des - oMf.translation, pin.log3(r_des @ oMf.rotation.T)))
        jjt = jac @ jac.T
        z = null_gain * (q_post - q)
        rhs = err - jac @ z
        # Damping only near a singularity (Nakamura): lambda^2 grows as the manipulability
        # w = sqrt(det(J J^T)) (the product of the Cholesky diagonal) falls under w0; away from it
        # the step is the exact pseudo-inverse.
        chol, info = _dpotrf(jjt, lower=1, clean=0)
        w = chol[0, 0] * chol[1, 1] * chol[2, 2] * chol[3, 3] * chol[4, 4] * chol[5, 5] if info == 0 else 0.0
        if w < self.w0:
            jjt[np.diag_indices(6)] += self.lam_max**2 * (1.0 - w / self.w0) ** 2 + 1e-12
            chol, info = _dpotrf(jjt, lower=1, clean=0)
        y, _ = _dpotrs(chol, rhs, lower=1)
        dq = z + jac.T @ y
        np.clip(q + dq, self.lo, self.hi, out=dq)
        return dq, float(np.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2)), float(np.sqrt(err[3] ** 2 + err[4] ** 2 + err[5] ** 2))

    def solve(
        self, q0: np.ndarray, p_des: np.ndarray, r_des: np.ndarray, q_post: np.ndarray,
        null_gain: float = 0.1, iters: int = 100, tol_m: float = 1e-9,
    ) -> tuple[np.ndarray, bool]:
        q = q0.copy()
        for _ in range(iters):
            q_new, ep, er = self.step(q, p_des, r_des, q_post, null_gain)
            if ep < tol_m and er < tol_m:
                return q, True
            q = q_new
        p, r = self.pose(q)
        ok = np.linalg.norm(p - p_des) < 1e-7 and np.linalg.norm(self.pin.log3(r_des @ r.T)) < 1e-6
        return q, bool(ok)


def _beam_rotation() -> np.ndarray:
    """Orientation of the fibre_tip frame over the specimen: z (beam) down, hand yaw as in
    Franka's ready posture (fingers along world y)."""
    ik = _IK(RobotConfig())
    return _vertical(ik.pose(_READY_Q)[1])


def _vertical(rot: np.ndarray) -> np.ndarray:
    """The rotation nearest to ``rot`` whose z axis points straight down (keeps the yaw)."""
    x = rot[:, 0].copy()
    x[2] = 0.0
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, -1.0])
    return np.column_stack([x, np.cross(z, x), z])


def _tip_target(config: RobotConfig, d_f_m: float) -> np.ndarray:
    """Tip position [m] at distance d_f_m along the normal above the target spot (the tissue
    plane is horizontal in the layout, so the spot's world xy is the target's)."""
    xy = config.target_xy
    plane = layout.default_tissue_plane()
    return np.array([xy[0], xy[1], plane.origin_m[2]]) + d_f_m * plane.normal


@lru_cache(maxsize=16)
def _home_and_range_cached(config: RobotConfig) -> tuple[tuple[float, ...], float, float]:
    ik = _IK(config)
    r_des = _beam_rotation()
    q_home, ok = ik.solve(np.clip(_READY_Q, ik.lo, ik.hi), _tip_target(config, config.home_focus_distance_m), r_des, _READY_Q)
    if not ok:
        raise UnreachableError(f"home d_f={config.home_focus_distance_m} m over {config.target_xy.tolist()} is unreachable")
    v_axis = np.array([0.0, 0.0, config.max_speed_m_per_s, 0.0, 0.0, 0.0])

    def ok_at(q: np.ndarray) -> bool:
        # Away from singularities (no IK damping), and the fastest allowed motion along the
        # beam needs at most _JOINT_SPEED_FRACTION of every joint's velocity limit.
        jac = ik.jacobian(q)
        if np.sqrt(max(np.linalg.det(jac @ jac.T), 0.0)) < ik.w0:
            return False
        qdot = np.linalg.lstsq(jac, v_axis, rcond=None)[0]
        return bool(np.all(np.abs(qdot) <= _JOINT_SPEED_FRACTION * ik.vlim))

    def sweep(direction: float, limit: float) -> float:
        q = q_home.copy()
        d = config.home_focus_distance_m
        step = 0.002
        last = d
        while (limit - d) * direction > 1e-12:
            d_next = d + direction * step
            if (limit - d_next) * direction < 0:
                d_next = limit
            q_next, conv = ik.solve(q, _tip_target(config, d_next), r_des, q_home)
            inside = np.all(q_next > ik.lo + 1e-9) and np.all(q_next < ik.hi - 1e-9)
            if not (conv and inside and ok_at(q_next)):
                break
            q, d, last = q_next, d_next, d_next
        return last

    d_min = sweep(-1.0, config.min_clearance_m)
    d_max = sweep(+1.0, 1.5)
    return tuple(float(v) for v in q_home), d_min, d_max


def _trapezoid_advance(e: float, u: float, a: float, vmax: float, tau: float) -> tuple[float, float]:
    """State after ``tau`` of the time-optimal rest-to-rest-style move over distance ``e`` >= 0
    starting at speed ``u`` (positive toward the goal), with |v| <= vmax and |acc| <= a.

    Returns (distance travelled toward the goal, speed).  When the goal cannot be met without
    overshoot (u^2 / 2a > e) or the motion points away from it (u < 0), the move brakes
    (accelerates toward the goal) at ``a`` for this period and is replanned at the next one.
    """
    if u < 0.0 or u * u > 2.0 * a * e + 1e-15:
        if u > 0.0:  # overshoot unavoidable: brake to rest
            t_stop = u / a
            if tau >= t_stop:
                return u * u / (2.0 * a), 0.0
            return u * tau - 0.5 * a * tau * tau, u - a * tau
        u_new = min(u + a * tau, vmax)
        return 0.5 * (u + u_new) * tau, u_new
    # Accelerate to the peak speed, cruise, decelerate to rest at the goal.
    v_peak = min(vmax, math.sqrt(a * e + 0.5 * u * u))
    t1 = max(v_peak - u, 0.0) / a
    d1 = 0.5 * (u + v_peak) * t1
    d3 = v_peak * v_peak / (2.0 * a)
    t2 = max(e - d1 - d3, 0.0) / v_peak if v_peak > 0.0 else 0.0
    t3 = v_peak / a
    if tau <= t1:
        return u * tau + 0.5 * a * tau * tau, u + a * tau
    if tau <= t1 + t2:
        return d1 + v_peak * (tau - t1), v_peak
    if tau < t1 + t2 + t3:
        s = tau - t1 - t2
        return d1 + v_peak * t2 + v_peak * s - 0.5 * a * s * s, v_peak - a * s
    return e, 0.0


trapezoid_advance = _trapezoid_advance  # public: the kinematic arm surrogate follows the same profile


# ----------------------------------------------------------------------------------------------
# The twin


class PandaTwin:
    """MuJoCo Panda holding the fibre, Cartesian-controlled along the beam axis.

    ``command_focus_distance`` sets the target d_f; ``step`` advances physics; the pose that
    reaches the optics is the measured one (``fibre_tip_pose``, ``focus_distance_m``).
    """

    def __init__(self, config: RobotConfig = RobotConfig()) -> None:
        import mujoco

        if not isinstance(config, RobotConfig):
            raise ParameterError("config", config, "a RobotConfig")
        self._mj = mujoco
        self.config = config
        q_home, d_min, d_max = _home_and_range_cached(config)
        self._q_home = np.array(q_home)
        self.focus_range_m: tuple[float, float] = (d_min, d_max)
        self.model = load_model(config)
        self.data = mujoco.MjData(self.model)
        self._ik = _IK(config)
        self._r_des = _beam_rotation()
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "fibre_tip")
        self._cam = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "thermal_camera")
        plane_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tissue_plane")
        self._key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self._seg_steps = int(round(config.ik_period_s / config.timestep_s))
        self._plane_z = float(_tip_target(config, 0.0)[2])
        self._normal = layout.default_tissue_plane().normal.copy()
        self._null_gain = config.nullspace_gain_per_s * config.ik_period_s
        self._kv = self.model.actuator_gainprm[7:14, 0].copy()
        self._damping = self.model.dof_damping[:7].copy()
        self._pin = self._ik.pin
        # A copy of the Pinocchio model without gravity: rnea then gives the inertial and
        # Coriolis torque only (MuJoCo's gravcomp handles gravity).
        self._pin_model = self._ik.model.copy()
        self._pin_model.gravity.linear[:] = 0.0
        self._pin_data = self._pin_model.createData()
        mujoco.mj_forward(self.model, self.data)
        self.tissue_plane = layout.TissuePlane(
            self.data.site_xpos[plane_site].copy(), self.data.site_xmat[plane_site].reshape(3, 3).copy()
        )
        self.reset()

    # -- state ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the `home` keyframe: fibre vertical over the target at home_focus_distance_m."""
        mj = self._mj
        mj.mj_resetDataKeyframe(self.model, self.data, self._key)
        mj.mj_forward(self.model, self.data)
        self._x = float(self.config.home_focus_distance_m)  # profile position (d_f reference) [m]
        self._v = 0.0  # profile velocity [m/s]
        self._target = self._x
        self._q_des = self._q_home.copy()
        self._qdot_des = np.zeros(7)
        self._seg_left = 0
        self._saturations = 0
        # Lateral reference of the beam's spot (world x, y): position, velocity, and the streamed
        # command (point and path velocity); at rest over the configured target.
        self._xy = self.config.target_xy.copy()
        self._vxy = np.zeros(2)
        self._xy_cmd = self._xy.copy()
        self._vxy_cmd = np.zeros(2)
        self._spot = np.array([self._xy[0], self._xy[1], self._plane_z])
        self.lateral_limited_periods = 0

    @property
    def time_s(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def focus_target_m(self) -> float:
        """The d_f the profile is heading for [m] (the last accepted command)."""
        return self._target

    @property
    def focus_reference_m(self) -> float:
        """The d_f of the speed/acceleration-limited reference at the current segment [m]."""
        return self._x

    # -- commands ------------------------------------------------------------------------------
    def command_focus_distance(self, d_f_m: float) -> FocusCommand:
        """Set the d_f the fibre moves to [m], within the reachable range (see ``focus_range_m``).

        Outside the range the command is clipped and flagged (``on_unreachable="saturate"``) or
        rejected with :class:`UnreachableError` (``"raise"``), never silently followed.
        """
        d = check.finite("d_f_m", d_f_m, "m")
        lo, hi = self.focus_range_m
        accepted = min(max(d, lo), hi)
        saturated = accepted != d
        if saturated and self.config.on_unreachable == "raise":
            raise UnreachableError(f"d_f={d:g} m is outside the reachable range [{lo:g}, {hi:g}] m")
        self._target = accepted
        self._saturations += int(saturated)
        return FocusCommand(requested_m=d, accepted_m=accepted, saturated=saturated)

    def command_tip_xy(self, xy_m: Any, velocity_m_per_s: Any = (0.0, 0.0)) -> LateralCommand:
        """Set where the beam's spot should be (world x, y) [m] at the end of the next IK period,
        moving at ``velocity_m_per_s`` (the path's velocity there; (0, 0) for a point to stop at).

        The fibre stays vertical: the tip moves over the point at the current d_f.  The lateral
        reference follows with the same Cartesian limits as the axis, applied to the lateral path
        (|v| <= max_speed, |dv/dt| <= max_accel in the plane; the axial profile keeps its own):
        per period, v = v_path + e_hat min(|e|/T, sqrt(a |e|)) with e the point's distance
        beyond where the path velocity alone leads, limited in speed and acceleration.  A
        command sampled from a path within the limits is followed exactly (chord by chord); a
        jump is approached at the limits and braked in time (the sqrt term brakes at half the
        limit, so the first-order hold of the reference stops on the point without ringing).
        ``lateral_limited_periods`` counts the periods where a limit acted.  Points beyond the
        specimen's top face are clipped onto it and flagged (``on_unreachable="raise"``:
        UnreachableError, state unchanged).
        """
        xy = check.array("xy_m", xy_m, (2,), unit="m")
        vel = check.array("velocity_m_per_s", velocity_m_per_s, (2,), unit="m/s")
        if float(np.hypot(*vel)) > self.config.max_speed_m_per_s * (1.0 + 1e-9):
            raise ParameterError("velocity_m_per_s", vel.tolist(),
                                 f"|v| <= max_speed_m_per_s = {self.config.max_speed_m_per_s:g} [m/s]")
        centre = np.array(layout.SPECIMEN_CENTRE_M[:2])
        half = np.array(layout.SPECIMEN_SIZE_M[:2]) / 2
        accepted = np.clip(xy, centre - half, centre + half)
        saturated = bool(np.any(accepted != xy))
        if saturated and self.config.on_unreachable == "raise":
            raise UnreachableError(f"tip xy {xy.tolist()} m is beyond the specimen's top face")
        self._xy_cmd = accepted
        self._vxy_cmd = vel
        return LateralCommand((float(xy[0]), float(xy[1])), (float(accepted[0]), float(accepted[1])),
                              (float(vel[0]), float(vel[1])), saturated)

    @property
    def tip_xy_reference_m(self) -> np.ndarray:
        """The lateral reference (world x, y) [m] of the current segment's end."""
        return self._xy.copy()

    @property
    def tip_xy_velocity_m_per_s(self) -> np.ndarray:
        """The lateral reference velocity [m/s] of the current segment."""
        return self._vxy.copy()

    def _advance_lateral(self, period: float) -> None:
        a, vmax = self.config.max_accel_m_per_s2, self.config.max_speed_m_per_s
        # ndarray.any, not np.any: the same test without the dispatch (this runs every segment)
        if not (self._vxy.any() or self._vxy_cmd.any() or (self._xy_cmd != self._xy).any()):
            return  # at rest on the command: keep the reference bit for bit
        e = self._xy_cmd - self._xy - self._vxy_cmd * period
        dist = float(np.hypot(*e))
        v_des = self._vxy_cmd.copy()
        if dist > 0.0:
            v_des += e / dist * min(dist / period, math.sqrt(a * dist))
        dv = v_des - self._vxy
        limited = False
        n_dv = float(np.hypot(*dv))
        if n_dv > a * period * (1.0 + 1e-12):
            dv *= a * period / n_dv
            limited = True
        v_new = self._vxy + dv
        speed = float(np.hypot(*v_new))
        if speed > vmax * (1.0 + 1e-12):
            v_new *= vmax / speed
            limited = True
        self.lateral_limited_periods += int(limited)
        self._xy = self._xy + v_new * period
        self._vxy = v_new
        if not limited and not np.any(self._vxy_cmd) and float(np.hypot(*(self._xy_cmd - self._xy))) < 1e-12:
            self._xy = self._xy_cmd.copy()
            self._vxy = np.zeros(2)
        self._spot = np.array([self._xy[0], self._xy[1], self._plane_z])

    def step(self, duration_s: float) -> None:
        """Advance physics by ``duration_s`` (a multiple of the timestep) [s]."""
        dur = check.non_negative("duration_s", duration_s, "s")
        dt = self.config.timestep_s
        n = int(round(dur / dt))
        if abs(n * dt - dur) > 1e-9 * max(1.0, dur):
            raise ParameterError("duration_s", duration_s, f"a multiple of timestep_s={dt:g} [s]")
        mj = self._mj
        while n > 0:
            if self._seg_left == 0:
                self._start_segment()
            k = min(n, self._seg_left)
            mj.mj_step(self.model, self.data, nstep=k)
            n -= k
            self._seg_left -= k

    def _advance_profile(self, period: float) -> None:
        """Advance the d_f reference by ``period`` along the time-optimal trapezoidal profile
        from its current state to rest at the target (replanned each period, so a new command
        takes effect at the next period)."""
        e = self._target - self._x
        sign = 1.0 if e >= 0.0 else -1.0
        dist, u = _trapezoid_advance(
            abs(e), sign * self._v, self.config.max_accel_m_per_s2, self.config.max_speed_m_per_s, period
        )
        self._x += sign * dist
        self._v = sign * u
        if self._v == 0.0 and abs(self._target - self._x) < 1e-12:
            self._x = self._target

    def _start_segment(self) -> None:
        """Next IK target at the segment's end; the servos interpolate to it over the segment."""
        period = self.config.ik_period_s
        self._advance_profile(period)
        self._advance_lateral(period)
        p_des = self._spot + self._x * self._normal
        q_prev = self._q_des
        # One Newton step per segment from the last solution: its residual is second order in the
        # 3 mm step and is corrected at the next segment, so it never accumulates.
        q, _, _ = self._ik.step(q_prev, p_des, self._r_des, self._q_home, self._null_gain)
        qdot = (q - q_prev) / period
        qddot = (qdot - self._qdot_des) / period
        self._q_des, self._qdot_des = q, qdot
        act = self.data.act[:7]
        self.data.ctrl[:7] = (q - act) / period
        # Feedforward torque: the joint's own damping and the inertial and Coriolis torque of the
        # reference motion (gravity is compensated by gravcomp), passed through the damper.
        tau = self._pin.rnea(self._pin_model, self._pin_data, q, qdot, qddot)
        tau += self._damping * qdot + self.config.armature_kg_m2 * qddot
        self.data.ctrl[7:14] = qdot + tau / self._kv
        self._seg_left = self._seg_steps

    # -- measurements --------------------------------------------------------------------------
    def fibre_tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured fibre-tip pose in the world: (position [m] (3,), rotation (3, 3)); the
        rotation's third column is the beam axis."""
        return self.data.site_xpos[self._site].copy(), self.data.site_xmat[self._site].reshape(3, 3).copy()

    def focus_distance_m(self) -> float:
        """Measured d_f [m]: distance from the tip along the beam axis to the tissue plane."""
        p, r = self.fibre_tip_pose()
        n = self.tissue_plane.normal
        cos = -float(n @ r[:, 2])
        if cos <= 1e-6:
            return float("inf")
        return float(n @ (p - self.tissue_plane.origin_m)) / cos

    def spot_position_m(self) -> np.ndarray:
        """Where the beam axis meets the tissue plane (world) [m]."""
        p, r = self.fibre_tip_pose()
        return p + self.focus_distance_m() * r[:, 2]

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Pose of `thermal_camera` from MuJoCo: (position [m], rotation), MuJoCo convention."""
        return self.data.cam_xpos[self._cam].copy(), self.data.cam_xmat[self._cam].reshape(3, 3).copy()

    @property
    def home_posture(self) -> np.ndarray:
        """Joint angles of the `home` keyframe [rad]."""
        return self._q_home.copy()
