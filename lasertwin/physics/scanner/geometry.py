"""Where the scanned beam goes: the deflected beam's pose from the tip pose and the two mirror
angles, the spot's offset on the specimen plane, and the inverse map a scan head's calibration
applies (desired offsets -> mirror angle references).

The unfolded two-mirror model.  A mirror turned by theta about an axis lying in its surface
composes with its nominal (fold) reflection into a rotation by 2 theta about that axis, for any
incoming direction (two reflections in planes meeting along a line at angle theta make the
rotation by 2 theta about that line).  With each fold removed, the beam leaving the tip along
its z axis is therefore turned rigidly, first about the line through the X pivot (at
``x_mirror_position_m`` on the tip's z axis) parallel to the tip's y axis, by 2 theta_x (positive:
towards the tip's +x), then about the line through the Y pivot parallel to the tip's x axis, by
2 theta_y (positive: towards +y).  A rigid motion keeps the distance along the beam, so the
deflected beam is a pose: the image of the tip under both rotations (a virtual tip, at the same
optical path length from the tissue as the real one) with the turned axis as its z column.  The
existing footprint from a pose (:meth:`lasertwin.physics.optics.GaussianBeam.footprint`) then
gives the spot with everything it handles: the longer path (larger spot), the tilt (ellipse,
cos theta, Fresnel).  Zero angles give the tip pose itself, bit for bit.

At normal incidence on a plane at working distance L from the tip, the spot moves by
(L - z_x) tan(2 theta_x) along the tip's x and (L' - z_y) tan(2 theta_y) along y, with L' the
path length to the Y mirror's rotated line (closed forms the tests check).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .config import ScannerConfig

__all__ = ["deflected_poses", "deflected_pose", "spot_centres_m", "mirror_angles_rad"]

_NEWTON_STEPS = 60
_MAX_NEWTON_STEP_RAD = 0.05
_NEWTON_TOLERANCE_M = 1e-12
_JACOBIAN_STEP_RAD = 1e-7


def deflected_poses(tip_position_m: np.ndarray, tip_rotation: np.ndarray, angle_x_rad: Any, angle_y_rad: Any,
                    config: ScannerConfig) -> tuple[np.ndarray, np.ndarray]:
    """The deflected beam's poses for mechanical angles ``angle_x_rad``, ``angle_y_rad`` (arrays of
    one shape (n,)) [rad]: (virtual tip positions (n, 3) [m], rotations (n, 3, 3)), world frame
    (module docstring)."""
    ax = 2.0 * np.asarray(angle_x_rad, dtype=np.float64).reshape(-1)
    ay = 2.0 * np.asarray(angle_y_rad, dtype=np.float64).reshape(-1)
    zx, zy = config.x_mirror_position_m, config.y_mirror_position_m
    ca, sa, cb, sb = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay)
    n = ax.size
    # local rotation M = Rx(-2 theta_y) Ry(2 theta_x); Ry(a) e_z = (sin a, 0, cos a), Rx(-b) e_z = (0, sin b, cos b)
    m = np.zeros((n, 3, 3))
    m[:, 0, 0] = ca
    m[:, 0, 2] = sa
    m[:, 1, 0] = sb * (-sa)
    m[:, 1, 1] = cb
    m[:, 1, 2] = sb * ca
    m[:, 2, 0] = cb * (-sa)
    m[:, 2, 1] = -sb
    m[:, 2, 2] = cb * ca
    # virtual tip: v1 = Px - Ry(a) Px, v2 = Py + Rx(-b) (v1 - Py)
    v1x, v1z = -zx * sa, zx - zx * ca
    wz = v1z - zy
    v = np.empty((n, 3))
    v[:, 0] = v1x
    v[:, 1] = sb * wz
    v[:, 2] = zy + cb * wz
    rot = np.asarray(tip_rotation, dtype=np.float64)
    pos = np.asarray(tip_position_m, dtype=np.float64)
    positions = pos[None, :] + v @ rot.T
    rotations = np.einsum("ij,njk->nik", rot, m)
    still = (ax == 0.0) & (ay == 0.0)  # the tip pose itself, bit for bit
    positions[still] = pos
    rotations[still] = rot
    return positions, rotations


def deflected_pose(tip_position_m: np.ndarray, tip_rotation: np.ndarray, angle_x_rad: float, angle_y_rad: float,
                   config: ScannerConfig) -> tuple[np.ndarray, np.ndarray]:
    """:func:`deflected_poses` for one pair of angles: (position (3,) [m], rotation (3, 3))."""
    p, r = deflected_poses(tip_position_m, tip_rotation, np.array([angle_x_rad]), np.array([angle_y_rad]), config)
    return p[0], r[0]


def spot_centres_m(tip_position_m: np.ndarray, tip_rotation: np.ndarray, angle_x_rad: Any, angle_y_rad: Any,
                   config: ScannerConfig, plane: Any) -> np.ndarray:
    """Where the deflected beam axes meet the tissue plane, specimen x, y (n, 2) [m] (the
    footprints' ``centre_m``; NaN where a beam does not point into the tissue)."""
    p, r = deflected_poses(tip_position_m, tip_rotation, angle_x_rad, angle_y_rad, config)
    ps = (p - plane.origin_m) @ plane.rotation
    us = r[:, :, 2] @ plane.rotation
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(us[:, 2] < 0.0, ps[:, 2] / -us[:, 2], np.nan)
    return ps[:, :2] + t[:, None] * us[:, :2]


def mirror_angles_rad(tip_position_m: np.ndarray, tip_rotation: np.ndarray, offsets_m: Any, config: ScannerConfig,
                      plane: Any, clip: bool = False) -> np.ndarray:
    """The mechanical angle references (n, 2) [rad] (theta_x, theta_y) that put the spot at
    ``offsets_m`` (n, 2) [m] from the undeflected spot on the tissue plane, specimen frame: the
    forward map inverted by Newton's method on its 2 x 2 Jacobian, to 1e-12 m (what a scan
    head's field calibration does, here for the measured pose and plane).

    With ``clip`` an angle beyond a mirror's stop (``max_angle_rad``) is put on the stop (what
    the servo would do with it; the bench's case), otherwise it is an error.

    Raises:
        ParameterError: an offset the head cannot reach (beyond a mirror's stop without
            ``clip``, beyond +-45 deg mechanical, or no convergence).
    """
    target = check.array("offsets_m", offsets_m, (None, 2), unit="m")
    base = spot_centres_m(tip_position_m, tip_rotation, np.zeros(1), np.zeros(1), config, plane)[0]
    goal = base[None, :] + target
    n = target.shape[0]
    theta = np.zeros((n, 2))
    # theta and its four central-difference neighbours, stacked: one forward map a Newton step
    probe = np.zeros((5, 1, 2))
    probe[1, 0, 0], probe[2, 0, 0], probe[3, 0, 1], probe[4, 0, 1] = _JACOBIAN_STEP_RAD, -_JACOBIAN_STEP_RAD, \
        _JACOBIAN_STEP_RAD, -_JACOBIAN_STEP_RAD
    goal5 = np.tile(goal, (5, 1))

    def residual(th: np.ndarray, target_m: np.ndarray = goal) -> np.ndarray:
        return spot_centres_m(tip_position_m, tip_rotation, th[:, 0], th[:, 1], config, plane) - target_m

    converged = False
    for _ in range(_NEWTON_STEPS):
        r = residual((theta[None] + probe).reshape(5 * n, 2), goal5).reshape(5, n, 2)
        f = r[0]
        if np.all(np.abs(f) < _NEWTON_TOLERANCE_M):
            converged = True
            break
        jac = np.stack(((r[1] - r[2]) / (2.0 * _JACOBIAN_STEP_RAD), (r[3] - r[4]) / (2.0 * _JACOBIAN_STEP_RAD)), axis=2)
        step = np.linalg.solve(jac, f[:, :, None])[:, :, 0]
        theta = theta - np.clip(step, -_MAX_NEWTON_STEP_RAD, _MAX_NEWTON_STEP_RAD)  # tan's convexity overshoots
        if not np.all(np.abs(theta) < np.pi / 4.0):
            break
    if not converged:
        f = residual(theta)
    if not np.all(np.abs(f) < _NEWTON_TOLERANCE_M) or not np.all(np.abs(theta) < np.pi / 4.0):
        worst = int(np.nanargmax(np.where(np.isfinite(f).all(axis=1), np.abs(f).max(axis=1), np.inf)))
        raise ParameterError("offsets_m", target[worst].tolist(), "offsets the scan head reaches within +-45 deg mechanical")
    for a, axis in enumerate(config.axes):
        lim = axis.max_angle_rad
        if clip:
            np.clip(theta[:, a], -lim, lim, out=theta[:, a])
        elif np.any(np.abs(theta[:, a]) > lim):
            worst = int(np.argmax(np.abs(theta[:, a])))
            raise ParameterError("offsets_m", target[worst].tolist(),
                                 f"offsets within the mirrors' stops (+-{lim:g} rad mechanical on axis {'xy'[a]})")
    return theta
