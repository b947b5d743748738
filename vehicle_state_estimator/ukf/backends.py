"""Backend construction: the UKF named by the settings, and the estimator step using it.

``make_backend`` returns the ``UkfBackend`` ("numba", "numpy", "filterpy") with its
constants bound. ``make_step`` returns the estimator's step function for the settings:
the compiled per-model kernel (numba) or the same step template run as Python around
the reference backend's predict + update (numpy, filterpy).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.settings import FilterSettings
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf import health, step
from vehicle_state_estimator.ukf.backend import StepInputs, UkfBackend, UkfProblem
from vehicle_state_estimator.ukf.kernel import (
    StepBuffers,
    make_kernel,
    model_constants,
    python_estimator_step,
    specialise,
)


def make_backend(settings: FilterSettings) -> UkfBackend:
    """The backend named by ``settings.backend``, with its constants bound (and JIT warmed).

    Imported on use: filterpy (and its scipy) load only when asked for.
    """
    problem = UkfProblem.from_settings(settings)
    if settings.backend == "numpy":
        from vehicle_state_estimator.ukf.numpy_ukf import NumpyUkf

        return NumpyUkf(problem)
    if settings.backend == "filterpy":
        from vehicle_state_estimator.ukf.filterpy_backend import FilterpyUkf

        return FilterpyUkf(problem)
    from vehicle_state_estimator.ukf.numba_ukf import NumbaUkf

    return NumbaUkf(problem)


def backend_core(backend: UkfBackend) -> Callable[..., tuple[int, float, int, float, FloatArray]]:
    """``ukf.core.ukf_core_ws``'s signature around ``backend.step`` (for the Python step)."""

    def core_ws(
        x: FloatArray, P: FloatArray, u: FloatArray, p: FloatArray, dt: float, z: FloatArray,
        idx: FloatArray, m: int, Q: FloatArray, q_scale: float, R: FloatArray, wm: FloatArray,
        wc: FloatArray, gamma: float, angle_x: FloatArray, angle_z: FloatArray,
        h_sel: FloatArray, linear_h: bool, lo: FloatArray, hi: FloatArray, freeze: FloatArray,
        mv: bool, fallback: FloatArray, scratch: tuple, xn: FloatArray, Pn: FloatArray,
        gate: float, gate_open: FloatArray,
    ) -> tuple[int, float, int, float, FloatArray]:  # fmt: skip
        # gate > 0 is refused for these backends by FilterSettings (numba backend only)
        mask = np.zeros(z.shape[0], dtype=np.bool_)
        mask[idx[:m].astype(np.int64)] = True
        inputs = StepInputs(u.copy(), p.copy(), dt, z.copy(), mask, Q * q_scale, freeze != 0.0)
        res = backend.step(x.copy(), P.copy(), inputs)
        if res.status == health.FAILED:
            return health.FAILED, np.nan, 0, np.nan, res.P
        xn[:] = res.x
        Pn[:] = res.P
        return res.status, res.nis, res.used, res.log_det, Pn

    return core_ws


def make_step(settings: FilterSettings, buffers: StepBuffers) -> Callable[..., tuple]:
    """The estimator step of ``settings`` (``ukf.step.estimator_step``'s signature), warmed."""
    model = get_model(settings.model)
    if settings.backend == "numba":
        fn = make_kernel(model).estimator_step
    else:
        fn = python_estimator_step(model, backend_core(make_backend(settings)))
    zero4 = np.zeros(4)
    fn(
        step.START_FRESH,  # an int, as start_of gives: a bool would compile another signature
        zero4,
        zero4,
        zero4,
        zero4,
        10.0,
        0.0,
        10.0,
        0.0,
        1e-3,
        buffers.consts,
        buffers.mem.copy(),
        buffers.new_out(),
    )  # fmt: skip  (compilation / cache load now, on scratch state)
    return fn


def make_reinitialise(settings: FilterSettings) -> Callable[[FloatArray, FloatArray, float], None]:
    """``ukf.step.reinitialise`` of ``settings``'s model: compiled (numba) or as Python."""
    model = get_model(settings.model)
    if settings.backend == "numba":
        return make_kernel(model).reinitialise
    bind = model_constants(model)
    return specialise(step.reinitialise, model.name, jit=False, **bind)
