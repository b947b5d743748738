"""One compiled loop over all the steps of a decoded bag (``run_steps``): no Python per step.

It is ``Estimator.step`` of the numba backend, step after step, with the
pipeline's resets in between: the same hold decisions in the same order (dt,
speed, then the input check of the kernel), the same fused kernel
(``numba_ukf.estimator_step``) for the numbers, the same re-initialisation after
a failed step, and the Estimate numbers packed as the estimator packs them. The
innovation term of the update is kept beside each step: log det S, where S is
the innovation covariance of the rows used, read from the Cholesky factor Ls
the kernel leaves in its scratch memory (log det S = 2 sum_a log Ls[a, a]);
``test_batch`` checks it against an independent recomputation of S.

Output columns of ``est`` per step (``ESTIMATE_COLUMNS``): sideslip (rad), its
variance, NIS, the k stiffnesses (N/rad), their variances, velocity (Vx, Vy, r)
and its 3x3 covariance row-major.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.ukf import health
from vehicle_state_estimator.ukf import numba_ukf as nu

RAN = 0
HOLD_INPUT = 1
HOLD_DT = 2
HOLD_NO_SPEED = 3
"""Bicycle model without a finite speed measurement."""
HOLD_NO_INIT_SPEED = 4
"""Four-wheel model not yet initialised and without a finite speed measurement."""
HOLD_SLOW = 5


def estimate_columns(n_stiff: int) -> int:
    """Columns of ``run_steps``' ``est``: 3 + 2 k + 12."""
    return 3 + 2 * n_stiff + 12


@numba.njit(cache=True)
def _ls_offset(n: int, mfull: int, npar: int) -> int:
    """Offset in ``mem`` of the Cholesky factor of S in ``ukf_core_ws``'s scratch.

    mem = [x, P, xn, Pn, u (8), z, idx, p, slip (2), freeze, work]; in work:
    L, Pc, Pp, T1, 2 spare (n*n each), X, Xf (ns*n), xp, dx (n), Zfull (mfull),
    Z (ns*mfull), zp (mfull), S (mfull^2), then Ls.
    """
    nn = n * n
    ns = 2 * n + 1
    work = 2 * n + 2 * nn + 8 + 2 * mfull + npar + 2 + n
    return work + 6 * nn + 2 * ns * n + 2 * n + mfull + ns * mfull + mfull + mfull * mfull


@numba.njit(cache=True)
def _pack_row(
    model_id: int,
    x: np.ndarray,
    P: np.ndarray,
    speed: float,
    stiff: np.ndarray,
    nis: float,
    row: np.ndarray,
) -> None:
    """Estimate numbers of (x, P) into ``row`` (the estimator's ``_estimate``)."""
    k = stiff.shape[0]
    o = 3 + 2 * k
    vel = row[o : o + 3]
    vcov = row[o + 3 : o + 12].reshape((3, 3))
    sideslip, svar = nu._pack(model_id, x, P, speed, vel, vcov)
    row[0] = sideslip
    row[1] = svar
    row[2] = nis
    for j in range(k):
        i = int(stiff[j])
        row[3 + j] = x[i]
        row[3 + k + j] = P[i, i]


