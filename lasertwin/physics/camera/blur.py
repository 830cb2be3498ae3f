"""The optics' blur on the detector: a Gaussian PSF of ``blur_sigma_px``, integrated over the
square pixel aperture (the erf kernel), applied in radiance along rows and columns, the scene
beyond the detector's border taken equal to its last pixel (:mod:`lasertwin.physics.camera.model`)."""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtr

__all__ = ["blur_kernel", "blur_matrix", "convolve_separable"]


def blur_kernel(sigma_px: float, box: bool) -> np.ndarray:
    """The 1-D kernel (sums to 1) of a PSF of ``sigma_px`` [px]; ``box``: integrated over the
    pixel aperture (else sampled at the pixel centres)."""
    if sigma_px <= 0.0:
        return np.ones(1)
    radius = int(math.ceil(3.0 * sigma_px + 0.5))
    k = np.arange(-radius, radius + 1, dtype=np.float64)
    if box:  # Gaussian PSF integrated over the square pixel aperture
        w = ndtr((k + 0.5) / sigma_px) - ndtr((k - 0.5) / sigma_px)
    else:
        w = np.exp(-0.5 * (k / sigma_px) ** 2)
    return w / w.sum()


def blur_matrix(kernel: np.ndarray, first: int, n_out: int, lo: int, hi: int) -> np.ndarray:
    """(n_out, hi - lo) matrix applying ``kernel`` along one axis, edge-replicated at the
    detector's borders (the scene beyond the last pixel is taken equal to it)."""
    k = kernel
    m = (k.size - 1) // 2
    mat = np.zeros((n_out, hi - lo))
    for i in range(n_out):
        src = np.clip(first + i - m + np.arange(k.size), lo, hi - 1) - lo
        np.add.at(mat[i], src, k)
    return mat


def convolve_separable(kernel: np.ndarray, l: np.ndarray, pad: tuple, n_rows: int, n_cols: int) -> np.ndarray:
    """``l`` (edge-padded by ``pad``) blurred by ``kernel`` along rows and columns: the
    (n_rows, n_cols) result."""
    if pad != ((0, 0), (0, 0)):
        l = np.pad(l, pad, mode="edge")
    k = kernel
    acc = k[0] * l[0:n_rows]
    for j in range(1, k.size):
        acc += k[j] * l[j : j + n_rows]
    out = k[0] * acc[:, 0:n_cols]
    for j in range(1, k.size):
        out += k[j] * acc[:, j : j + n_cols]
    return out
