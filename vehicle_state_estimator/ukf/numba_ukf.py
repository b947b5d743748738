"""The fast backend: one predict + update of the UKF as a single numba kernel.

Same maths as ``numpy_ukf`` (see there for the equations). The kernel dispatches
on the model id to the models' numba ``process_points`` (all sigma points at once)
and ``measure_point``.

Algebraic shortcuts (each equal to the textbook UKF in exact arithmetic; only the
round-off differs. The alpha = 1e-3 weights already cost the sigma-point sums ~6
digits and the filter carries round-off forward, so over a bag the results agree
with the plain sigma-point form to ~1e-8 of each quantity's range, not bit for bit
— as any reordering of a sum does; test_filterpy_agreement bounds the difference):

- Predicted covariance: Pp = Q + sum_i wc_i dx_i dx_i^T is symmetric; only its
  lower triangle is accumulated and then mirrored.
- Linear measurement (``measurement_states`` of the model returns True, here the
  four-wheel model whose h(x) = x[sel] picks state entries; no angle wraps): the
  update sigma points are X_0 = xp, X_k = xp +- gamma L_k (L L^T = Pp), so with
  sum wm_i = 1, wc_i = wm_i = 1 / (2 gamma^2) for i > 0 and dz_i = dx_i[sel]:
  zp = xp[sel], sum_i wc_i dx_i dx_i^T = sum_k 2 gamma^2 L_k L_k^T / (2 gamma^2)
  = Pp, hence
  S = Pp[sel, sel] + R and Pxz = Pp[:, sel] exactly; the sigma points through h
  are skipped. The bicycle h (Fy = C alpha, bilinear in the state) keeps them.
- Posterior covariance with the optimal gain K = Pxz S^-1, S = Ls Ls^T:
  P - K S K^T = P - Pxz S^-1 Pxz^T = P - W^T W with W = Ls^-1 Pxz^T (the forward
  substitution of the gain solve), symmetric by construction (lower triangle,
  mirrored). With frozen gain rows the general form
  P - K Pxz^T - Pxz K^T + K S K^T is kept, K S K^T as (K Ls)(K Ls)^T.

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
def _process_all(
    model_id: int, X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray
) -> None:
    if model_id == 0:
        bicycle.process_points(X, u, p, dt, out)
    else:
        four_wheel.process_points(X, u, p, dt, out)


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
def _linear_h(model_id: int, mv: bool, sel: FloatArray) -> bool:
    """True if the model's h picks state entries; then sel[r] = state index of row r."""
    if model_id == 0:
        return bicycle.measurement_states(mv, sel)
    return four_wheel.measurement_states(mv, sel)


@numba.njit(cache=True)
def _sigma_update_moments(
    model_id: int,
    xp: FloatArray,
    L: FloatArray,
    u: FloatArray,
    p: FloatArray,
    gamma: float,
    wm: FloatArray,
    wc: FloatArray,
    idx: FloatArray,
    m: int,
    angle_x: FloatArray,
    angle_z: FloatArray,
    wrap_x: bool,
    wrap_z: bool,
    mv: bool,
    X: FloatArray,
    Zfull: FloatArray,
    Z: FloatArray,
    zp: FloatArray,
    dx: FloatArray,
    dz: FloatArray,
    S: FloatArray,
    Pxz: FloatArray,
) -> None:
    """Fresh sigma points of the prior (xp, L L^T) through h: zp, S += Pzz, Pxz (rows idx[:m]).

    S must hold R[idx, idx] on entry.
    """
    n = xp.shape[0]
    ns = 2 * n + 1
    for i in range(ns):
        for j in range(n):
            X[i, j] = xp[j]
    for c in range(n):
        for j in range(n):
            d = gamma * L[j, c]
            X[1 + c, j] += d
            X[1 + n + c, j] -= d
    for i in range(ns):
        _measure(model_id, X[i], u, p, mv, Zfull)
        for c in range(m):
            Z[i, c] = Zfull[int(idx[c])]
    for c in range(m):
        zp[c] = 0.0
    for i in range(ns):
        for c in range(m):
            zp[c] += wm[i] * Z[i, c]
    for j in range(n):
        for a in range(m):
            Pxz[j, a] = 0.0
    for i in range(ns):
        for c in range(m):
            dz[c] = Z[i, c] - zp[c]
        if wrap_z:
            for c in range(m):
                if angle_z[int(idx[c])] != 0.0:
                    dz[c] = wrap_angle_scalar(dz[c])
        for j in range(n):
            dx[j] = X[i, j] - xp[j]
        if wrap_x:
            for j in range(n):
                if angle_x[j] != 0.0:
                    dx[j] = wrap_angle_scalar(dx[j])
        w = wc[i]
        for a in range(m):
            wa = w * dz[a]
            for b in range(m):
                S[a, b] += wa * dz[b]
        for j in range(n):
            wx = w * dx[j]
            for a in range(m):
                Pxz[j, a] += wx * dz[a]


