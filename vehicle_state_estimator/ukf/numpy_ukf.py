"""The readable backend: the UKF of the package in vectorised numpy.

One step (additive noise, Merwe sigma points, filterpy's ordering):

  predict:  chi = sigma(x, P);  chi_f = f(chi, u, dt)
            x- = sum Wm chi_f;  P- = sum Wc (chi_f - x-)(chi_f - x-)^T + Q
  update:   chi = sigma(x-, P-) (fresh points);  zeta = h(chi)[rows present]
            z- = sum Wm zeta;  S = sum Wc (zeta - z-)(..)^T + R[rows, rows]
            Pxz = sum Wc (chi - x-)(zeta - z-)^T;  K = Pxz S^-1;  y = z - z-
            x+ = x- + K y;  P+ = P- - K S K^T
            (with frozen rows of K zeroed: P+ = P- - K Pxz^T - Pxz K^T + K S K^T,
            the covariance of an arbitrary gain)
  health:   P symmetrised before each factorisation, repaired once on failure;
            wrapped angles in every residual; stiffness states clamped.
"""

from __future__ import annotations

import numpy as np

from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf import health
from vehicle_state_estimator.ukf.backend import StepInputs, StepResult, UkfProblem
from vehicle_state_estimator.ukf.sigma_points import sigma_points


def factor_or_repair(
    p: FloatArray, fallback: FloatArray
) -> tuple[FloatArray, FloatArray | None, int]:
    """Symmetrise p and factor it; repair once on failure. Returns (P, L or None, status)."""
    p = health.symmetrise(p)
    low = health.try_cholesky(p)
    if low is not None:
        return p, low, health.OK
    if not np.all(np.isfinite(p)):
        return p, None, health.FAILED
    p = health.repair_covariance(p, fallback)
    low = health.try_cholesky(p)
    return p, low, (health.REPAIRED if low is not None else health.FAILED)


class NumpyUkf:
    """Backend "numpy"."""

    def __init__(self, problem: UkfProblem) -> None:
        self._pb = problem
        self._f = problem.spec.process  # the model's numba f and h, over all sigma points
        self._h = problem.spec.measure

    def _dx(self, a: FloatArray, b: FloatArray) -> FloatArray:
        d = a - b
        if self._pb.angle_x.any():
            d[..., self._pb.angle_x] = health.wrap_angle(d[..., self._pb.angle_x])
        return d

    def step(self, x: FloatArray, P: FloatArray, inputs: StepInputs) -> StepResult:
        """One predict + masked update (see the module docstring)."""
        u, p, dt, z, mask, Q, freeze = inputs
        pb = self._pb
        wm, wc, gamma = pb.weights
        with np.errstate(all="ignore"):
            P0, low, st0 = factor_or_repair(P, pb.fallback_variance)
            if low is None:
                return StepResult(x.copy(), P0, health.FAILED, np.nan, 0)
            chi_f = self._f(sigma_points(x, low, gamma), u, p, dt)
            xp = wm @ chi_f
            xp[pb.angle_x] = health.wrap_angle(xp[pb.angle_x])
            d = self._dx(chi_f, xp)
            Pp = (d.T * wc) @ d + Q
            Pp, low, st1 = factor_or_repair(Pp, pb.fallback_variance)
            status = max(st0, st1)
            if low is None:
                return StepResult(x.copy(), Pp, health.FAILED, np.nan, 0)
            xn, Pn, nis, used, log_det = xp, Pp, np.nan, int(mask.sum()), np.nan
            if used:
                chi = sigma_points(xp, low, gamma)
                zeta = self._h(chi, u, p, pb.measure_velocity)[:, mask]
                zp = wm @ zeta
                angle_z = pb.angle_z[mask]
                dz = zeta - zp
                dz[:, angle_z] = health.wrap_angle(dz[:, angle_z])
                S = (dz.T * wc) @ dz + pb.R[np.ix_(mask, mask)]
                Pxz = (self._dx(chi, xp).T * wc) @ dz
                ls = health.try_cholesky(S)
                if ls is None:
                    return StepResult(x.copy(), Pp, health.FAILED, np.nan, 0)
                K = np.linalg.solve(S, Pxz.T).T
                y = z[mask] - zp
                y[angle_z] = health.wrap_angle(y[angle_z])
                w = np.linalg.solve(ls, y)
                nis = float(w @ w)
                log_det = 2.0 * float(np.sum(np.log(np.diag(ls))))
                if freeze.any():
                    K[freeze, :] = 0.0
                    Pn = Pp - K @ Pxz.T - Pxz @ K.T + K @ S @ K.T
                else:
                    Pn = Pp - K @ S @ K.T
                xn = xp + K @ y
            xn = np.array(xn, dtype=float)
            xn[pb.angle_x] = health.wrap_angle(xn[pb.angle_x])
            xn = np.clip(xn, pb.lo, pb.hi)
            Pn = health.symmetrise(Pn)
        if not (np.all(np.isfinite(xn)) and np.all(np.isfinite(Pn))):
            return StepResult(x.copy(), Pn, health.FAILED, np.nan, 0)
        return StepResult(xn, Pn, status, nis, used, log_det)
