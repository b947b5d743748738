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

from vehicle_state_estimator.models.base import SIG_SIZE
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.adaptation import aux_size


@numba.njit(cache=True, inline="always")
def _start(parts: tuple, k: int) -> int:
    """Offset of block k of a buffer laid out as ``parts`` ((count, size) per block)."""
    o = 0
    for i in range(k):
        o += parts[i][0] * parts[i][1]
    return o


@numba.njit(cache=True, inline="always")
def _block(buf: FloatArray, parts: tuple, k: int) -> FloatArray:
    """Block k of ``buf`` (layout ``parts``) as a (count, size) view: row i is part i."""
    o = _start(parts, k)
    count, size = parts[k]
    return buf[o : o + count * size].reshape((count, size))


@numba.njit(cache=True, inline="always")
def _matrices(buf: FloatArray, parts: tuple, k: int, rows: int, cols: int) -> FloatArray:
    """Block k of ``buf`` (parts of rows * cols entries) as a (count, rows, cols) view."""
    o = _start(parts, k)
    count, size = parts[k]
    return buf[o : o + count * size].reshape((count, rows, cols))


@numba.njit(cache=True, inline="always")
def _shaped(part: FloatArray, rows: int, cols: int) -> FloatArray:
    """The first rows x cols entries of a part as a (rows, cols) view."""
    return part[: rows * cols].reshape((rows, cols))


@numba.njit(cache=True, inline="always")
def _work_parts(n: int, mfull: int) -> tuple:
    """The work buffer, declared once: (count, size) of its blocks of same-size parts.

    Blocks: n x n (L, Pc, Pp, T1); ns x n (X, Xf), ns = 2n + 1; n (xp, dx); mfull
    (Zfull, zp, dz, tmp, y); ns x mfull (Z); mfull x mfull (S, Ls); n x mfull (Pxz, K, KS).
    """
    ns = 2 * n + 1
    return (
        (4, n * n), (2, ns * n), (2, n), (5, mfull), (1, ns * mfull), (2, mfull * mfull),
        (3, n * mfull),
    )  # fmt: skip


@numba.njit(cache=True)
def work_size(n: int, mfull: int) -> int:
    """Length of the float64 work buffer of ``ukf.core.ukf_core_ws`` (n states, mfull rows)."""
    return _start(_work_parts(n, mfull), 7)


@numba.njit(cache=True, inline="always")
def work_views(work: FloatArray, n: int, mfull: int) -> tuple:
    """Scratch views of one UKF step, each measurement part sized for all mfull rows.

    Returns (L, Pc, Pp, T1, X, Xf, xp, dx, Zfull, Z, zp, S, Ls, Pxz, K, KS, dz, tmp, y).
    A step using m of the rows works in the leading m entries (``zp[:m]``,
    ``S[:m, :m]``, ``Pxz[:, :m]``, ...), so the views do not depend on m: a step
    builds them once, whatever rows the mask and the innovation gate leave.
    """
    ns = 2 * n + 1
    parts = _work_parts(n, mfull)
    sq, pts = _matrices(work, parts, 0, n, n), _matrices(work, parts, 1, ns, n)
    xs, zs = _block(work, parts, 2), _block(work, parts, 3)
    zpts = _matrices(work, parts, 4, ns, mfull)[0]
    mm, nm = _matrices(work, parts, 5, mfull, mfull), _matrices(work, parts, 6, n, mfull)
    return (
        sq[0], sq[1], sq[2], sq[3], pts[0], pts[1], xs[0], xs[1], zs[0], zpts, zs[1], mm[0],
        mm[1], nm[0], nm[1], nm[2], zs[2], zs[3], zs[4],
    )  # fmt: skip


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
H_ADAPT_R_COLOUR = 15
H_OBS_DWELL = 16
H_STEER_OFFSET = 17
H_YAW_RATE_BIAS = 18
H_STEER_OFFSET_TIME = 19
H_YAW_RATE_BIAS_TIME = 20
H_STANDSTILL_BIAS_TIME = 21
H_MASS_TIME = 22
H_YAW_Q_EXPONENT = 23
H_FY_OFFSET_TIME = 24
H_FY_OFFSET = 25  # 4 entries: the configured Fy zero errors (FL FR RL RR), N
HEADER = 29