@numba.njit(cache=True)
def work_size(n: int, mfull: int) -> int:
    """Length of the float64 work buffer of ``ukf_core_ws`` for n states and mfull rows."""
    ns = 2 * n + 1
    mm = 2 * mfull * mfull + 3 * n * mfull + 6 * mfull
    return 8 * n * n + 2 * ns * n + 4 * n + ns * mfull + mm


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
    """Predict over dt with process noise Q * q_scale, update with the rows of z in mask.

    Returns (x, P, status, nis, rows used) in fresh arrays; status 0 ok, 1 covariance
    repaired, 2 failed (caller resets). Inputs are not modified.
    """
    n = x.shape[0]
    mfull = z.shape[0]
    work = np.empty(work_size(n, mfull))
    idx = np.empty(mfull)
    m = 0
    for r in range(mfull):
        if mask[r]:
            idx[m] = r
            m += 1
    fz = np.empty(n)
    for j in range(n):
        fz[j] = 1.0 if freeze[j] else 0.0
    ax = np.empty(n)
    for j in range(n):
        ax[j] = 1.0 if angle_x[j] else 0.0
    az = np.empty(mfull)
    for r in range(mfull):
        az[r] = 1.0 if angle_z[r] else 0.0
    xn = np.empty(n)
    Pn = np.empty((n, n))
    status, nis, used, which = ukf_core_ws(
        model_id, x, P, u, p, dt, z, idx, m, Q, q_scale, R, wm, wc, gamma, ax, az,
        lo, hi, fz, measure_velocity, fallback, work, xn, Pn,
    )  # fmt: skip
    if status == 2:
        return x.copy(), which.copy(), 2, np.nan, 0
    return xn, Pn, status, nis, used


