"""The bench as a MuJoCo spec: scene.xml with the Panda (URDF), the fibre holder on its hand,
the specimen and camera at their layout poses, the joint servos and the `home` keyframe.

* Armature 0.1 kg m^2 and damping 1 N m s/rad per arm joint: mujoco_menagerie's
  franka_emika_panda (the URDF's damping 0.003 is a placeholder).
* Servo bandwidth 20 Hz, damping ratio 1: a stiff position-controlled arm; gains are set per joint
  from the joint-space inertia at the home posture, kp = (2 pi f)^2 M_ii, kv = 2 zeta (2 pi f) M_ii.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lasertwin.physics import layout
from lasertwin.exceptions import ParameterError
from .config import RobotConfig
from .ik import home_and_range
from .model import ARM_JOINTS, HOLDER_PATH, MODELS_DIR, SCENE_PATH, robot_spec

__all__ = ["build_spec", "load_model", "scene_paths"]

#: Franka joint torque [N m] and velocity [rad/s] limits (Franka documentation; the URDF agrees).
_EFFORT_N_M = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
_VMAX_RAD_PER_S = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)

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
    if not config.contacts:  # RobotConfig.contacts: a trial never touches anything
        scene.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)

    # Bench poses from the layout (single source).
    size = np.array(layout.SPECIMEN_SIZE_M)
    centre = np.array(config.layout.specimen_centre_m)
    spec_body = scene.body("specimen")
    spec_body.pos = centre - np.array([0.0, 0.0, size[2] / 2])
    scene.geom("specimen").size = size / 2
    scene.site("tissue_plane").pos = np.array([0.0, 0.0, size[2] / 2])
    if centre[2] - size[2] < layout.TABLE_TOP_Z_M - 1e-9:
        # a specimen below the arm's table stands on a lower one beyond it: the arm's table ends
        # 10 mm short of the specimen's near edge
        table = scene.geom("table")
        lo_x = float(table.pos[0] - table.size[0])
        hi_x = max(lo_x + 0.1, float(centre[0] - size[0] / 2 - 0.01))
        table.size = [(hi_x - lo_x) / 2, table.size[1], table.size[2]]
        table.pos = [(hi_x + lo_x) / 2, table.pos[1], table.pos[2]]
    cam_pos, cam_rot = config.layout.camera_pose()
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(cam_rot).ravel())
    mount = scene.body("thermal_camera_mount")
    mount.pos, mount.quat = cam_pos, quat
    housing = cam_pos + cam_rot @ np.asarray(scene.geom("camera_housing").pos)
    post = scene.worldbody.add_geom()
    post.name, post.type, post.size = "camera_post", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.008, 0.0, 0.0]
    post.fromto = [housing[0], housing[1], min(layout.TABLE_TOP_Z_M, float(centre[2] - size[2])), housing[0], housing[1], housing[2]]
    visual = scene.find_default("bench_visual").geom
    post.contype, post.conaffinity, post.group, post.rgba = visual.contype, visual.conaffinity, visual.group, [0.6, 0.6, 0.6, 1]

    robot = robot_spec(config)
    scene.attach(robot, prefix=_PREFIXES[0], site=scene.site("robot_mount"))
    holder = mujoco.MjSpec.from_file(str(HOLDER_PATH))
    frame = scene.body(_PREFIXES[0] + "panda_hand").add_frame()
    holder_body = frame.attach_body(holder.body("fibre_holder"), _PREFIXES[1], "")
    holder_body.gravcomp = 1.0
    _strip_prefix(scene)

    _style_robot_geoms(scene)
    q_home = np.array(home_and_range(config)[0])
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