# out: head entries, then the parts of ``out_offsets``
O_SIDESLIP = 0
O_SIDESLIP_VARIANCE = 1
O_NIS = 2
O_LOG_DET = 3
O_EXCITATION = 4
O_GATED = 5  # bits of the rows refused by the innovation gate (bit r = row r), as float
O_STEER_OFFSET = 6  # the steering offset taken off the front road-wheel angles, rad
O_YAW_RATE_BIAS = 7  # the yaw-rate bias taken off the measured yaw rate, rad/s
O_MASS = 8  # the vehicle mass the step's balances used, kg (ukf.adaptation.vehicle_mass)
O_FY_OFFSET = 9  # 4 entries: the lateral-force offsets taken off Fy (FL FR RL RR), N
OUT_HEAD = 13


@numba.njit(cache=True, inline="always")
def _const_parts(n: int, mfull: int, npar: int) -> tuple:
    """``consts``, declared once: (count, size) of its blocks (``const_views``)."""
    return (
        (1, HEADER), (5, n), (2, n * n), (1, npar), (1, mfull * mfull), (2, 2 * n + 1),
        (2, mfull),
    )  # fmt: skip


@numba.njit(cache=True, inline="always")
def const_views(consts: FloatArray, n: int, mfull: int, npar: int) -> tuple:
    """(header, x0, P0, params, Q, R, wm, wc, angle_x, angle_z, h_sel, lo, hi, fallback, end).

    x0, angle_x, lo, hi, fallback per state; P0, Q (n, n); R (mfull, mfull); wm, wc
    per sigma point; angle_z, h_sel per measurement row.
    """
    parts = _const_parts(n, mfull, npar)
    header, vs, sq = _block(consts, parts, 0), _block(consts, parts, 1), _block(consts, parts, 2)
    params, r, w = _block(consts, parts, 3), _block(consts, parts, 4), _block(consts, parts, 5)
    rows = _block(consts, parts, 6)
    return (
        header[0], vs[0], _shaped(sq[0], n, n), params[0], _shaped(sq[1], n, n),
        _shaped(r[0], mfull, mfull), w[0], w[1], vs[1], rows[0], rows[1], vs[2], vs[3], vs[4],
        _start(parts, 7),
    )  # fmt: skip


@numba.njit(cache=True, inline="always")
def _mem_parts(n: int, mfull: int, npar: int, n_input: int) -> tuple:
    """``mem``, declared once: (count, size) of its blocks (``mem_views``, ``aux_views``).

    The filter state x, P comes first (x at 0, P row-major at n), then xn, Pn.
    """
    return (
        (2, n + n * n), (1, n_input), (2, mfull), (1, npar), (1, 2), (1, n),
        (1, work_size(n, mfull)), (1, aux_size(mfull)), (1, n * n), (1, mfull * mfull),
        (1, SIG_SIZE),
    )  # fmt: skip


@numba.njit(cache=True, inline="always")
def mem_views(mem: FloatArray, n: int, mfull: int, npar: int, n_input: int) -> tuple:
    """(x, P, xn, Pn, u, z, idx, p, slip, freeze, work, end) of ``mem``.

    After ``end``: the adaptation memory and the packed signals (``aux_views``).
    """
    parts = _mem_parts(n, mfull, npar, n_input)
    state, u, rows = _block(mem, parts, 0), _block(mem, parts, 1), _block(mem, parts, 2)
    p, slip, freeze = _block(mem, parts, 3), _block(mem, parts, 4), _block(mem, parts, 5)
    return (
        state[0][:n], _shaped(state[0][n:], n, n), state[1][:n], _shaped(state[1][n:], n, n),
        u[0], rows[0], rows[1], p[0], slip[0], freeze[0], _block(mem, parts, 6)[0],
        _start(parts, 7),
    )  # fmt: skip


@numba.njit(cache=True, inline="always")
def aux_views(mem: FloatArray, n: int, mfull: int, npar: int, n_input: int) -> tuple:
    """(aux, Qs (n, n), Rs (mfull, mfull), sig, end) of ``mem`` after ``mem_views``.

    aux, Qs, Rs: the ``ukf.adaptation`` memory; sig: the step's packed signals
    (``models.base.SIG_*``); end: the length of ``mem``.
    """
    parts = _mem_parts(n, mfull, npar, n_input)
    aux, qs, rs = _block(mem, parts, 7), _block(mem, parts, 8), _block(mem, parts, 9)
    return (
        aux[0], _shaped(qs[0], n, n), _shaped(rs[0], mfull, mfull), _block(mem, parts, 10)[0],
        _start(parts, 11),
    )  # fmt: skip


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
    """(len of consts, len of mem)."""
    return int(_start(_const_parts(n, mfull, npar), 7)), int(
        _start(_mem_parts(n, mfull, npar, n_input), 11)
    )


__all__ = ["HEADER", "OUT_HEAD", "aux_views", "const_views", "mem_views", "out_offsets", "sizes"]