@numba.njit(cache=True)
def ukf_core_ws(
    model_id: int,
    x: FloatArray,
    P: FloatArray,
    u: FloatArray,
    p: FloatArray,
    dt: float,
    z: FloatArray,
    idx: FloatArray,
    m: int,
    Q: FloatArray,
    q_scale: float,
    R: FloatArray,
    wm: FloatArray,
    wc: FloatArray,
    gamma: float,
    angle_x: FloatArray,
    angle_z: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    freeze: FloatArray,
    measure_velocity: bool,
    fallback: FloatArray,
    work: FloatArray,
    xn: FloatArray,
    Pn: FloatArray,
) -> tuple[int, float, int, FloatArray]:
    """One predict + masked update into xn, Pn with no allocation on the usual path.

    The rows used are ``idx[:m]`` (row numbers as floats, increasing); the flags
    ``angle_x``, ``angle_z``, ``freeze`` are 0.0 / 1.0. ``work`` is scratch of
    ``work_size(n, len(z))``. Same maths as ``numpy_ukf`` with the shortcuts of the
    module docstring (equal to round-off).

    Returns:
        (status, nis, rows used, covariance of the failing stage); status 0 ok,
        1 covariance repaired, 2 failed (xn, Pn then undefined).
    """
    n = x.shape[0]
    ns = 2 * n + 1
    mfull = z.shape[0]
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
    o += mfull
    status = 0
    for a in range(n):
        for b in range(n):
            Pc[a, b] = P[a, b]
            L[a, b] = 0.0
    Pc, st = _sqrt_or_repair(Pc, fallback, L)
    status = max(status, st)
    if st == 2:
        return 2, np.nan, 0, Pc
    # --- predict: sigma points through f
    for i in range(ns):
        for j in range(n):
            X[i, j] = x[j]
    for k in range(n):
        for j in range(n):
            d = gamma * L[j, k]
            X[1 + k, j] += d
            X[1 + n + k, j] -= d
    # The wraps are behind loop-invariant flags: a per-entry test alone lets LLVM
    # if-convert the loop and evaluate the fmod of every entry (models without angles).
    wrap_x = False
    for j in range(n):
        if angle_x[j] != 0.0:
            wrap_x = True
    wrap_z = False
    for c in range(m):
        if angle_z[int(idx[c])] != 0.0:
            wrap_z = True
    _process_all(model_id, X, u, p, dt, Xf)
    for j in range(n):
        xp[j] = 0.0
    for i in range(ns):
        for j in range(n):
            xp[j] += wm[i] * Xf[i, j]
    if wrap_x:
        for j in range(n):
            if angle_x[j] != 0.0:
                xp[j] = wrap_angle_scalar(xp[j])
    # Pp = Q + sum wc_i dx_i dx_i^T is symmetric: accumulate the lower triangle only
    # and mirror it (the symmetrisation of _sqrt_or_repair is then exact).
    for a in range(n):
        for b in range(a + 1):
            Pp[a, b] = 0.5 * (Q[a, b] + Q[b, a]) * q_scale
    for i in range(ns):
        for j in range(n):
            dx[j] = Xf[i, j] - xp[j]
        if wrap_x:
            for j in range(n):
                if angle_x[j] != 0.0:
                    dx[j] = wrap_angle_scalar(dx[j])
        w = wc[i]
        for a in range(n):
            wa = w * dx[a]
            for b in range(a + 1):
                Pp[a, b] += wa * dx[b]
    for a in range(n):
        for b in range(a):
            Pp[b, a] = Pp[a, b]
    Pp, st = _sqrt_or_repair(Pp, fallback, L)
    status = max(status, st)
    if st == 2:
        return 2, np.nan, 0, Pp
    # --- update: fresh sigma points of the prior through h, masked rows only
    for j in range(n):
        xn[j] = xp[j]
    nis = np.nan
    if m > 0:
        for a in range(m):
            ra = int(idx[a])
            for b in range(m):
                S[a, b] = R[ra, int(idx[b])]
                Ls[a, b] = 0.0
        # Zfull doubles as the row -> state index table of a linear h
        if not wrap_x and not wrap_z and _linear_h(model_id, measure_velocity, Zfull):
            # h(x) = x[sel]: the unscented transform of a selection is exact,
            # zp = xp[sel], S = Pp[sel, sel] + R, Pxz = Pp[:, sel] (module docstring)
            for a in range(m):
                sa = int(Zfull[int(idx[a])])
                zp[a] = xp[sa]
                for b in range(m):
                    S[a, b] += Pp[sa, int(Zfull[int(idx[b])])]
                for j in range(n):
                    Pxz[j, a] = Pp[j, sa]
        else:
            _sigma_update_moments(
                model_id, xp, L, u, p, gamma, wm, wc, idx, m, angle_x, angle_z, wrap_x,
                wrap_z, measure_velocity, X, Zfull, Z, zp, dx, dz, S, Pxz,
            )  # fmt: skip
        if not cholesky_into(S, Ls):
            return 2, np.nan, 0, Pp
        # K = Pxz S^-1 = W^T Ls^-1 with W^T = Pxz Ls^-T: per row j of Pxz a forward
        # substitution (row j of W^T, kept in KS) and a backward one (row j of K)
        W = KS
        for j in range(n):
            for a in range(m):
                t = Pxz[j, a]
                for b in range(a):
                    t -= Ls[a, b] * W[j, b]
                W[j, a] = t / Ls[a, a]
            for a in range(m - 1, -1, -1):
                t = W[j, a]
                for b in range(a + 1, m):
                    t -= Ls[b, a] * K[j, b]
                K[j, a] = t / Ls[a, a]
        for c in range(m):
            y[c] = z[int(idx[c])] - zp[c]
            if wrap_z and angle_z[int(idx[c])] != 0.0:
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
            if freeze[j] != 0.0:
                any_frozen = True
                for a in range(m):
                    K[j, a] = 0.0
        for j in range(n):
            t = 0.0
            for a in range(m):
                t += K[j, a] * y[a]
            xn[j] = xp[j] + t
        if any_frozen:
            # general (any gain) form: P - K Pxz^T - Pxz K^T + K S K^T, S = Ls Ls^T
            # as (K Ls)(K Ls)^T; lower triangle, mirrored
            KL = T1
            for j in range(n):
                for c in range(m):
                    t = 0.0
                    for a in range(c, m):
                        t += K[j, a] * Ls[a, c]
                    KL[j, c] = t
            for a in range(n):
                for b in range(a + 1):
                    t = Pp[a, b]
                    for c in range(m):
                        t += KL[a, c] * KL[b, c] - K[a, c] * Pxz[b, c] - Pxz[a, c] * K[b, c]
                    Pn[a, b] = t
                    Pn[b, a] = t
        else:
            # optimal gain: P - K S K^T = P - Pxz S^-1 Pxz^T = P - W^T W
            for a in range(n):
                for b in range(a + 1):
                    t = Pp[a, b]
                    for c in range(m):
                        t -= W[a, c] * W[b, c]
                    Pn[a, b] = t
                    Pn[b, a] = t
    else:
        for a in range(n):
            for b in range(n):
                Pn[a, b] = Pp[a, b]
    for j in range(n):
        if wrap_x and angle_x[j] != 0.0:
            xn[j] = wrap_angle_scalar(xn[j])
        if xn[j] < lo[j]:
            xn[j] = lo[j]
        elif xn[j] > hi[j]:
            xn[j] = hi[j]
    for a in range(n):
        if not math.isfinite(xn[a]):
            return 2, np.nan, 0, Pn
        for b in range(a, n):
            v = 0.5 * (Pn[a, b] + Pn[b, a])
            if not math.isfinite(v):
                return 2, np.nan, 0, Pn
            Pn[a, b] = v
            Pn[b, a] = v
    return status, nis, m, Pn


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


