"""Memory layout of the estimator step kernel, declared once.

A step passes few arrays (the dispatcher's cost grows with the argument count):
``consts`` (every constant of one settings, float64), ``mem`` (the filter state x,
P and the kernel's scratch) and ``out`` (the Estimate numbers). The numba views
below are the only place that says where each part lives; the kernel and the
Python side (``StepBuffers``) both slice through them. Flags and indices are
stored as floats.
"""

from __future__ import annotations

import numba
import numpy as np

from vehicle_state_estimator.models.base import SIG_SIZE
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.adaptation import aux_size


@numba.njit(cache=True)
def work_size(n: int, mfull: int) -> int:
    """Length of the float64 work buffer of ``ukf.core.ukf_core_ws`` (n states, mfull rows)."""
    ns = 2 * n + 1
    mm = 2 * mfull * mfull + 3 * n * mfull + 6 * mfull
    return 8 * n * n + 2 * ns * n + 4 * n + ns * mfull + mm


@numba.njit(cache=True, inline="always")
def work_views(work: FloatArray, n: int, m: int, mfull: int) -> tuple:
    """Scratch views of one UKF step with m of mfull rows used (each part sized for mfull).

    Returns (L, Pc, Pp, T1, X, Xf, xp, dx, Zfull, Z, zp, S, Ls, Pxz, K, KS, dz, tmp, y).
    """
    ns = 2 * n + 1
    nn = n * n
    o = 0
    L = work[o : o + nn].reshape((n, n))
    o += nn
    Pc = work[o : o + nn].reshape((n, n))
    o += nn
    Pp = work[o : o + nn].reshape((n, n))
    o += nn
    T1 = work[o : o + nn].reshape((n, n))
    o += nn
    o += 2 * nn  # spare (work_size kept)
    X = work[o : o + ns * n].reshape((ns, n))
    o += ns * n
    Xf = work[o : o + ns * n].reshape((ns, n))
    o += ns * n
    xp = work[o : o + n]
    o += n
    dx = work[o : o + n]
    o += n
    Zfull = work[o : o + mfull]
    o += mfull
    Z = work[o : o + ns * m].reshape((ns, m))
    o += ns * mfull
    zp = work[o : o + m]
    o += mfull
    S = work[o : o + m * m].reshape((m, m))
    o += mfull * mfull
    Ls = work[o : o + m * m].reshape((m, m))
    o += mfull * mfull
    Pxz = work[o : o + n * m].reshape((n, m))
    o += n * mfull
    K = work[o : o + n * m].reshape((n, m))
    o += n * mfull
    KS = work[o : o + n * m].reshape((n, m))
    o += n * mfull
    dz = work[o : o + m]
    o += mfull
    tmp = work[o : o + m]
    o += mfull
    y = work[o : o + m]
    return L, Pc, Pp, T1, X, Xf, xp, dx, Zfull, Z, zp, S, Ls, Pxz, K, KS, dz, tmp, y


# consts header (its first HEADER entries)
H_MEASURE_VELOCITY = 0
H_FREEZE_UNOBSERVABLE = 1
H_SLIP_THRESHOLD = 2
H_GAMMA = 3
H_NOMINAL_SAMPLE_TIME = 4
H_LINEAR_H = 5
# accuracy options (ukf.adaptation; 0 = off)
H_EXC_WINDOW = 6
H_EXC_REFERENCE = 7
H_EXC_FILTER_TIME = 8
H_EXC_FREEZE_BELOW = 9
H_ADAPT_R_TIME = 10
H_ADAPT_R_MAX = 11
H_LOAD_FILTER_TIME = 12
H_GATE = 13
H_GATE_MAX_TIME = 14
HEADER = 15

# out: head entries, then the parts of ``out_offsets``
O_SIDESLIP = 0
O_SIDESLIP_VARIANCE = 1
O_NIS = 2
O_LOG_DET = 3
O_EXCITATION = 4
O_GATED = 5  # bits of the rows refused by the innovation gate (bit r = row r), as float
OUT_HEAD = 6


