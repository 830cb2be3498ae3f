"""Damped-least-squares IK of the fibre tip on the Pinocchio model, the vertical beam
orientation, and the home posture and reachable d_f range of a configuration.

Reachable range: minimum d_f = holder clearance; maximum from a sweep with the fibre vertical over
the target, stopping where a joint comes within ``joint_limit_margin_rad`` of its limit, the IK no
longer converges, the manipulability falls under the IK's damping threshold, or the fibre's
maximum speed would need more than 80 % of a joint's velocity limit.
"""

from __future__ import annotations

import math
from functools import lru_cache

import llvmlite.binding as _llvm
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address

from lasertwin.physics import layout
from lasertwin.exceptions import UnreachableError
from .config import RobotConfig
from .model import cached_pinocchio_model

__all__ = ["IK", "beam_rotation", "tip_target", "home_and_range"]

#: Franka's "ready" posture: hand pointing down, the usual start of the home IK.
_READY_Q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
#: Share of a joint's velocity limit that the fastest fibre motion may use within the focus range.
_JOINT_SPEED_FRACTION = 0.8


class IK:
    """Damped-least-squares IK of the fibre tip (position and full orientation) on Pinocchio."""

    def __init__(self, config: RobotConfig) -> None:
        import pinocchio as pin

        self.pin = pin
        self.model = cached_pinocchio_model()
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
        self._err = np.empty(6)  # the step's error, filled in place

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
        q_new, err = self._newton(q, p_des, r_des, q_post, null_gain)
        e = err.tolist()
        return q_new, math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2), math.sqrt(e[3] ** 2 + e[4] ** 2 + e[5] ** 2)

    def next_q(self, q: np.ndarray, p_des: np.ndarray, r_des: np.ndarray, q_post: np.ndarray,
               null_gain: float) -> np.ndarray:
        """:meth:`step`'s q_new alone (the arm's per-segment step, which reads no error)."""
        return self._newton(q, p_des, r_des, q_post, null_gain)[0]

    def _newton(self, q: np.ndarray, p_des: np.ndarray, r_des: np.ndarray, q_post: np.ndarray,
                null_gain: float) -> tuple[np.ndarray, np.ndarray]:
        """The step's q_new and its 6-vector error (position, orientation) at q (a buffer of the
        IK's, overwritten by the next step).

        Damping only near a singularity (Nakamura): lambda^2 grows as the manipulability
        w = sqrt(det(J J^T)) (the product of the Cholesky diagonal) falls under w0; away from it
        the step is the exact pseudo-inverse.  The step's arithmetic is compiled
        (:func:`_dls_step`, bit for bit numpy's with scipy's LAPACK) around Pinocchio's calls."""
        pin = self.pin
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED)
        oMf = self.data.oMf[self.fid]
        rot_err = pin.log3(r_des @ oMf.rotation.T)
        q_new = _dls_step(jac, p_des, oMf.translation, rot_err, q, q_post, float(null_gain), self.lo, self.hi, self.w0,
                          self.lam_max, self._err)
        return q_new, self._err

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


# scipy's LAPACK Cholesky (the routines scipy.linalg.lapack.dpotrf/dpotrs call) under names the
# compiled step links by (a named symbol, unlike a function pointer, lets numba cache the step).
_llvm.add_symbol("lasertwin_dpotrf", get_cython_function_address("scipy.linalg.cython_lapack", "dpotrf"))
_llvm.add_symbol("lasertwin_dpotrs", get_cython_function_address("scipy.linalg.cython_lapack", "dpotrs"))
_VP = types.voidptr
_dpotrf = types.ExternalFunction("lasertwin_dpotrf", types.void(_VP, _VP, _VP, _VP, _VP))
_dpotrs = types.ExternalFunction("lasertwin_dpotrs", types.void(_VP, _VP, _VP, _VP, _VP, _VP, _VP, _VP))
_LOWER = ord("L")


