"""Load-aware models with the road friction coefficient as a state (``*_friction``).

``four_wheel_friction`` and ``bicycle_friction`` are ``four_wheel_load`` and
``bicycle_load`` with one more state, mu (dimensionless, the peak Fy / Fz of the
force-peak tyre of ``models.load_tyre``, shared by all tyres: it is the road's),
a slow random walk, mu_k = mu. Every sigma point evaluates the tyre with its own
mu (clipped to [``MU_MIN``, ``MU_MAX``] inside f and h, so a sigma point cannot
divide by zero); ``vehicle.tyre_friction`` is then the prior: mu's initial value and
what the pull-back returns to. The load-aware models' published stiffness reads mu
from the state the same way.

f and h are the load-aware models' own: the plain models' f (and the bicycle's h)
read mu from the state's last entry when the state has it (one pass over all the
sigma points, so the steer trigonometry and the shared slip angles are computed once).

Observability: at small slip dFy/dmu ~ 0 (Fy = c Fz alpha whatever mu), so the
filter's gain on mu is near zero in the linear range and mu keeps its value; it
moves only when the tyres are near the peak. Like the stiffness coefficients, mu is
frozen (its Kalman-gain row zeroed) while the excitation is below
``excitation_freeze_below`` (``ukf.step``: every state after the stiffness states).

In the moderately nonlinear range (a dry road at 0.5-0.8 g) dFy/dmu is no longer ~0
but the plant's tyre shape is not the filter's sine-arctan, so the update lets mu
drift below the road's (Ford dry circles: to 0.68-0.83) and the sideslip with it.
Two settings act on mu in ``ukf.step`` (``friction_*``, read from ``pv.MU_*``;
mu's state index is the kernel constant ``MU_STATE_INDEX``):

- ``friction_reversion_time`` T > 0: mean reversion to the prior mu0 = x0[mu],
  ``mu_next``: mu <- mu + (dt / T) (mu0 - mu) on the prior mean before the predict
  (the deterministic part of mu_k = mu + dt/T (mu0 - mu) in f; its effect on the
  covariance, a factor (1 - dt/T)^2 ~ 1, is neglected). Near the limit the
  measurement holds mu at the road's against the pull (a steady-state bias of
  about the update's pull over T); in the moderate range it brings mu back.
- ``friction_adapt_saturation`` s > 0: mu's gain row is zeroed, and the reversion
  only applies, while ``peak_saturation`` (the most saturated tyre's
  ``load_tyre.saturation`` at the estimate) is below s.

Body frame REP-103, SI units.
"""

from __future__ import annotations

import numba

from vehicle_state_estimator.models import bicycle as bi
from vehicle_state_estimator.models import bicycle_load as bl
from vehicle_state_estimator.models import four_wheel as fw
from vehicle_state_estimator.models import four_wheel_load as fl
from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.models.base import ModelSpec
from vehicle_state_estimator.signals import FloatArray

MU_MIN = lt.FRICTION_MIN
"""Smallest mu a sigma point evaluates the tyre with."""
MU_MAX = lt.FRICTION_MAX
"""Largest mu a sigma point evaluates the tyre with."""
MU_FW = fw.MU
"""Index of mu in the four-wheel state."""
MU_BI = bi.MU
"""Index of mu in the bicycle state."""
assert MU_FW == fl.MODEL.n_state and MU_BI == bl.MODEL.n_state

clipped = lt.friction_clipped
"""Mu clipped to [MU_MIN, MU_MAX]."""


@numba.njit(cache=True, fastmath=False)
def mu_next(mu: float, mu0: float, rate: float) -> float:
    """Mu pulled toward ``mu0``: mu + min(max(rate, 0), 1) (mu0 - mu), rate = dt / T."""
    return mu + min(max(rate, 0.0), 1.0) * (mu0 - mu)


@numba.njit(cache=True, fastmath=False)
def peak_saturation(
    x: FloatArray, slip: FloatArray, stiff: tuple, stiff_axle: tuple, mu_state: int, cs: float
) -> float:
    """Saturation of the most saturated tyre, 0 linear .. 1 at the force peak.

    ``load_tyre.saturation`` at the axle slip angle ``slip[axle]`` (rad, the model's
    ``slip_point``) with each stiffness state's coefficient c = x[stiff[k]] (1/rad)
    and mu = x[mu_state] (clipped): 1 - cos(Cs atan(B a)) / (1 + (B a)^2),
    B = c / (Cs mu), which does not depend on the load.
    """
    mu = clipped(x[mu_state])
    worst = 0.0
    for k in range(len(stiff)):
        a = slip[stiff_axle[k]]
        worst = max(worst, lt.saturation(a, 1.0, x[stiff[k]], mu, cs))
    return worst


# Chosen on the Ford Escort tuning runs (circle, limit, step; published R): P0 sigma
# 0.3 / 0.1 and Q 1e-8 / 1e-7 / 1e-6 per step; sigma 0.05 with Q 1e-7 cost the dry
# circle least (the larger ones let mu fall to 0.6 on the dry circle entry).
MU_PROCESS_NOISE = 1e-7
"""Random walk of mu per 1 ms step (sigma 0.01 per second)."""
MU_INITIAL = 1.0
"""Default mu entry of the initial state; ``FilterSettings`` replaces it by
``vehicle.tyre_friction`` (the prior, and what ``friction_reversion_time`` pulls back to)."""
MU_INITIAL_VARIANCE = 0.05**2


STIFFNESS_PROCESS_NOISE = 2e-2
"""Random walk of each coefficient c per 1 ms step, (1/rad)^2 (2x the ``*_load`` one).

Chosen on the Ford Escort tuning runs (both noise presets) among 1e-2, 2e-2, 3e-2 with
the mu state: the largest worst case over all runs of those that leave no run with
the published R more than 0.01 deg worse than the ``*_load`` configuration
(docs/accuracy.md). The adaptive R slows it down when the innovations show noisier
forces (``ukf.adaptation.scaled_noise``)."""


def _extended(base: ModelSpec, name: str, **functions: object) -> ModelSpec:
    """``base`` with mu appended to the state and ``functions`` replaced."""
    fields = {f: getattr(base, f) for f in base.__dataclass_fields__}
    q = list(base.default_process_noise)
    for i in base.stiffness_states:
        q[i] = STIFFNESS_PROCESS_NOISE
    fields.update(
        name=name,
        state_names=(*base.state_names, "mu"),
        state_units=(*base.state_units, "1"),
        default_process_noise=(*q, MU_PROCESS_NOISE),
        default_initial_state=(*base.default_initial_state, MU_INITIAL),
        default_initial_covariance=(*base.default_initial_covariance, MU_INITIAL_VARIANCE),
        **functions,
    )
    return ModelSpec(**fields)


# f and h are the load-aware models' own: they read mu from the appended column
# (``four_wheel.process_points``, ``bicycle.process_points`` / ``measure_point``).
FOUR_WHEEL = _extended(fl.MODEL, "four_wheel_friction")
BICYCLE = _extended(bl.MODEL, "bicycle_friction")