FUSED_SCALARS = 8
"""Scalars at the end of ``estimator_step``'s ``consts`` (see ``fused_layout``)."""


@numba.njit(cache=True)
def fused_layout(n: int, mfull: int, npar: int, nstiff: int) -> tuple[int, int]:
    """(len of ``consts``, len of ``mem``) of ``estimator_step`` for these sizes.

    consts = [x0 (n), P0 (n*n), params (npar), Q (n*n), R (mfull^2), wm (2n+1),
    wc (2n+1), angle_x (n), angle_z (mfull), lo (n), hi (n), fallback (n),
    stiff (nstiff), stiff_axle (nstiff), then the ``FUSED_SCALARS`` scalars: model_id,
    measure_velocity, freeze_unobservable, npar, nstiff, slip_threshold, gamma,
    nominal_sample_time] (flags and indices as floats);
    mem = [x (n), P (n*n), then scratch].
    """
    ns = 2 * n + 1
    nc = 2 * n * n + npar + mfull * mfull + 2 * ns + 5 * n + mfull + 2 * nstiff + FUSED_SCALARS
    nm = 2 * n + 2 * n * n + 8 + 2 * mfull + npar + 2 + n + work_size(n, mfull)
    return nc, nm


@numba.njit(cache=True)
def estimator_step(
    initialised: bool,
    steer: FloatArray,
    fx: FloatArray,
    fy: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    dt: float,
    consts: FloatArray,
    mem: FloatArray,
    out: FloatArray,
) -> tuple[int, int, int, int, bool]:
    """The numeric part of ``Estimator.step`` in one call (the estimator's fast path).

    ``consts`` holds the constant arrays and scalars (model id, variant flags,
    sizes, slip threshold, UKF gamma, nominal sample time) and ``mem`` the filter
    state x, P followed by scratch (layout: ``fused_layout``); few arguments keep
    the call cheap (the dispatcher's cost grows with their number).

    Checks steer/Fx, builds u, z and the row mask, initialises x/P in place when
    ``initialised`` is False, sets the speed parameter, computes the axle slip
    angles, observability and frozen gain rows, runs the UKF core with
    Q * q_scale and, unless it failed, writes the posterior into x and P (in
    place) and the Estimate numbers into ``out``: [sideslip, its variance, nis,
    stiffness (k), stiffness variances (k), velocity (3), velocity covariance (9),
    state (n), covariance (n*n)], k = nstiff. Q is scaled by dt / nominal_sample_time.

    Returns:
        (code, status, rows used, mask bits (bit r = row r used), observable).
    """
    t = consts.shape[0] - FUSED_SCALARS
    model_id = int(consts[t])
    mv = consts[t + 1] != 0.0
    freeze_unobservable = consts[t + 2] != 0.0
    npar = int(consts[t + 3])
    nstiff = int(consts[t + 4])
    slip_threshold = consts[t + 5]
    gamma = consts[t + 6]
    q_scale = dt / consts[t + 7]
    for i in range(4):
        if not (math.isfinite(steer[i]) and math.isfinite(fx[i])):
            return STEP_HOLD_INPUT, 0, 0, 0, False
    n = 4 if model_id == 0 else 11
    ns = 2 * n + 1
    nn = n * n
    mfull = 1 + (1 if mv else 0) + (2 if model_id == 0 else 5)
    o = 0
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
    lo = consts[o : o + n]
    o += n
    hi = consts[o : o + n]
    o += n
    fallback = consts[o : o + n]
    o += n
    stiff = consts[o : o + nstiff]
    o += nstiff
    stiff_axle = consts[o : o + nstiff]
    o = 0
    x = mem[o : o + n]
    o += n
    P = mem[o : o + nn].reshape((n, n))
    o += nn
    xn = mem[o : o + n]
    o += n
    Pn = mem[o : o + nn].reshape((n, n))
    o += nn
    u = mem[o : o + (8 if model_id == 1 else 4)]
    o += 8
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
    work = mem[o:]
    _step_inputs(model_id, steer, fx, fy, speed, yaw_rate, sensor_vx, sensor_vy, mv, u, z)
    bits = 0
    m = 0
    for r in range(mfull):
        if math.isfinite(z[r]):
            bits |= 1 << r
            idx[m] = r
            m += 1
        else:
            z[r] = 0.0
    if not initialised:
        for j in range(n):
            x[j] = x0[j]
            for k in range(n):
                P[j, k] = P0[j, k]
        _init(model_id, x, speed, yaw_rate, sensor_vx, sensor_vy, fy, mv)
    for j in range(npar):
        p[j] = params[j]
    p[7] = speed if math.isfinite(speed) else x[0]
    _slip(model_id, x, u, p, slip)
    ok0 = abs(slip[0]) > slip_threshold
    ok1 = abs(slip[1]) > slip_threshold
    observable = ok0 and ok1
    for j in range(n):
        freeze[j] = 0.0
    if freeze_unobservable:
        for k in range(nstiff):
            ok = ok0 if int(stiff_axle[k]) == 0 else ok1
            freeze[int(stiff[k])] = 0.0 if ok else 1.0
    status, nis, used, _ = ukf_core_ws(
        model_id, x, P, u, p, dt, z, idx, m, Q, q_scale, R, wm, wc, gamma, angle_x, angle_z,
        lo, hi, freeze, mv, fallback, work, xn, Pn,
    )  # fmt: skip
    if status == health.FAILED:
        return STEP_RAN, status, 0, bits, observable
    for j in range(n):
        x[j] = xn[j]
        for k in range(n):
            P[j, k] = Pn[j, k]
    o = 3 + 2 * nstiff
    vel = out[o : o + 3]
    vcov = out[o + 3 : o + 12].reshape((3, 3))
    sideslip, svar = _pack(model_id, x, P, p[7], vel, vcov)
    out[0] = sideslip
    out[1] = svar
    out[2] = nis
    for k in range(nstiff):
        i = int(stiff[k])
        out[3 + k] = x[i]
        out[3 + nstiff + k] = P[i, i]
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
            1.0,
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


__all__ = ["NumbaUkf", "estimator_step", "fused_layout", "ukf_step", "health", "work_size"]
