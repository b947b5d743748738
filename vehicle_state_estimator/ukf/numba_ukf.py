"""Backend "numba": the compiled ``ukf_step`` of the model (``ukf.kernel``), settings constants."""

from __future__ import annotations

import numpy as np

from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.backend import StepInputs, StepResult, UkfProblem
from vehicle_state_estimator.ukf.kernel import StepBuffers, make_kernel
from vehicle_state_estimator.ukf.layout import work_size


class NumbaUkf:
    """Backend "numba": one predict + masked update per call, one compiled kernel per model.

    The constants (R, weights, flags, clamps) are the estimator step's ``consts``
    (``StepBuffers``); the scratch is kept between calls (the results are fresh arrays).
    """

    def __init__(self, problem: UkfProblem) -> None:
        self._pb = problem
        self._step = make_kernel(problem.spec).ukf_step
        self._consts = StepBuffers(problem.settings, problem).consts
        self._work = np.empty(work_size(problem.n, problem.m))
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
        return StepResult(*self._step(x, P, u, p, dt, z, mask, Q, freeze, self._consts, self._work))