@numba.njit(cache=True)
def run_steps(
    consts: np.ndarray,
    mem: np.ndarray,
    min_speed: float,
    dt: np.ndarray,
    speed: np.ndarray,
    yaw_rate: np.ndarray,
    sensor_vx: np.ndarray,
    sensor_vy: np.ndarray,
    steer: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    reset_before: np.ndarray,
    est: np.ndarray,
    code: np.ndarray,
    check: np.ndarray,
    status: np.ndarray,
    dof: np.ndarray,
    observable: np.ndarray,
    log_det: np.ndarray,
) -> None:
    """Run every step (see the module docstring); outputs are filled row by row.

    Args:
        consts: ``estimator_step``'s constants (``_FusedStep``).
        mem: its memory, starting with the state x, P of a fresh estimator.
        min_speed: the hold threshold, m/s.
        dt: ``StepArrays.dt``, s.
        speed: ``StepArrays.speed``, m/s.
        yaw_rate: ``StepArrays.yaw_rate``, rad/s.
        sensor_vx: ``StepArrays.sensor_vx``, m/s.
        sensor_vy: ``StepArrays.sensor_vy``, m/s.
        steer: ``StepArrays.steer`` (steps, 4), rad.
        fx: ``StepArrays.fx`` (steps, 4), N.
        fy: ``StepArrays.fy`` (steps, 4), N.
        reset_before: the pipeline resets the estimator before these steps.
        est: (steps, ``estimate_columns``) Estimate numbers.
        code: RAN or the HOLD_* reason of each step.
        check: the speed compared with min_speed (HOLD_SLOW), m/s.
        status: UKF health status (0 ok, 1 repaired, 2 failed: reset) of run steps.
        dof: measurement rows used (0 when held or reset).
        observable: stiffness observability of run steps.
        log_det: log det S of the update (NaN when none ran).
    """
    t = consts.shape[0] - nu.FUSED_SCALARS
    model_id = int(consts[t])
    mv = consts[t + 1] != 0.0
    npar = int(consts[t + 3])
    nstiff = int(consts[t + 4])
    n = 4 if model_id == 0 else 11
    nn = n * n
    mfull = 1 + (1 if mv else 0) + (2 if model_id == 0 else 5)
    # consts = [x0 (n), P0 (n*n), params, Q, R, wm, wc, angle_x, angle_z, lo, hi,
    # fallback, stiff, stiff_axle, scalars]
    x0 = consts[0:n]
    P0 = consts[n : n + nn].reshape((n, n))
    o = 2 * nn + npar + mfull * mfull + 2 * (2 * n + 1) + 5 * n + mfull
    stiff = consts[o : o + nstiff]
    x = mem[0:n]
    P = mem[n : n + nn].reshape((n, n))
    ls = _ls_offset(n, mfull, npar)
    out = np.empty(3 + 2 * nstiff + 12 + n + nn)
    width = 3 + 2 * nstiff + 12
    initialised = False
    last_speed = math.nan
    for k in range(dt.shape[0]):
        if reset_before[k]:
            for j in range(n):
                x[j] = x0[j]
                for i in range(n):
                    P[j, i] = P0[j, i]
            initialised = False
        dtk = dt[k]
        sp = speed[k]
        c = RAN
        check[k] = math.nan
        status[k] = 0
        dof[k] = 0
        observable[k] = False
        log_det[k] = math.nan
        if not (math.isfinite(dtk) and dtk > 0.0):
            c = HOLD_DT
        else:
            tested = sp
            if not math.isfinite(sp):
                if model_id == 0:
                    c = HOLD_NO_SPEED
                elif initialised:
                    tested = x[0]
                else:
                    c = HOLD_NO_INIT_SPEED
            if c == RAN and not tested >= min_speed:
                c = HOLD_SLOW
                check[k] = tested
            if c != RAN:
                for i in range(4):
                    if not (math.isfinite(steer[k, i]) and math.isfinite(fx[k, i])):
                        c = HOLD_INPUT
        if c == RAN:
            result, st, used, _, obs = nu.estimator_step(
                initialised, steer[k], fx[k], fy[k], sp, yaw_rate[k], sensor_vx[k],
                sensor_vy[k], dtk, consts, mem, out,
            )  # fmt: skip
            if result == nu.STEP_HOLD_INPUT:
                c = HOLD_INPUT
            else:
                initialised = True
                status[k] = st
                observable[k] = obs
                if st == health.FAILED:
                    p_speed = sp if math.isfinite(sp) else x[0]
                    for j in range(n):
                        x[j] = x0[j]
                        for i in range(n):
                            P[j, i] = P0[j, i]
                    nu._init(
                        model_id, x, sp if math.isfinite(sp) else last_speed, yaw_rate[k],
                        sensor_vx[k], sensor_vy[k], fy[k], mv,
                    )  # fmt: skip
                    if math.isfinite(sp):
                        last_speed = sp
                    _pack_row(model_id, x, P, p_speed, stiff, math.nan, est[k])
                else:
                    if math.isfinite(sp):
                        last_speed = sp
                    for j in range(width):
                        est[k, j] = out[j]
                    dof[k] = used
                    if used > 0:
                        s = 0.0
                        for a in range(used):
                            s += math.log(mem[ls + a * used + a])
                        log_det[k] = 2.0 * s
        code[k] = c
        if c != RAN:
            _pack_row(
                model_id, x, P, sp if math.isfinite(sp) else last_speed, stiff, math.nan, est[k]
            )
