"""Backend "numba": the model's compiled ``ukf_step`` (``ukf.kernel``) with the constants bound."""

from __future__ import annotations

import numpy as np

from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.backend import StepInputs, StepResult, UkfProblem
from vehicle_state_estimator.ukf.kernel import make_kernel


class NumbaUkf:
    """Backend "numba": one predict + masked update per call, one compiled kernel per model."""

    def __init__(self, problem: UkfProblem) -> None:
        self._pb = problem
        self._step = make_kernel(problem.spec).ukf_step
        self.warm_up()

    def warm_up(self) -> None:
        """Run the kernel once on a harmless input so compilation/cache load happens now."""
        pb = self._pb
        n = pb.n
        x = np.zeros(n)
        x[0] = 10.0
        p = np.array(pb.params_template, dtype=float)
        p[pv.SPEED] = 10.0
        z = np.zeros(pb.m)
        mask = np.ones(pb.m, dtype=np.bool_)
        freeze = np.zeros(n, dtype=np.bool_)
        self.step(
            x, np.eye(n), StepInputs(np.zeros(pb.n_input), p, 1e-3, z, mask, np.eye(n), freeze)
        )

    def step(self, x: FloatArray, P: FloatArray, inputs: StepInputs) -> StepResult:
        """One predict (process noise Q for this step) + masked update."""
        u, p, dt, z, mask, Q, freeze = inputs
        pb = self._pb
        xn, Pn, status, nis, used, log_det = self._step(
            x, P, u, p, dt, z, mask, Q, 1.0, pb.R, pb.weights.wm, pb.weights.wc,
            pb.weights.gamma, pb.angle_x, pb.angle_z, pb.h_sel, pb.linear_h, pb.lo, pb.hi,
            freeze, pb.measure_velocity, pb.fallback_variance,
        )  # fmt: skip
        return StepResult(xn, Pn, status, nis, used, log_det)