@numba.njit(cache=True, inline="always")
def const_views(consts: FloatArray, n: int, mfull: int, npar: int) -> tuple:
    """(header, x0, P0, params, Q, R, wm, wc, angle_x, angle_z, h_sel, lo, hi, fallback, end)."""
    ns = 2 * n + 1
    nn = n * n
    o = 0
    header = consts[o : o + HEADER]
    o += HEADER
    x0 = consts[o : o + n]
    o += n
    P0 = consts[o : o + nn].reshape((n, n))
    o += nn
    params = consts[o : o + npar]
    o += npar
    Q = consts[o : o + nn].reshape((n, n))
    o += nn
    R = consts[o : o + mfull * mfull].reshape((mfull, mfull))
    o += mfull * mfull
    wm = consts[o : o + ns]
    o += ns
    wc = consts[o : o + ns]
    o += ns
    angle_x = consts[o : o + n]
    o += n
    angle_z = consts[o : o + mfull]
    o += mfull
    h_sel = consts[o : o + mfull]
    o += mfull
    lo = consts[o : o + n]
    o += n
    hi = consts[o : o + n]
    o += n
    fallback = consts[o : o + n]
    o += n
    return header, x0, P0, params, Q, R, wm, wc, angle_x, angle_z, h_sel, lo, hi, fallback, o


@numba.njit(cache=True, inline="always")
def mem_views(mem: FloatArray, n: int, mfull: int, npar: int, n_input: int) -> tuple:
    """(x, P, xn, Pn, u, z, idx, p, slip, freeze, work, end) of ``mem``.

    After ``end``: the adaptation memory (``aux_views``).
    """
    nn = n * n
    o = 0
    x = mem[o : o + n]
    o += n
    P = mem[o : o + nn].reshape((n, n))
    o += nn
    xn = mem[o : o + n]
    o += n
    Pn = mem[o : o + nn].reshape((n, n))
    o += nn
    u = mem[o : o + n_input]
    o += n_input
    z = mem[o : o + mfull]
    o += mfull
    idx = mem[o : o + mfull]
    o += mfull
    p = mem[o : o + npar]
    o += npar
    slip = mem[o : o + 2]
    o += 2
    freeze = mem[o : o + n]
    o += n
    ws = work_size(n, mfull)
    work = mem[o : o + ws]
    o += ws
    return x, P, xn, Pn, u, z, idx, p, slip, freeze, work, o


@numba.njit(cache=True)
def aux_views(mem: FloatArray, n: int, mfull: int, npar: int, n_input: int) -> tuple:
    """(aux, Qs (n, n), Rs (mfull, mfull), sig, end) of ``mem`` after ``mem_views``.

    aux, Qs, Rs: the ``ukf.adaptation`` memory; sig: the step's packed signals
    (``models.base.SIG_*``).
    """
    o = mem_views(mem, n, mfull, npar, n_input)[-1]
    na = aux_size(mfull)
    aux = mem[o : o + na]
    o += na
    Qs = mem[o : o + n * n].reshape((n, n))
    o += n * n
    Rs = mem[o : o + mfull * mfull].reshape((mfull, mfull))
    o += mfull * mfull
    sig = mem[o : o + SIG_SIZE]
    o += SIG_SIZE
    return aux, Qs, Rs, sig, o


@numba.njit(cache=True)
def out_offsets(n: int, nstiff: int) -> tuple[int, int, int, int, int, int, int]:
    """Offsets in ``out`` of its parts after the head (the O_* entries).

    Returns (stiffness, its variances, velocity, its 3x3 covariance, state,
    covariance (row-major n x n), end).
    """
    o_stiff = OUT_HEAD
    o_var = o_stiff + nstiff
    o_vel = o_var + nstiff
    o_vcov = o_vel + 3
    o_state = o_vcov + 9
    o_cov = o_state + n
    return o_stiff, o_var, o_vel, o_vcov, o_state, o_cov, o_cov + n * n


def sizes(n: int, mfull: int, npar: int, n_input: int) -> tuple[int, int]:
    """(len of consts, len of mem), the end offsets of the views (on a large scratch)."""
    big = np.zeros(
        HEADER
        + 8 * (n + mfull + npar + n_input + SIG_SIZE) ** 2
        + work_size(n, mfull)
        + aux_size(mfull)
    )
    return int(const_views(big, n, mfull, npar)[-1]), int(
        aux_views(big, n, mfull, npar, n_input)[-1]
    )


__all__ = ["HEADER", "OUT_HEAD", "aux_views", "const_views", "mem_views", "out_offsets", "sizes"]
