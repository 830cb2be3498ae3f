"""The bench as static Rerun geometry: the Panda's links from its MuJoCo model (meshes and
primitives, logged once), the body poses of a joint configuration (forward kinematics on a
scratch ``MjData``), and the poses of the model's tissue plane and thermal camera."""

from __future__ import annotations

import warnings
from typing import Any, Callable, Sequence

import numpy as np

from lasertwin.physics import layout

__all__ = ["robot_static", "scratch_data", "arm_qpos_addresses", "model_poses", "default_robot_model",
           "body_poses"]


def _name(model: Any, kind: Any, i: int) -> str:
    import mujoco

    return mujoco.mj_id2name(model, kind, i) or ""


def _mesh_arrays(model: Any, mesh_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    va, vn = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    fa, fn = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    verts = np.asarray(model.mesh_vert[va : va + vn], dtype=np.float32)
    faces = np.asarray(model.mesh_face[fa : fa + fn], dtype=np.uint32)
    # Smooth vertex normals (area-weighted face normals) so that the viewer shades the links.
    tri = verts[faces].astype(np.float64)
    fnorm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros((vn, 3))
    for k in range(3):
        np.add.at(normals, faces[:, k], fnorm)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 0, normals / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0])
    return verts, faces, normals.astype(np.float32)


def _geom_colour(model: Any, g: int) -> np.ndarray:
    rgba = np.asarray(model.geom_rgba[g], dtype=float)
    mat = int(model.geom_matid[g])
    if mat >= 0:
        rgba = np.asarray(model.mat_rgba[mat], dtype=float)
    return np.clip(np.rint(rgba * 255.0), 0, 255).astype(np.uint8)


def robot_static(log: Callable[[str, Any], None], model: Any, skip_geoms: Sequence[str]) -> list[tuple[int, str]]:
    """Call ``log(entity_path, archetype)`` once per visible geom and per body welded to the world
    (static data); return the (body id, entity path) of every body that carries geometry and moves."""
    import mujoco
    import rerun as rr

    # A collision geom and its visual copy share body, shape and pose: draw one of them, the one
    # in the lowest group (MuJoCo's convention puts collision geoms in group 3).
    chosen: dict[tuple, int] = {}
    for g in range(model.ngeom):
        gtype = int(model.geom_type[g])
        b = int(model.geom_bodyid[g])
        gname = _name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        bname = _name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        if gtype in (int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_HFIELD)) or _geom_colour(model, g)[3] == 0:
            continue
        if gname in skip_geoms or bname in skip_geoms:
            continue
        key = (b, gtype, int(model.geom_dataid[g]), *np.round(model.geom_size[g], 9), *np.round(model.geom_pos[g], 9),
               *np.round(model.geom_quat[g], 9))
        if key not in chosen or int(model.geom_group[g]) < int(model.geom_group[chosen[key]]):
            chosen[key] = g
    bodies: dict[int, str] = {}
    for g in sorted(chosen.values()):
        gtype = int(model.geom_type[g])
        b = int(model.geom_bodyid[g])
        bname = "fixtures" if b == 0 else (_name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body_{b}")
        rgba = _geom_colour(model, g)
        body_path = "world/robot/" + rr.escape_entity_path_part(bname)
        path = f"{body_path}/geom_{g}"
        q = model.geom_quat[g]
        size = np.asarray(model.geom_size[g], dtype=float)
        if gtype == int(mujoco.mjtGeom.mjGEOM_MESH):
            verts, faces, normals = _mesh_arrays(model, int(model.geom_dataid[g]))
            archetype = rr.Mesh3D(vertex_positions=verts, triangle_indices=faces, vertex_normals=normals, albedo_factor=rgba)
        elif gtype == int(mujoco.mjtGeom.mjGEOM_BOX):
            archetype = rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
        elif gtype == int(mujoco.mjtGeom.mjGEOM_SPHERE):
            archetype = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[rgba], fill_mode="solid")
        elif gtype == int(mujoco.mjtGeom.mjGEOM_ELLIPSOID):
            archetype = rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
        elif gtype == int(mujoco.mjtGeom.mjGEOM_CYLINDER):
            archetype = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba], fill_mode="solid")
        elif gtype == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
            archetype = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=[rgba])
        else:
            continue
        log(path, rr.Transform3D(translation=model.geom_pos[g], quaternion=[q[1], q[2], q[3], q[0]]))
        log(path, archetype)
        bodies[b] = body_path
    moving = []
    data = scratch_data(model)
    mujoco.mj_kinematics(model, data)
    for b, path in sorted(bodies.items()):
        if int(model.body_weldid[b]) == 0:  # welded to the world: one static pose
            q = data.xquat[b]
            log(path, rr.Transform3D(translation=data.xpos[b], quaternion=[q[1], q[2], q[3], q[0]]))
        else:
            moving.append((b, path))
    return moving


def scratch_data(model: Any) -> Any:
    """A fresh ``MjData`` at the model's reference pose ``qpos0``."""
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    return data


def arm_qpos_addresses(model: Any) -> np.ndarray:
    """qpos addresses of the 7 arm joints: panda_joint1..7 if the model names them, else the
    first 7 hinge/slide joints."""
    import mujoco

    adr = []
    for i in range(1, 8):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"panda_joint{i}")
        if j < 0:
            break
        adr.append(int(model.jnt_qposadr[j]))
    if len(adr) == 7:
        return np.array(adr)
    scalar = [int(model.jnt_qposadr[j]) for j in range(model.njnt)
              if int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))]
    return np.array(scalar[:7])


def body_poses(model: Any, data: Any, qadr: np.ndarray, q: np.ndarray, bodies: list[tuple[int, str]]) -> list:
    """(translation [m], quaternion xyzw) of each moving body at arm joint angles ``q`` [rad]."""
    import mujoco

    data.qpos[qadr] = q
    mujoco.mj_kinematics(model, data)
    return [(data.xpos[b].copy(), data.xquat[b][[1, 2, 3, 0]].copy()) for b, _ in bodies]


def model_poses(model: Any) -> tuple[Any, Any]:
    """(tissue plane, (camera position, rotation)) from the model's `tissue_plane` site and
    `thermal_camera` camera, when it has them (None otherwise)."""
    import mujoco

    data = scratch_data(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)
    plane = cam = None
    s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tissue_plane")
    if s >= 0:
        plane = layout.TissuePlane(data.site_xpos[s].copy(), data.site_xmat[s].reshape(3, 3).copy())
    c = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "thermal_camera")
    if c >= 0:
        cam = (data.cam_xpos[c].copy(), data.cam_xmat[c].reshape(3, 3).copy())
    return plane, cam


def default_robot_model(config: Any) -> Any:
    """The MuJoCo model of ``config.bench.robot`` (None, with a warning saying why, if it does not load)."""
    try:
        from lasertwin.physics.robot import RobotConfig, load_model

        robot_cfg = getattr(getattr(config, "bench", config), "robot", None)
        return load_model(robot_cfg if isinstance(robot_cfg, RobotConfig) else RobotConfig())
    except Exception as err:  # the robot is optional in a picture; say why it is missing
        warnings.warn(f"lasertwin.apps.viz: no robot in the recording (the MuJoCo model did not load: {err})", stacklevel=3)
        return None
