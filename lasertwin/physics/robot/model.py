"""The Panda's model files: paths of models/ (shipped as ``lasertwin.models``), the
example-robot-data URDF, the fibre holder, the robot as a MuJoCo spec and as a Pinocchio model.

* URDF, meshes, joint limits, effort and velocity limits: example-robot-data's ``panda.urdf``
  (franka_description), collision STL meshes only (MuJoCo cannot read the DAE visuals).
* Fibre holder: a 10 mm radius aluminium tube gripped by the fingers, tip 0.18 m from the flange
  (models/panda_laser/fibre_holder.xml; our design, the paper gives none).
"""

from __future__ import annotations

import importlib.metadata
import re
from functools import lru_cache
from pathlib import Path

import numpy as np

from .config import RobotConfig

__all__ = [
    "MODELS_DIR",
    "SCENE_PATH",
    "HOLDER_PATH",
    "ARM_JOINTS",
    "FINGER_JOINTS",
    "HOLDER_GRIP_M",
    "panda_urdf_path",
    "panda_urdf_text",
    "robot_spec",
    "build_pinocchio_model",
    "cached_pinocchio_model",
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
#: Fingers closed on the holder tube: each finger joint equals the tube radius [m].
HOLDER_GRIP_M = 0.01


def panda_urdf_path() -> Path:
    """The Panda URDF of the installed example-robot-data distribution."""
    dist = importlib.metadata.distribution("example-robot-data")
    path = Path(str(dist.locate_file(f"{_ROBOT_DATA}/urdf/panda.urdf")))
    if not path.is_file():
        raise FileNotFoundError(f"panda.urdf not found in example-robot-data at {path}")
    return path


def panda_urdf_text() -> str:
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


def robot_spec(config: RobotConfig):
    """The Panda from the URDF: fingers welded closed on the holder tube, arm joints with
    armature and damping."""
    import mujoco

    robot = mujoco.MjSpec.from_string(panda_urdf_text())
    for name in FINGER_JOINTS:
        robot.delete(robot.joint(name))
    # Fingers closed on the tube: the left finger moves along +y, the right along -y.
    for body, sign in (("panda_leftfinger", 1.0), ("panda_rightfinger", -1.0)):
        b = robot.body(body)
        b.pos = np.asarray(b.pos) + np.array([0.0, sign * HOLDER_GRIP_M, 0.0])
    for name in ARM_JOINTS:
        j = robot.joint(name)
        j.armature = config.armature_kg_m2
        j.damping = [config.joint_damping_n_m_s_per_rad, 0.0, 0.0]  # linear term only
    return robot


def build_pinocchio_model():
    """Pinocchio model of the same URDF: the 7 arm joints (fingers locked closed on the holder),
    the holder's inertia on joint 7, and a `fibre_tip` frame placed as the MuJoCo site (a copy:
    the caller may change it)."""
    return cached_pinocchio_model().copy()


@lru_cache(maxsize=1)
def cached_pinocchio_model():
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(panda_urdf_path()))
    q_ref = pin.neutral(full)
    lock = []
    for name in FINGER_JOINTS:
        jid = full.getJointId(name)
        lock.append(jid)
        q_ref[full.joints[jid].idx_q] = HOLDER_GRIP_M
    model = pin.buildReducedModel(full, lock, q_ref)
    hand = model.frames[model.getFrameId("panda_hand")]
    pos, rot = _tip_in_hand()
    placement = hand.placement * pin.SE3(rot, pos)
    model.addFrame(pin.Frame("fibre_tip", hand.parentJoint, model.getFrameId("panda_hand"), placement, pin.FrameType.OP_FRAME))
    mass, com, inertia = _holder_inertia()
    model.appendBodyToJoint(hand.parentJoint, pin.Inertia(mass, com, inertia), hand.placement)
    return model
