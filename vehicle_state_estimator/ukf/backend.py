"""What every UKF backend shares: the bound problem constants and the step result.

A backend is stateless apart from the constants of its ``UkfProblem``: the
estimator owns the state x and covariance P and passes them in at every step,
so the three backends are interchangeable and a retune is "build a new backend".
``ukf.backends.make_backend`` builds the one the settings name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from vehicle_state_estimator.models import ModelSpec, get_model
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.parameters import parameter_vector
from vehicle_state_estimator.settings import FilterSettings, UkfScaling
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.sigma_points import MerweWeights, merwe_weights


class StepInputs(NamedTuple):
    """What one predict + update takes besides the prior (x, P).

    Attributes:
        u: input vector of the model.
        p: parameter vector (``models.parameters``).
        dt: step, s.
        z: full measurement vector (rows outside ``mask`` are ignored).
        mask: bool per row of z: used in this update.
        Q: process noise of this step (already scaled by dt).
        freeze: bool per state: its Kalman-gain row is zeroed in this update.
    """

    u: FloatArray
    p: FloatArray
    dt: float
    z: FloatArray
    mask: np.ndarray
    Q: FloatArray
    freeze: np.ndarray


class StepResult(NamedTuple):
    """Outcome of one predict + update.

    Attributes:
        x: posterior state (the input state when status is FAILED).
        P: posterior covariance.
        status: health.OK, health.REPAIRED or health.FAILED (caller resets).
        nis: normalised innovation squared of the update (NaN if no update).
        used: number of measurement rows used.
        log_det: log det S of the update's innovation covariance (NaN if no update).
    """

    x: FloatArray
    P: FloatArray
    status: int
    nis: float
    used: int
    log_det: float = float("nan")


@dataclass(frozen=True, eq=False)
class UkfProblem:
    """Constants of one filter configuration, in the arrays the kernels want.

    Attributes:
        spec: the model.
        n, m, n_input: state / full measurement / input sizes.
        measure_velocity: the measurement variant.
        R: full measurement noise covariance (m x m).
        weights: Merwe weights and gamma.
        scaling: the Merwe parameters they come from.
        angle_x / angle_z: bool masks of wrapped state / measurement entries.
        h_sel / linear_h: state index of each measurement row and True when the
            model's h is that selection of states (h_sel -1 otherwise).
        lo / hi: clamp of each state (+-inf except the stiffness states), N/rad.
        fallback_variance: diag(P0), used when repair meets a non-positive variance.
        params_template: the kernel parameter vector with speed 0.
        settings: the settings these constants come from.
    """

    spec: ModelSpec
    n: int
    m: int
    n_input: int
    measure_velocity: bool
    R: FloatArray
    weights: MerweWeights
    scaling: UkfScaling
    angle_x: np.ndarray
    angle_z: np.ndarray
    h_sel: FloatArray
    linear_h: bool
    lo: FloatArray
    hi: FloatArray
    fallback_variance: FloatArray
    params_template: FloatArray
    settings: FilterSettings

    @classmethod
    def from_settings(cls, settings: FilterSettings) -> UkfProblem:
        """Bind the constants of ``settings``."""
        spec = get_model(settings.model)
        n = spec.n_state
        mv = settings.measure_velocity
        m = len(spec.measurement_names(mv))
        angle_x = np.zeros(n, dtype=np.bool_)
        angle_x[list(spec.angle_states)] = True
        angle_z = np.zeros(m, dtype=np.bool_)
        angle_z[list(spec.angle_measurements(mv))] = True
        lo = np.full(n, -np.inf)
        hi = np.full(n, np.inf)
        idx = list(spec.stiffness_states)
        lo[idx] = settings.stiffness_min * spec.stiffness_per_tyre
        hi[idx] = settings.stiffness_max * spec.stiffness_per_tyre
        sel = spec.measured_states(mv)
        return cls(
            spec=spec,
            n=n,
            m=m,
            n_input=len(spec.input_names),
            measure_velocity=mv,
            R=np.array(settings.measurement_noise, dtype=float),
            weights=merwe_weights(n, settings.ukf),
            scaling=settings.ukf,
            angle_x=angle_x,
            angle_z=angle_z,
            h_sel=np.array(sel if sel is not None else [-1] * m, dtype=float),
            linear_h=sel is not None,
            lo=lo,
            hi=hi,
            fallback_variance=np.diag(settings.initial_covariance).copy(),
            params_template=_params_template(settings),
            settings=settings,
        )


def _params_template(settings: FilterSettings) -> FloatArray:
    """The kernel parameter vector (speed 0) with the friction-state adaptation options.

    ``pv.MU_ADAPT_SATURATION`` / ``pv.MU_REVERSION_TIME`` are the settings'
    ``friction_adapt_saturation`` / ``friction_reversion_time`` (read by ``ukf.step``).
    """
    p = parameter_vector(settings.vehicle, 0.0)
    p[pv.MU_ADAPT_SATURATION] = settings.friction_adapt_saturation
    p[pv.MU_REVERSION_TIME] = settings.friction_reversion_time
    return p


class UkfBackend(Protocol):
    """One predict + masked update; never raises for bad numbers (status FAILED instead)."""

    def step(self, x: FloatArray, P: FloatArray, inputs: StepInputs) -> StepResult:
        """Predict over dt with process noise Q (already scaled), update with z[mask]."""
        ...
