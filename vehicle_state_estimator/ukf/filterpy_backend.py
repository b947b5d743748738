"""Backend "filterpy": filterpy.kalman.UnscentedKalmanFilter on the same models.

Used as the independent reference (tests, benchmark). Same f and h (the model's
numba functions, called per sigma point as filterpy does), same Merwe scaling,
same Q (the caller's already dt-scaled Q), same masking (the reduced h and
R[rows, rows] are handed to ``update`` per step), same health rules: the
sigma-point square root symmetrises and, on failure, repairs like the other
backends; stiffness clamp and angle wrap after the update. Freezing zeroes the
stiffness rows of filterpy's gain and recomputes x and P from filterpy's
prior, gain, innovation and S with the arbitrary-gain covariance formula.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf import health
from vehicle_state_estimator.ukf.backend import StepInputs, StepResult, UkfProblem


class FilterpyUkf:
    """Backend "filterpy"."""

    def __init__(self, problem: UkfProblem) -> None:
        self._pb = problem
        self._repaired = False
        self._angle_z = problem.angle_z
        spec = problem.spec
        scale = problem.weights.gamma**2  # n + lambda
        self._scale = scale
        # filterpy computes its own weights and points from the same scaling.
        points = MerweScaledSigmaPoints(
            problem.n,
            alpha=problem.scaling.alpha,
            beta=problem.scaling.beta,
            kappa=problem.scaling.kappa,
            sqrt_method=self._sqrt,
        )
        self._points = points
        residual_x = self._residual_x if problem.angle_x.any() else np.subtract
        x_mean = self._x_mean if problem.angle_x.any() else None
        self._ukf = UnscentedKalmanFilter(
            dim_x=problem.n,
            dim_z=problem.m,
            dt=1e-3,
            hx=self._hx,
            fx=self._fx,
            points=points,
            x_mean_fn=x_mean,
            residual_x=residual_x,
            residual_z=self._residual_z,
        )
        self._ukf.R = problem.R.copy()
        self._f = spec.process
        self._h = spec.measure

    # --- callbacks handed to filterpy
    def _fx(self, x: FloatArray, dt: float, u: FloatArray, p: FloatArray) -> FloatArray:
        return self._f(x, u, p, dt)

    def _hx(self, x: FloatArray, u: FloatArray, p: FloatArray, mask: np.ndarray) -> FloatArray:
        return self._h(x, u, p, self._pb.measure_velocity)[mask]

    def _sqrt(self, a: FloatArray) -> FloatArray:
        """Upper factor U, U^T U = a (filterpy's convention), repairing once if needed."""
        a = health.symmetrise(a)
        low = health.try_cholesky(a)
        if low is None:
            if not np.all(np.isfinite(a)):
                raise np.linalg.LinAlgError("non-finite covariance")
            p = health.repair_covariance(a / self._scale, self._pb.fallback_variance)
            low = health.try_cholesky(p * self._scale)
            if low is None:
                raise np.linalg.LinAlgError("covariance repair failed")
            self._repaired = True
        return low.T

    def _residual_x(self, a: FloatArray, b: FloatArray) -> FloatArray:
        d = np.subtract(a, b)
        d[self._pb.angle_x] = health.wrap_angle(d[self._pb.angle_x])
        return d

    def _residual_z(self, a: FloatArray, b: FloatArray) -> FloatArray:
        d = np.subtract(a, b)
        d[self._angle_z] = health.wrap_angle(d[self._angle_z])
        return d

    def _x_mean(self, sigmas: FloatArray, wm: FloatArray) -> FloatArray:
        x = np.dot(wm, sigmas)
        x[self._pb.angle_x] = health.wrap_angle(x[self._pb.angle_x])
        return x

    def step(self, x: FloatArray, P: FloatArray, inputs: StepInputs) -> StepResult:
        """One filterpy predict + update on the masked rows."""
        u, p, dt, z, mask, Q, freeze = inputs
        pb = self._pb
        ukf = self._ukf
        self._repaired = False
        ukf.x = np.array(x, dtype=float)
        ukf.P = health.symmetrise(np.array(P, dtype=float))
        ukf.Q = Q
        used = int(mask.sum())
        nis = np.nan
        log_det = np.nan
        try:
            with np.errstate(all="ignore"):
                ukf.predict(dt=dt, u=u, p=p)
                if used:
                    self._angle_z = pb.angle_z[mask]
                    ukf.update(z[mask], R=pb.R[np.ix_(mask, mask)], u=u, p=p, mask=mask)
                    nis = float(ukf.y @ ukf.SI @ ukf.y)
                    log_det = float(np.linalg.slogdet(ukf.S)[1])
                    if freeze.any():
                        K = ukf.K.copy()
                        pxz = ukf.K @ ukf.S
                        K[freeze, :] = 0.0
                        ukf.x = ukf.x_prior + K @ ukf.y
                        ukf.P = ukf.P_prior - K @ pxz.T - pxz @ K.T + K @ ukf.S @ K.T
        except (np.linalg.LinAlgError, ValueError):
            return StepResult(
                np.array(x, dtype=float), np.array(P, dtype=float), health.FAILED, np.nan, 0
            )
        xn = np.array(ukf.x, dtype=float)
        xn[pb.angle_x] = health.wrap_angle(xn[pb.angle_x])
        xn = np.clip(xn, pb.lo, pb.hi)
        Pn = health.symmetrise(np.array(ukf.P, dtype=float))
        if not (np.all(np.isfinite(xn)) and np.all(np.isfinite(Pn))):
            return StepResult(np.array(x, dtype=float), Pn, health.FAILED, np.nan, 0)
        status = health.REPAIRED if self._repaired else health.OK
        return StepResult(xn, Pn, status, nis, used, log_det)
