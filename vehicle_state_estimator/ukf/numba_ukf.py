"""The fast backend: one predict + update of the UKF as a single numba kernel.

Same maths as ``numpy_ukf`` (see there for the equations). The kernel dispatches
on the model id to the models' numba ``process_point`` / ``measure_point``.

Caching caveat: numba's on-disk cache (cache=True) is keyed on THIS file's
timestamp only; after editing a model's numba functions, delete the
``__pycache__/*.nbi|*.nbc`` files of this package (or touch this file).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.models import bicycle, four_wheel
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf import health
from vehicle_state_estimator.ukf.backend import StepResult, UkfProblem
from vehicle_state_estimator.ukf.health import (
    cholesky_into,
    repair_covariance_jit,
    wrap_angle_scalar,
)


@numba.njit(cache=True)
def _process(
    model_id: int, x: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray
) -> None:
    if model_id == 0:
        bicycle.process_point(x, u, p, dt, out)
    else:
        four_wheel.process_point(x, u, p, dt, out)


@numba.njit(cache=True)
def _measure(
    model_id: int, x: FloatArray, u: FloatArray, p: FloatArray, mv: bool, out: FloatArray
) -> None:
    if model_id == 0:
        bicycle.measure_point(x, u, p, mv, out)
    else:
        four_wheel.measure_point(x, u, p, mv, out)


@numba.njit(cache=True)
def _sqrt_or_repair(p: FloatArray, fallback: FloatArray, l: FloatArray) -> tuple[FloatArray, int]:
    """Symmetrise p, factor it into l; repair once on failure. Returns (p, status)."""
    n = p.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            a = 0.5 * (p[i, j] + p[j, i])
            p[i, j] = a
            p[j, i] = a
    if cholesky_into(p, l):
        return p, 0
    for i in range(n):
        for j in range(n):
            if not math.isfinite(p[i, j]):
                return p, 2
    p = repair_covariance_jit(p, fallback)
    if cholesky_into(p, l):
        return p, 1
    return p, 2


@numba.njit(cache=True)
def ukf_step(
    model_id: int,
    x: FloatArray,
    P: FloatArray,
    u: FloatArray,
    p: FloatArray,
    dt: float,
    z: FloatArray,
    mask: np.ndarray,
    Q: FloatArray,
    R: FloatArray,
    wm: FloatArray,
    wc: FloatArray,
    gamma: float,
    angle_x: np.ndarray,
    angle_z: np.ndarray,
    lo: FloatArray,
    hi: FloatArray,
    freeze: np.ndarray,
    measure_velocity: bool,
    fallback: FloatArray,
) -> tuple[FloatArray, FloatArray, int, float, int]:
    """Predict with step dt and update with the rows of z where mask is True.

    Returns (x, P, status, nis, rows used); status 0 ok, 1 covariance repaired,
    2 failed (caller resets). Inputs are not modified.
    """
    return _ukf_core(
        model_id, x, P, u, p, dt, z, mask, Q, 1.0, R, wm, wc, gamma, angle_x, angle_z,
        lo, hi, freeze, measure_velocity, fallback,
    )  # fmt: skip


@numba.njit(cache=True)
def _ukf_core(
    model_id: int,
    x: FloatArray,
    P: FloatArray,
    u: FloatArray,
    p: FloatArray,
    dt: float,
    z: FloatArray,
    mask: np.ndarray,
    Q: FloatArray,
    q_scale: float,
    R: FloatArray,
    wm: FloatArray,
    wc: FloatArray,
    gamma: float,
    angle_x: np.ndarray,
    angle_z: np.ndarray,
    lo: FloatArray,
    hi: FloatArray,
    freeze: np.ndarray,
    measure_velocity: bool,
    fallback: FloatArray,
) -> tuple[FloatArray, FloatArray, int, float, int]:
    """``ukf_step`` with the process noise Q * q_scale (the per-step scaling)."""
    n = x.shape[0]
    ns = 2 * n + 1
    mfull = z.shape[0]
    status = 0
    L = np.zeros((n, n))
    Pc, st = _sqrt_or_repair(P.copy(), fallback, L)
    status = max(status, st)
    if st == 2:
        return x.copy(), Pc, 2, np.nan, 0
    # --- predict: sigma points through f
    X = np.empty((ns, n))
    Xf = np.empty((ns, n))
    for i in range(ns):
        for j in range(n):
            X[i, j] = x[j]
    for k in range(n):
        for j in range(n):
            d = gamma * L[j, k]
            X[1 + k, j] += d
            X[1 + n + k, j] -= d
    for i in range(ns):
        _process(model_id, X[i], u, p, dt, Xf[i])
    xp = np.zeros(n)
    for i in range(ns):
        for j in range(n):
            xp[j] += wm[i] * Xf[i, j]
    for j in range(n):
        if angle_x[j]:
            xp[j] = wrap_angle_scalar(xp[j])
    Pp = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            Pp[a, b] = Q[a, b] * q_scale
    dx = np.empty(n)
    for i in range(ns):
        for j in range(n):
            dx[j] = Xf[i, j] - xp[j]
            if angle_x[j]:
                dx[j] = wrap_angle_scalar(dx[j])
        w = wc[i]
        for a in range(n):
            wa = w * dx[a]
            for b in range(n):
                Pp[a, b] += wa * dx[b]
    Pp, st = _sqrt_or_repair(Pp, fallback, L)
    status = max(status, st)
    if st == 2:
        return x.copy(), Pp, 2, np.nan, 0
    # --- update: fresh sigma points of the prior through h, masked rows only
    m = 0
    for r in range(mfull):
        if mask[r]:
            m += 1
    xn = xp.copy()
    Pn = Pp
    nis = np.nan
    if m > 0:
        idx = np.empty(m, dtype=np.int64)
        k = 0
        for r in range(mfull):
            if mask[r]:
                idx[k] = r
                k += 1
        for i in range(ns):
            for j in range(n):
                X[i, j] = xp[j]
        for c in range(n):
            for j in range(n):
                d = gamma * L[j, c]
                X[1 + c, j] += d
                X[1 + n + c, j] -= d
        Zfull = np.empty(mfull)
        Z = np.empty((ns, m))
        for i in range(ns):
            _measure(model_id, X[i], u, p, measure_velocity, Zfull)
            for c in range(m):
                Z[i, c] = Zfull[idx[c]]
        zp = np.zeros(m)
        for i in range(ns):
            for c in range(m):
                zp[c] += wm[i] * Z[i, c]
        S = np.empty((m, m))
        for a in range(m):
            for b in range(m):
                S[a, b] = R[idx[a], idx[b]]
        Pxz = np.zeros((n, m))
        dz = np.empty(m)
        for i in range(ns):
            for c in range(m):
                dz[c] = Z[i, c] - zp[c]
                if angle_z[idx[c]]:
                    dz[c] = wrap_angle_scalar(dz[c])
            for j in range(n):
                dx[j] = X[i, j] - xp[j]
                if angle_x[j]:
                    dx[j] = wrap_angle_scalar(dx[j])
            w = wc[i]
            for a in range(m):
                wa = w * dz[a]
                for b in range(m):
                    S[a, b] += wa * dz[b]
                for j in range(n):
                    Pxz[j, a] += w * dx[j] * dz[a]
        Ls = np.zeros((m, m))
        if not cholesky_into(S, Ls):
            return x.copy(), Pp, 2, np.nan, 0
        # K = Pxz S^-1: solve Ls Ls^T K^T = Pxz^T row by row of Pxz
        K = np.empty((n, m))
        tmp = np.empty(m)
        for j in range(n):
            for a in range(m):
                t = Pxz[j, a]
                for b in range(a):
                    t -= Ls[a, b] * tmp[b]
                tmp[a] = t / Ls[a, a]
            for a in range(m - 1, -1, -1):
                t = tmp[a]
                for b in range(a + 1, m):
                    t -= Ls[b, a] * K[j, b]
                K[j, a] = t / Ls[a, a]
        y = np.empty(m)
        for c in range(m):
            y[c] = z[idx[c]] - zp[c]
            if angle_z[idx[c]]:
                y[c] = wrap_angle_scalar(y[c])
        # nis = |Ls^-1 y|^2
        nis = 0.0
        for a in range(m):
            t = y[a]
            for b in range(a):
                t -= Ls[a, b] * tmp[b]
            tmp[a] = t / Ls[a, a]
            nis += tmp[a] * tmp[a]
        any_frozen = False
        for j in range(n):
            if freeze[j]:
                any_frozen = True
                for a in range(m):
                    K[j, a] = 0.0
        for j in range(n):
            t = 0.0
            for a in range(m):
                t += K[j, a] * y[a]
            xn[j] = xp[j] + t
        KS = K @ S
        Pn = Pp - KS @ K.T
        if any_frozen:
            # general (any gain) form: P - K Pxz^T - Pxz K^T + K S K^T
            Pn = Pp - K @ Pxz.T - Pxz @ K.T + KS @ K.T
    for j in range(n):
        if angle_x[j]:
            xn[j] = wrap_angle_scalar(xn[j])
        if xn[j] < lo[j]:
            xn[j] = lo[j]
        elif xn[j] > hi[j]:
            xn[j] = hi[j]
    for a in range(n):
        if not math.isfinite(xn[a]):
            return x.copy(), Pn, 2, np.nan, 0
        for b in range(a, n):
            v = 0.5 * (Pn[a, b] + Pn[b, a])
            if not math.isfinite(v):
                return x.copy(), Pn, 2, np.nan, 0
            Pn[a, b] = v
            Pn[b, a] = v
    return xn, Pn, status, nis, m


@numba.njit(cache=True)
def _step_inputs(
    model_id: int,
    steer: FloatArray,
    fx: FloatArray,
    fy: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    mv: bool,
    u: FloatArray,
    z: FloatArray,
) -> None:
    if model_id == 0:
        bicycle.step_inputs(steer, fx, fy, speed, yaw_rate, sensor_vx, sensor_vy, mv, u, z)
    else:
        four_wheel.step_inputs(steer, fx, fy, speed, yaw_rate, sensor_vx, sensor_vy, mv, u, z)


@numba.njit(cache=True)
def _slip(model_id: int, x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray) -> None:
    if model_id == 0:
        bicycle.slip_point(x, u, p, out)
    else:
        four_wheel.slip_point(x, u, p, out)


@numba.njit(cache=True)
def _init(
    model_id: int,
    x: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    fy: FloatArray,
    mv: bool,
) -> None:
    if model_id == 0:
        bicycle.init_point(x, speed, yaw_rate, sensor_vx, sensor_vy, fy, mv)
    else:
        four_wheel.init_point(x, speed, yaw_rate, sensor_vx, sensor_vy, fy, mv)


@numba.njit(cache=True)
def _pack(
    model_id: int, x: FloatArray, P: FloatArray, speed: float, vel: FloatArray, vcov: FloatArray
) -> tuple[float, float]:
    if model_id == 0:
        return bicycle.pack_estimate(x, P, speed, vel, vcov)
    return four_wheel.pack_estimate(x, P, speed, vel, vcov)


STEP_RAN = 0
"""``estimator_step`` code: the filter step ran (see the status)."""
STEP_HOLD_INPUT = 1
"""``estimator_step`` code: a steer or Fx entry is not finite; nothing was changed."""


@numba.njit(cache=True)
def estimator_step(
    model_id: int,
    mv: bool,
    freeze_unobservable: bool,
    initialised: bool,
    steer: FloatArray,
    fx: FloatArray,
    fy: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    dt: float,
    q_scale: float,
    slip_threshold: float,
    x: FloatArray,
    P: FloatArray,
    x0: FloatArray,
    P0: FloatArray,
    params: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    wm: FloatArray,
    wc: FloatArray,
    gamma: float,
    angle_x: np.ndarray,
    angle_z: np.ndarray,
    lo: FloatArray,
    hi: FloatArray,
    fallback: FloatArray,
    stiff: np.ndarray,
    stiff_axle: np.ndarray,
    out: FloatArray,
) -> tuple[int, int, int, int, bool]:
    """The numeric part of ``Estimator.step`` in one call (the estimator's fast path).

    Checks steer/Fx, builds u, z and the row mask, initialises x/P in place when
    ``initialised`` is False, sets the speed parameter, computes the axle slip
    angles, observability and frozen gain rows, runs ``_ukf_core`` with
    Q * q_scale and, unless it failed, writes the posterior into x and P (in
    place) and the Estimate numbers into ``out``: [sideslip, its variance, nis,
    stiffness (k), stiffness variances (k), velocity (3), velocity covariance (9),
    state (n), covariance (n*n)], k = len(stiff).

    Returns:
        (code, status, rows used, mask bits (bit r = row r used), observable).
    """
    for i in range(4):
        if not (math.isfinite(steer[i]) and math.isfinite(fx[i])):
            return STEP_HOLD_INPUT, 0, 0, 0, False
    n = x.shape[0]
    mfull = R.shape[0]
    u = np.empty(8 if model_id == 1 else 4)
    z = np.empty(mfull)
    _step_inputs(model_id, steer, fx, fy, speed, yaw_rate, sensor_vx, sensor_vy, mv, u, z)
    mask = np.empty(mfull, dtype=np.bool_)
    bits = 0
    for r in range(mfull):
        ok = math.isfinite(z[r])
        mask[r] = ok
        if ok:
            bits |= 1 << r
        else:
            z[r] = 0.0
    if not initialised:
        for j in range(n):
            x[j] = x0[j]
            for k in range(n):
                P[j, k] = P0[j, k]
        _init(model_id, x, speed, yaw_rate, sensor_vx, sensor_vy, fy, mv)
    p = params.copy()
    p[7] = speed if math.isfinite(speed) else x[0]
    slip = np.empty(2)
    _slip(model_id, x, u, p, slip)
    axle_ok = np.empty(2, dtype=np.bool_)
    for a in range(2):
        axle_ok[a] = abs(slip[a]) > slip_threshold
    observable = axle_ok[0] and axle_ok[1]
    freeze = np.zeros(n, dtype=np.bool_)
    if freeze_unobservable:
        for k in range(stiff.shape[0]):
            freeze[stiff[k]] = not axle_ok[stiff_axle[k]]
    xn, Pn, status, nis, used = _ukf_core(
        model_id, x, P, u, p, dt, z, mask, Q, q_scale, R, wm, wc, gamma, angle_x, angle_z,
        lo, hi, freeze, mv, fallback,
    )  # fmt: skip
    if status == health.FAILED:
        return STEP_RAN, status, used, bits, observable
    for j in range(n):
        x[j] = xn[j]
        for k in range(n):
            P[j, k] = Pn[j, k]
    ns = stiff.shape[0]
    o = 3 + 2 * ns
    vel = out[o : o + 3]
    vcov = out[o + 3 : o + 12].reshape((3, 3))
    sideslip, svar = _pack(model_id, x, P, p[7], vel, vcov)
    out[0] = sideslip
    out[1] = svar
    out[2] = nis
    for k in range(ns):
        i = stiff[k]
        out[3 + k] = x[i]
        out[3 + ns + k] = P[i, i]
    o += 12
    for j in range(n):
        out[o + j] = x[j]
    o += n
    for j in range(n):
        for k in range(n):
            out[o + j * n + k] = P[j, k]
    return STEP_RAN, status, used, bits, observable


class NumbaUkf:
    """Backend "numba": ``ukf_step`` with the problem's constant arrays bound."""

    def __init__(self, problem: UkfProblem) -> None:
        self._pb = problem
        self.warm_up()

    def warm_up(self) -> None:
        """Run the kernel once on a harmless input so compilation/cache load happens now."""
        pb = self._pb
        n = pb.n
        x = np.zeros(n)
        x[0] = 10.0
        p = np.array(pb.params_template, dtype=float)
        p[7] = 10.0
        z = np.zeros(pb.m)
        self.step(
            x,
            np.eye(n),
            np.zeros(pb.n_input),
            p,
            1e-3,
            z,
            np.ones(pb.m, dtype=np.bool_),
            np.eye(n),
            np.zeros(n, dtype=np.bool_),
        )

    def step(
        self,
        x: FloatArray,
        P: FloatArray,
        u: FloatArray,
        p: FloatArray,
        dt: float,
        z: FloatArray,
        mask: np.ndarray,
        Q: FloatArray,
        freeze: np.ndarray,
    ) -> StepResult:
        """One predict (process noise Q for this step) + masked update."""
        pb = self._pb
        xn, Pn, status, nis, used = ukf_step(
            pb.model_id,
            x,
            P,
            u,
            p,
            dt,
            z,
            mask,
            Q,
            pb.R,
            pb.weights.wm,
            pb.weights.wc,
            pb.weights.gamma,
            pb.angle_x,
            pb.angle_z,
            pb.lo,
            pb.hi,
            freeze,
            pb.measure_velocity,
            pb.fallback_variance,
        )
        return StepResult(xn, Pn, status, nis, used)


__all__ = ["NumbaUkf", "estimator_step", "ukf_step", "health"]
