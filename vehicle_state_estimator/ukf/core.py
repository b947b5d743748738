"""The UKF predict + update as numba code, generic over the model (template).

``ukf_core_ws`` (predict, update, clamp) calls the model's ``process_points`` and
``unscented.sigma_update_moments`` (the model's ``measure_point``) as globals;
the sigma points are in ``ukf.unscented``, the innovation gate in ``ukf.gate``.
``ukf.kernel.make_kernel``
binds them per model and compiles one kernel per model (sizes and functions known
at compile time, no dispatch on a model number). Same maths as ``numpy_ukf`` (see
there for the equations).

Algebraic shortcuts (each equal to the textbook UKF in exact arithmetic; only the
round-off differs. The alpha = 1e-3 weights already cost the sigma-point sums ~6
digits and the filter carries round-off forward, so over a bag the results agree
with the plain sigma-point form to ~1e-8 of each quantity's range, not bit for bit
— as any reordering of a sum does; test_filterpy_agreement bounds the difference):

- Predicted covariance: Pp = Q + sum_i wc_i dx_i dx_i^T is symmetric; only its
  lower triangle is accumulated and then mirrored.
- Linear measurement (the model declares h(x) = x[sel], ``measured_states``; no
  angle wraps): the update sigma points are X_0 = xp, X_k = xp +- gamma L_k
  (L L^T = Pp), so with sum wm_i = 1, wc_i = wm_i = 1 / (2 gamma^2) for i > 0 and
  dz_i = dx_i[sel]: zp = xp[sel], sum_i wc_i dx_i dx_i^T = Pp, hence
  S = Pp[sel, sel] + R and Pxz = Pp[:, sel] exactly; the sigma points through h
  are skipped.
- Posterior covariance with the optimal gain K = Pxz S^-1, S = Ls Ls^T:
  P - K S K^T = P - Pxz S^-1 Pxz^T = P - W^T W with W = Ls^-1 Pxz^T (the forward
  substitution of the gain solve), symmetric by construction (lower triangle,
  mirrored). With frozen gain rows the general form
  P - K Pxz^T - Pxz K^T + K S K^T is kept, K S K^T as (K Ls)(K Ls)^T.
- log det S = 2 sum log diag(Ls) (``FilterHealth.innovation_log_det``).
"""

from __future__ import annotations

import math

import numpy as np

from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.gate import gate_rows
from vehicle_state_estimator.ukf.health import cholesky_into, sqrt_or_repair, wrap_angle_scalar
from vehicle_state_estimator.ukf.unscented import (
    row_residual_into,
    sigma_points_into,
    sigma_update_moments,
)


def process_points(X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray) -> None:
    """Slot: the model's f over sigma points (bound by ``ukf.kernel.make_kernel``)."""
    raise NotImplementedError("bound per model by ukf.kernel.make_kernel")


