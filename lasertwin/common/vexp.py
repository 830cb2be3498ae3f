"""exp over a map in compiled loops that vectorise, with libm's bits.

numba compiles ``math.exp`` / ``np.exp`` of a float to a call of libm's scalar ``exp``, and a
loop with a call in it does not vectorise: a pass that takes the exponentials of a map spends
most of its time in those calls.  :func:`exp_map_in_place` evaluates the same algorithm as
glibc's ``exp`` (2.28 on; the ARM optimized-routines exp: k = round(x N / ln 2), N = 128, a
table of 2^(i/N) as a scale and its tail, a degree-5 polynomial of the remainder) as straight
arithmetic, table reads and integer bit operations, which LLVM vectorises.  The operations and
their fused multiply-adds are those of glibc's FMA build, which x86-64 machines with FMA run, so
there it gives libm's bits; elsewhere it is within the algorithm's 0.52 ulp of exp, as libm is.
The fused multiply-adds are LLVM's ``llvm.fma`` (correctly rounded also where the CPU has no
FMA unit).  The table is computed here, from 2^(i/N) correctly rounded (:func:`power_of_two_table`).

Arguments with |x| >= 512, and NaN, take libm's path (the scaled special cases of glibc);
every map with one such value is done by libm's ``exp`` throughout, cell by cell.
"""

from __future__ import annotations

import math
import struct
from decimal import Decimal, localcontext

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["FAST_DOMAIN", "exp_map_in_place", "power_of_two_table"]

#: |x| below this takes the vectorised path (glibc's fast path: 2^(k/N) is a normal number).
FAST_DOMAIN = 512.0
_TABLE_BITS = 7
_N = 1 << _TABLE_BITS
# glibc's __exp_data (ARM optimized-routines exp_data.c), as hexadecimal floats
_INV_LN2_N = float.fromhex("0x1.71547652b82fep0") * _N
_NEG_LN2_HI_N = float.fromhex("-0x1.62e42fefa0000p-8")
_NEG_LN2_LO_N = float.fromhex("-0x1.cf79abc9e3b3ap-47")
_C2 = float.fromhex("0x1.ffffffffffdbdp-2")
_C3 = float.fromhex("0x1.555555555543cp-3")
_C4 = float.fromhex("0x1.55555cf172b91p-5")
_C5 = float.fromhex("0x1.1111167a4d017p-7")
_SHIFT = float.fromhex("0x1.8p52")


def _bits(value: float) -> int:
    return struct.unpack("<q", struct.pack("<d", value))[0]


def power_of_two_table() -> np.ndarray:
    """(2N,) int64: for i < N, [2i] the bits of the tail t_i and [2i + 1] the bits of the scale
    s_i less i << (52 - 7), where s_i is 2^(i/N) rounded to a double and s_i (1 + t_i) =
    2^(i/N), t_i rounded (the layout of glibc's table, which these values reproduce)."""
    out = np.empty(2 * _N, np.int64)
    with localcontext() as ctx:
        ctx.prec = 60
        ln2 = Decimal(2).ln()
        for i in range(_N):
            exact = (Decimal(i) / _N * ln2).exp()
            scale = float(exact)
            out[2 * i] = _bits(float(exact / Decimal(scale) - 1))
            out[2 * i + 1] = _bits(scale) - (i << (52 - _TABLE_BITS))
    return out


_TAB = power_of_two_table()


@intrinsic
def _fma(typingctx, a, b, c):
    """a b + c rounded once (LLVM's llvm.fma.f64)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.DoubleType(), [ir.DoubleType()] * 3),
                                            "llvm.fma.f64")
        return builder.call(fn, args)
    return sig, codegen


@intrinsic
def _as_int(typingctx, x):
    """The bits of a float64 as an int64."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _as_float(typingctx, i):
    """An int64's bits as a float64."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@njit(inline="always")
def _exp_fast(x):  # pragma: no cover - compiled
    """exp(x) for |x| < FAST_DOMAIN, glibc's fast path operation by operation."""
    z = _fma(x, _INV_LN2_N, _SHIFT)
    ki = _as_int(z)
    kd = z - _SHIFT
    r = _fma(kd, _NEG_LN2_LO_N, _fma(kd, _NEG_LN2_HI_N, x))
    idx = 2 * (ki & (_N - 1))
    tail = _as_float(_TAB[idx])
    scale = _as_float(_TAB[idx + 1] + (ki << (52 - _TABLE_BITS)))
    r2 = r * r
    tmp = _fma(r2 * r2, _fma(r, _C5, _C4), _fma(_fma(r, _C3, _C2), r2, tail + r))
    return _fma(scale, tmp, scale)


@njit(cache=True, nogil=True, error_model="numpy")
def exp_map_in_place(a):  # pragma: no cover - compiled
    """a <- exp(a) for a 2-D float64 array: libm's bits on glibc with FMA (module docstring)."""
    nx, ny = a.shape
    outside = 0
    for i in range(nx):
        for j in range(ny):
            outside += not (abs(a[i, j]) < FAST_DOMAIN)
    if outside:
        for i in range(nx):
            for j in range(ny):
                a[i, j] = math.exp(a[i, j])
        return
    for i in range(nx):
        for j in range(ny):
            a[i, j] = _exp_fast(a[i, j])