@njit(cache=True, nogil=True)
def _cholesky(jjt, ints, uplo):  # pragma: no cover - compiled
    """LAPACK's lower Cholesky factor of the 6 x 6 ``jjt`` (Fortran order) and its info."""
    chol = jjt.T.copy()  # C order of the transpose: jjt in Fortran order
    _dpotrf(uplo.ctypes, ints.ctypes, chol.ctypes, ints.ctypes, ints[2:].ctypes)
    return chol, ints[2]


@njit(cache=True, nogil=True)
def _dls_step(jac, p_des, p_now, rot_err, q, q_post, null_gain, lo, hi, w0, lam_max, err):  # pragma: no cover - compiled
    """IK._newton's damped least-squares step from the Jacobian, the tip position and the
    orientation error: fills ``err`` and returns q_new.  The operations and the order of
    numpy's (numba's np.dot gives numpy's BLAS products), the same LAPACK routines as scipy's."""
    for i in range(3):
        err[i] = p_des[i] - p_now[i]
        err[3 + i] = rot_err[i]
    jjt = np.dot(jac, jac.T)
    z = null_gain * (q_post - q)
    rhs = err - np.dot(jac, z)
    ints = np.array([6, 1, 0, 0], dtype=np.int32)  # n (= lda = ldb), nrhs, potrf's info, potrs's info
    uplo = np.array([_LOWER], dtype=np.uint8)
    chol, info = _cholesky(jjt, ints, uplo)
    w = 0.0
    if info == 0:
        w = chol[0, 0] * chol[1, 1]
        for i in range(2, 6):
            w = w * chol[i, i]
    if w < w0:
        damping = lam_max**2 * (1.0 - w / w0) ** 2 + 1e-12
        for i in range(6):
            jjt[i, i] += damping
        chol, info = _cholesky(jjt, ints, uplo)
    y = rhs.copy()
    _dpotrs(uplo.ctypes, ints.ctypes, ints[1:].ctypes, chol.ctypes, ints.ctypes, y.ctypes, ints.ctypes, ints[3:].ctypes)
    dq = z + np.dot(jac.T, y)
    for i in range(dq.size):  # + q, then np.clip's law (max with lo, then min with hi; NaN stays NaN)
        v = dq[i] + q[i]
        if v < lo[i]:
            v = lo[i]
        if v > hi[i]:
            v = hi[i]
        dq[i] = v
    return dq


def beam_rotation() -> np.ndarray:
    """Orientation of the fibre_tip frame over the specimen: z (beam) down, hand yaw as in
    Franka's ready posture (fingers along world y)."""
    ik = IK(RobotConfig())
    return _vertical(ik.pose(_READY_Q)[1])


def _vertical(rot: np.ndarray) -> np.ndarray:
    """The rotation nearest to ``rot`` whose z axis points straight down (keeps the yaw)."""
    x = rot[:, 0].copy()
    x[2] = 0.0
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, -1.0])
    return np.column_stack([x, np.cross(z, x), z])


def tip_target(config: RobotConfig, d_f_m: float) -> np.ndarray:
    """Tip position [m] at distance d_f_m along the normal above the target spot (the tissue
    plane is horizontal in the layout, so the spot's world xy is the target's)."""
    xy = config.target_xy
    plane = config.layout.tissue_plane()
    return np.array([xy[0], xy[1], plane.origin_m[2]]) + d_f_m * plane.normal


@lru_cache(maxsize=16)
def home_and_range(config: RobotConfig) -> tuple[tuple[float, ...], float, float]:
    ik = IK(config)
    r_des = beam_rotation()
    q_home, ok = ik.solve(np.clip(_READY_Q, ik.lo, ik.hi), tip_target(config, config.home_focus_distance_m), r_des, _READY_Q)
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
            q_next, conv = ik.solve(q, tip_target(config, d_next), r_des, q_home)
            inside = np.all(q_next > ik.lo + 1e-9) and np.all(q_next < ik.hi - 1e-9)
            if not (conv and inside and ok_at(q_next)):
                break
            q, d, last = q_next, d_next, d_next
        return last

    d_min = sweep(-1.0, config.min_clearance_m)
    d_max = sweep(+1.0, 1.5)
    return tuple(float(v) for v in q_home), d_min, d_max