def ukf_core_ws(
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
    h_sel: FloatArray,
    linear_h: bool,
    lo: FloatArray,
    hi: FloatArray,
    freeze: FloatArray,
    measure_velocity: bool,
    fallback: FloatArray,
    scratch: tuple,
    xn: FloatArray,
    Pn: FloatArray,
    gate: float,
    gate_open: FloatArray,
) -> tuple[int, float, int, float, FloatArray]:
    """One predict (noise Q * q_scale) + masked update into xn, Pn, no allocation usually.

    Innovation gate (``gate`` > 0, in standard deviations): a row r whose innovation
    y_r = z_r - zp_r has y_r^2 > gate^2 S_rr (S with R, before the update) is left out of
    the update unless ``gate_open[r]`` != 0; the rows kept are ``idx[:used]`` on return
    (``gate_rows``).

    The rows used are ``idx[:m]`` (row numbers as floats, increasing); the flags
    ``angle_x``, ``angle_z``, ``freeze`` are 0.0 / 1.0; with ``linear_h`` row r of h
    is state ``h_sel[r]``. ``scratch`` is ``layout.work_views`` of a work buffer of
    ``layout.work_size(n, len(z))``.
    Template: ``process_points`` and ``sigma_update_moments`` bound per model.

    Returns:
        (status, nis, rows used, log det S, covariance of the failing stage);
        status 0 ok, 1 covariance repaired, 2 failed (xn, Pn then undefined).
    """
    n = x.shape[0]
    ns = 2 * n + 1
    L, Pc, Pp, T1, X, Xf, xp, dx, Zfull, Z, zp, S, Ls, Pxz, K, KS, dz, tmp, y = scratch
    status = 0
    for a in range(n):
        for b in range(n):
            Pc[a, b] = P[a, b]  # cholesky_into writes every entry of L (and Ls)
    Pc, st = sqrt_or_repair(Pc, fallback, L)
    status = max(status, st)
    if st == 2:
        return 2, np.nan, 0, np.nan, Pc
    # --- predict: sigma points through f
    sigma_points_into(x, L, gamma, X)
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
    process_points(X, u, p, dt, Xf)
    for j in range(n):
        xp[j] = 0.0
    for i in range(ns):
        for j in range(n):
            xp[j] += wm[i] * Xf[i, j]
    if wrap_x:
        for j in range(n):
            if angle_x[j] != 0.0:
                xp[j] = wrap_angle_scalar(xp[j])
    # Pp = Q + sum wc_i dx_i dx_i^T is symmetric: its lower triangle is mirrored (the
    # symmetrisation of sqrt_or_repair is then exact). Whole rows are accumulated, not
    # only b <= a: a loop of fixed length n vectorises, the lower triangle gets the same
    # operations in the same order, and the mirror overwrites the upper one.
    for a in range(n):
        for b in range(n):
            Pp[a, b] = 0.5 * (Q[a, b] + Q[b, a]) * q_scale
    for i in range(ns):
        row_residual_into(Xf, i, xp, wrap_x, angle_x, dx)
        w = wc[i]
        for a in range(n):
            wa = w * dx[a]
            for b in range(n):
                Pp[a, b] += wa * dx[b]
    for a in range(n):
        for b in range(a):
            Pp[b, a] = Pp[a, b]
    Pp, st = sqrt_or_repair(Pp, fallback, L)
    status = max(status, st)
    if st == 2:
        return 2, np.nan, 0, np.nan, Pp
    # --- update: fresh sigma points of the prior through h, masked rows only
    for j in range(n):
        xn[j] = xp[j]
    nis = np.nan
    log_det = np.nan
    if m > 0:
        for a in range(m):
            ra = int(idx[a])
            for b in range(m):
                S[a, b] = R[ra, int(idx[b])]
        if linear_h and not wrap_x and not wrap_z:
            # h(x) = x[sel]: the unscented transform of a selection is exact,
            # zp = xp[sel], S = Pp[sel, sel] + R, Pxz = Pp[:, sel] (module docstring)
            for a in range(m):
                sa = int(h_sel[int(idx[a])])
                zp[a] = xp[sa]
                for b in range(m):
                    S[a, b] += Pp[sa, int(h_sel[int(idx[b])])]
                for j in range(n):
                    Pxz[j, a] = Pp[j, sa]
        else:
            sigma_update_moments(
                xp, L, u, p, gamma, wm, wc, idx, m, angle_x, angle_z, wrap_x,
                wrap_z, measure_velocity, X, Zfull, Z, zp, dx, dz, S, Pxz,
            )  # fmt: skip
        if gate > 0.0:
            m = gate_rows(z, idx, m, zp, S, Pxz, angle_z, wrap_z, gate, gate_open)
    if m > 0:
        if not cholesky_into(S, Ls, m):
            return 2, np.nan, 0, np.nan, Pp
        log_det = 0.0
        for a in range(m):
            log_det += math.log(Ls[a, a])
        log_det *= 2.0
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
            return 2, np.nan, 0, np.nan, Pn
        for b in range(a, n):
            v = 0.5 * (Pn[a, b] + Pn[b, a])
            if not math.isfinite(v):
                return 2, np.nan, 0, np.nan, Pn
            Pn[a, b] = v
            Pn[b, a] = v
    return status, nis, m, log_det, Pn
