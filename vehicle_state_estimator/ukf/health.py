"""Covariance health: symmetrise, Cholesky with a success flag, repair, angle wrap.

Repair floors eigenvalues of the correlation-scaled covariance
D^-1 P D^-1 (D = sqrt(diag P)) at ``EIGEN_FLOOR``, so states of very different
units (rad^2 next to (N/rad)^2) are floored relative to their own variance.
A non-positive or non-finite variance on the diagonal is replaced by the
fallback (initial) variance and that state's correlations are dropped.
``sqrt_or_repair`` is the numba square root of the UKF core (symmetrise, factor,
repair once). Both a numpy version (numpy/filterpy backends) and numba versions (the fast
kernel) are here; they implement the same maths.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.signals import FloatArray

EIGEN_FLOOR = 1e-9
"""Smallest eigenvalue of the repaired correlation matrix."""

OK = 0
REPAIRED = 1
FAILED = 2


def wrap_angle(a: FloatArray | float) -> FloatArray | float:
    """Wrap angles (rad) to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a), 2.0 * np.pi)


def symmetrise(p: FloatArray) -> FloatArray:
    """(P + P^T) / 2."""
    return 0.5 * (p + p.T)


def try_cholesky(p: FloatArray) -> FloatArray | None:
    """Lower Cholesky factor of p, or None when p is not positive definite / not finite."""
    if not np.all(np.isfinite(p)):
        return None
    try:
        return np.linalg.cholesky(p)
    except np.linalg.LinAlgError:
        return None


def repair_covariance(p: FloatArray, fallback_variance: FloatArray) -> FloatArray:
    """Nearest-ish positive definite covariance by correlation eigenvalue flooring (numpy)."""
    p = np.where(np.isfinite(p), p, 0.0)
    p = symmetrise(p)
    d = np.diag(p).copy()
    bad = ~(d > 0.0)
    d[bad] = fallback_variance[bad]
    p[bad, :] = 0.0
    p[:, bad] = 0.0
    s = np.sqrt(d)
    c = p / np.outer(s, s)
    np.fill_diagonal(c, 1.0)
    w, v = np.linalg.eigh(c)
    c = (v * np.maximum(w, EIGEN_FLOOR)) @ v.T
    return symmetrise(c * np.outer(s, s))


@numba.njit(cache=True)
def wrap_angle_scalar(a: float) -> float:
    """Wrap one angle (rad) to (-pi, pi] (numba)."""
    return math.pi - ((math.pi - a) % (2.0 * math.pi))


@numba.njit(cache=True)
def cholesky_into(a: FloatArray, out: FloatArray, n: int) -> bool:
    """Lower Cholesky factor of a[:n, :n] into out[:n, :n]; False if not PD or not finite.

    Numba. The leading n x n block: the update's S and Ls are laid out for every
    measurement row and the step's m rows are their leading block.
    """
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= out[j, k] * out[j, k]
        if not (s > 0.0) or not math.isfinite(s):
            return False
        d = math.sqrt(s)
        out[j, j] = d
        for i in range(j + 1, n):
            t = a[i, j]
            for k in range(j):
                t -= out[i, k] * out[j, k]
            out[i, j] = t / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@numba.njit(cache=True)
def repair_covariance_jit(p: FloatArray, fallback_variance: FloatArray) -> FloatArray:
    """Numba version of ``repair_covariance``."""
    n = p.shape[0]
    q = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            a = p[i, j]
            b = p[j, i]
            a = a if math.isfinite(a) else 0.0
            b = b if math.isfinite(b) else 0.0
            q[i, j] = 0.5 * (a + b)
    s = np.empty(n)
    for i in range(n):
        if q[i, i] > 0.0:
            s[i] = math.sqrt(q[i, i])
        else:
            s[i] = math.sqrt(fallback_variance[i])
            for j in range(n):
                q[i, j] = 0.0
                q[j, i] = 0.0
    c = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            c[i, j] = 1.0 if i == j else q[i, j] / (s[i] * s[j])
    w, v = np.linalg.eigh(c)
    for k in range(n):
        if w[k] < EIGEN_FLOOR:
            w[k] = EIGEN_FLOOR
    out = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            t = 0.0
            for k in range(n):
                t += v[i, k] * w[k] * v[j, k]
            t *= s[i] * s[j]
            out[i, j] = t
            out[j, i] = t
    return out


@numba.njit(cache=True)
def sqrt_or_repair(p: FloatArray, fallback: FloatArray, l: FloatArray) -> tuple[FloatArray, int]:
    """Symmetrise p, factor it into l; repair once on failure. Returns (p, status)."""
    n = p.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            a = 0.5 * (p[i, j] + p[j, i])
            p[i, j] = a
            p[j, i] = a
    if cholesky_into(p, l, n):
        return p, 0
    for i in range(n):
        for j in range(n):
            if not math.isfinite(p[i, j]):
                return p, 2
    p = repair_covariance_jit(p, fallback)
    if cholesky_into(p, l, n):
        return p, 1
    return p, 2
