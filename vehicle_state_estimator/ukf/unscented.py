"""The unscented transform pieces of the UKF core (numba): sigma points, residuals, h moments.

``sigma_update_moments`` is a template calling the model's ``measure_point`` as a
global, bound per model by ``ukf.kernel.make_kernel`` (as ``ukf.core.ukf_core_ws``).
Merwe points X_0 = x, X_k = x + gamma L_k, X_(n+k) = x - gamma L_k (L L^T = P); moments
zp = sum wm_i Z_i, Pzz = sum wc_i dz_i dz_i^T, Pxz = sum wc_i dx_i dz_i^T with
dz_i = Z_i - zp and dx_i = X_i - x (angle entries wrapped to (-pi, pi]).
"""

from __future__ import annotations

import numba

from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.health import wrap_angle_scalar


def measure_point(x: FloatArray, u: FloatArray, p: FloatArray, mv: bool, out: FloatArray) -> None:
    """Slot: the model's h of one state (bound by ``ukf.kernel.make_kernel``)."""
    raise NotImplementedError("bound per model by ukf.kernel.make_kernel")


@numba.njit(cache=True)
def sigma_points_into(x: FloatArray, L: FloatArray, gamma: float, X: FloatArray) -> None:
    """Merwe sigma points X_0 = x, X_k = x + gamma L_k, X_(n+k) = x - gamma L_k (rows of X)."""
    n = x.shape[0]
    for i in range(2 * n + 1):
        for j in range(n):
            X[i, j] = x[j]
    for k in range(n):
        for j in range(n):
            d = gamma * L[j, k]
            X[1 + k, j] += d
            X[1 + n + k, j] -= d


@numba.njit(cache=True, inline="always")
def row_residual_into(
    A: FloatArray, i: int, b: FloatArray, wrap: bool, angle: FloatArray, out: FloatArray
) -> None:
    """Residual A[i] - b into out, angles wrapped when ``wrap`` (no row view: no refcount)."""
    for j in range(out.shape[0]):
        out[j] = A[i, j] - b[j]
    if wrap:
        for j in range(out.shape[0]):
            if angle[j] != 0.0:
                out[j] = wrap_angle_scalar(out[j])


def sigma_update_moments(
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

    S must hold R[idx, idx] on entry (template: ``measure_point`` bound per model).
    """
    n = xp.shape[0]
    ns = 2 * n + 1
    sigma_points_into(xp, L, gamma, X)
    for i in range(ns):
        measure_point(X[i], u, p, mv, Zfull)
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
        row_residual_into(X, i, xp, wrap_x, angle_x, dx)
        w = wc[i]
        for a in range(m):
            wa = w * dz[a]
            for b in range(m):
                S[a, b] += wa * dz[b]
        for j in range(n):
            wx = w * dx[j]
            for a in range(m):
                Pxz[j, a] += wx * dz[a]
