"""Geometry of the bench: where the robot, the specimen and the thermal camera stand.

One place for the poses that the MuJoCo scene, the solver's tissue plane and the camera model all
share.  World frame: the Panda's base at the origin, z up, the table top at z = 0.

Frames used across the package:

* **specimen frame**: origin at the centre of the specimen's top face (the tissue plane), x and y
  along the block's edges, z the outward normal (up).  The solver's lateral coordinates are the
  specimen x, y; its depth coordinate is -z.  At the default layout the specimen frame is the world
  frame translated (no rotation).
* **camera frame** (MuJoCo convention): x right, y up in the image, the camera looks along -z.

The camera mount is not given in the paper; Fig. 2 shows the camera beside the fibre, looking down
at the specimen at an angle.  We put it 0.35 m from the spot, 40 degrees from the vertical, on the
side opposite the robot's elbow, so that the arm never occludes the spot.  At 0.35 m the A655sc's
standard 25 degree lens (f = 24.6 mm) sees about 0.24 mm per pixel at the spot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = [
    "SPECIMEN_CENTRE_M",
    "SPECIMEN_SIZE_M",
    "TABLE_TOP_Z_M",
    "CAMERA_DISTANCE_M",
    "CAMERA_TILT_RAD",
    "TissuePlane",
    "Layout",
    "default_tissue_plane",
    "camera_pose",
    "look_at",
]

TABLE_TOP_Z_M = 0.0
#: Specimen block (x, y, depth) in [m]: an 80 mm x 80 mm, 20 mm deep block, large enough that a
#: 15 mm spot heated for 90 s (thermal diffusion length ~4 mm) never feels the sides or bottom.
SPECIMEN_SIZE_M = (0.08, 0.08, 0.02)
#: Centre of the specimen's top face in the world frame [m]: 0.5 m in front of the Panda's base,
#: inside its dexterous workspace with the hand pointing down.
SPECIMEN_CENTRE_M = (0.5, 0.0, TABLE_TOP_Z_M + SPECIMEN_SIZE_M[2])
#: Distance from the camera's optical centre to the specimen centre [m].
CAMERA_DISTANCE_M = 0.35
#: Angle between the camera's optical axis and the vertical [rad].
CAMERA_TILT_RAD = float(np.deg2rad(40.0))


@dataclass(frozen=True)
class TissuePlane:
    """The tissue surface: a plane through ``origin_m`` whose frame is ``rotation``.

    ``rotation`` holds the specimen frame's axes as columns in world coordinates; its third column
    is the outward surface normal.  Points in specimen coordinates map to the world as
    ``origin_m + rotation @ p``.
    """

    origin_m: np.ndarray
    rotation: np.ndarray

    def __post_init__(self) -> None:
        origin = np.asarray(self.origin_m, dtype=np.float64).reshape(3)
        rot = np.asarray(self.rotation, dtype=np.float64).reshape(3, 3)
        if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
            from lasertwin.exceptions import ParameterError

            raise ParameterError("rotation", rot.tolist(), "a proper rotation matrix (R^T R = I, det +1)")
        object.__setattr__(self, "origin_m", origin)
        object.__setattr__(self, "rotation", rot)

    @property
    def normal(self) -> np.ndarray:
        """Outward unit normal of the surface, world frame."""
        return self.rotation[:, 2]

    def to_specimen(self, points_world_m: np.ndarray) -> np.ndarray:
        """World points (..., 3) [m] to specimen coordinates (..., 3) [m]."""
        return (np.asarray(points_world_m) - self.origin_m) @ self.rotation

    def to_world(self, points_specimen_m: np.ndarray) -> np.ndarray:
        """Specimen points (..., 3) [m] to world coordinates (..., 3) [m]."""
        return np.asarray(points_specimen_m) @ self.rotation.T + self.origin_m


def default_tissue_plane() -> TissuePlane:
    """The top face of the default specimen."""
    return TissuePlane(np.array(SPECIMEN_CENTRE_M), np.eye(3))


def look_at(eye_m: np.ndarray, target_m: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """Rotation (columns: camera x, y, z in world) of a MuJoCo-convention camera at ``eye_m``
    looking at ``target_m`` (the camera looks along its -z, y is up in the image)."""
    eye = np.asarray(eye_m, dtype=np.float64)
    fwd = np.asarray(target_m, dtype=np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    z = -fwd
    x = np.cross(np.asarray(up, dtype=np.float64), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def camera_pose(
    distance_m: float = CAMERA_DISTANCE_M, tilt_rad: float = CAMERA_TILT_RAD,
    target_m: tuple[float, float, float] = SPECIMEN_CENTRE_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Thermal-camera pose: (position [m], rotation) in the world, MuJoCo convention.

    The camera sits in the y < 0 half-space (beside the fibre, off the arm's plane x-z) and looks
    at ``target_m`` (default: the default specimen's centre).
    """
    target = np.array(target_m, dtype=np.float64)
    eye = target + distance_m * np.array([0.0, -np.sin(tilt_rad), np.cos(tilt_rad)])
    return eye, look_at(eye, target)


@dataclass(frozen=True)
class Layout:
    """Where the specimen and the camera stand relative to the arm's base (one rig's layout).

    The defaults are the module's constants.  A specimen placed lower (a lower table) or further
    from the base changes the range of d_f the arm can reach: the arm's reach is found from the
    layout (:func:`lasertwin.physics.robot.ik.home_and_range`), so it follows.  The specimen's
    size stays :data:`SPECIMEN_SIZE_M`; its top face stays horizontal.

    Attributes:
        specimen_centre_m: centre of the specimen's top face, world frame (x, y, z) [m].
        camera_distance_m: camera's optical centre to the specimen centre [m].
        camera_tilt_rad: angle of the camera's optical axis from the vertical [rad].
    """

    specimen_centre_m: tuple[float, float, float] = SPECIMEN_CENTRE_M
    camera_distance_m: float = CAMERA_DISTANCE_M
    camera_tilt_rad: float = CAMERA_TILT_RAD

    def __post_init__(self) -> None:
        c = check.array("specimen_centre_m", self.specimen_centre_m, (3,), unit="m")
        if not (0.2 <= float(np.hypot(c[0], c[1])) <= 0.85 and -0.6 <= c[2] <= 0.5):
            raise ParameterError("specimen_centre_m", c.tolist(),
                                 "0.2 <= hypot(x, y) <= 0.85 m from the arm's base and -0.6 <= z <= 0.5 m")
        object.__setattr__(self, "specimen_centre_m", (float(c[0]), float(c[1]), float(c[2])))
        object.__setattr__(self, "camera_distance_m", check.in_range("camera_distance_m", self.camera_distance_m, 0.05, 2.0, "m"))
        object.__setattr__(self, "camera_tilt_rad", check.in_range("camera_tilt_rad", self.camera_tilt_rad, 0.0, 1.4, "rad"))

    def tissue_plane(self) -> TissuePlane:
        """The specimen's top face (horizontal, through :attr:`specimen_centre_m`)."""
        return TissuePlane(np.array(self.specimen_centre_m), np.eye(3))

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera's pose (:func:`camera_pose` at this layout's distance, tilt and specimen)."""
        return camera_pose(self.camera_distance_m, self.camera_tilt_rad, self.specimen_centre_m)
