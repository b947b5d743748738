"""The signals of one filter step, and the estimate a filter step returns.

These two records are the only data that cross the border between the step
assembler (which knows about topics, timing and staleness) and the estimator
(which knows about models and the UKF). Both are plain, ROS-free and frozen.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

WHEELS: tuple[str, str, str, str] = ("front_left", "front_right", "rear_left", "rear_right")
"""Wheel order of every per-wheel array in the package."""

AXLES: tuple[str, str] = ("front", "rear")
"""Axle order of every per-axle array (bicycle model)."""

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class VehicleSignals:
    """Everything measured at one filter step, SI units, REP-103 frames.

    A missing value is NaN: the estimator drops the matching measurement row
    (it never replaces a missing measurement by a guess).

    Attributes:
        stamp: time of the step, s (header stamp of the trigger message).
        dt: time since the previous step, s (> 0; the first step of a run uses
            the nominal sample time).
        speed: longitudinal speed Vx of the CoG from odometry, m/s.
        yaw_rate: yaw rate r about body z, rad/s, positive counter-clockwise.
        steer: road-wheel steer angles (FL, FR, RL, RR), rad, positive left.
        fx: longitudinal tyre forces in the wheel frame (FL, FR, RL, RR), N.
        fy: lateral tyre forces in the wheel frame (FL, FR, RL, RR), N, positive left.
        fz: vertical tyre forces (FL, FR, RL, RR), N, positive up (load).
        sensor_vx: Vx at the CoG from a velocity sensor (optical, GNSS/INS), m/s.
        sensor_vy: Vy at the CoG from the same sensor, m/s, positive left.
        stamp_ns: the exact header stamp, ns (-1 when not known).
    """

    stamp: float
    dt: float
    speed: float
    yaw_rate: float
    steer: FloatArray
    fx: FloatArray
    fy: FloatArray
    fz: FloatArray = field(default_factory=lambda: np.full(4, np.nan))
    sensor_vx: float = float("nan")
    sensor_vy: float = float("nan")
    stamp_ns: int = -1


@dataclass(frozen=True)
class FilterHealth:
    """What the estimator did at one step and how much to trust it.

    Attributes:
        held: True when the step was not run (speed below the minimum, bad dt);
            the state and covariance are those of the previous step.
        hold_reason: why the step was held, or "" when it ran.
        covariance_repaired: True when the covariance lost positive definiteness
            and was repaired (symmetrised, eigenvalues floored) at this step.
        reset: True when the filter re-initialised itself at this step (the
            repair was not enough, or a non-finite value appeared).
        nis: normalised innovation squared y' S^-1 y of this step's update (NaN
            when no update ran).
        nis_dof: number of measurement rows used in that update (chi-square
            degrees of freedom of ``nis``).
        measurements_used: names of the measurement rows used in the update.
        stiffness_observable: True when the lateral excitation is enough for
            the cornering stiffness to be identified (|slip angle| of every
            axle above the estimator's threshold).
        innovation_log_det: log det S of this step's update (S the innovation
            covariance of the rows used; NaN when no update ran).
        gated_rows: measurement rows refused by an innovation gate (() if none).
        excitation: stiffness excitation level in [0, 1] (NaN: not computed).
        steering_offset: front steering offset taken off the measured road-wheel
            angles at this step, rad (``steering_offset`` plus what the filter learnt;
            NaN on steps that did not run the filter).
        yaw_rate_bias: yaw-rate bias taken off the measured yaw rate at this step,
            rad/s (``yaw_rate_bias`` plus what the filter learnt; NaN on steps that
            did not run the filter).
        mass: the vehicle mass of this step's process model, kg (``vehicle.mass``, or
            the measured loads' with ``mass_from_loads_time``; NaN on steps that did
            not run the filter).
        lateral_force_offsets: the zero errors taken off each wheel's measured Fy at
            this step (FL, FR, RL, RR), N (learnt with
            ``lateral_force_offset_learning_time``, else 0; NaN on steps that did not
            run the filter).
    """

    held: bool = False
    hold_reason: str = ""
    covariance_repaired: bool = False
    reset: bool = False
    nis: float = float("nan")
    nis_dof: int = 0
    measurements_used: tuple[str, ...] = ()
    stiffness_observable: bool = False
    innovation_log_det: float = float("nan")
    gated_rows: tuple[str, ...] = ()
    excitation: float = float("nan")
    steering_offset: float = float("nan")
    yaw_rate_bias: float = float("nan")
    mass: float = float("nan")
    lateral_force_offsets: tuple[float, float, float, float] = (
        float("nan"),
        float("nan"),
        float("nan"),
        float("nan"),
    )


@dataclass(frozen=True)
class Estimate:
    """The estimator's output at one step, SI units, REP-103 body frame.

    Attributes:
        stamp: time of the estimate, s (= the step's stamp).
        sideslip: CoG sideslip angle beta = atan2(Vy, Vx), rad.
        sideslip_variance: variance of ``sideslip``, rad^2.
        velocity: (Vx, Vy, r) at the CoG in the body frame: m/s, m/s, rad/s.
        velocity_covariance: 3x3 covariance of ``velocity``.
        cornering_stiffness: tyre name -> cornering stiffness, N/rad (positive).
            Keys are ``WHEELS`` (four-wheel model) or ``AXLES`` (bicycle model).
        cornering_stiffness_variance: same keys, variance, (N/rad)^2.
        state: the filter state vector, in ``state_names`` order.
        covariance: the filter state covariance.
        state_names: names of the state entries.
        health: what happened at this step.
        stamp_ns: the exact stamp, ns (the pipeline sets it from the step's header stamp).
        tyre_slope: same keys as ``cornering_stiffness``, each tyre's instantaneous
            cornering stiffness dFy/dalpha at the estimate, N/rad; None for a model
            without a force-peak tyre and on held or reset steps (``models.tyre_state``).
        tyre_saturation: same keys, 1 - tyre_slope / (c Fz): 0 in the linear range,
            1 at the force peak; None as ``tyre_slope``.
    """

    stamp: float
    sideslip: float
    sideslip_variance: float
    velocity: FloatArray
    velocity_covariance: FloatArray
    cornering_stiffness: dict[str, float]
    cornering_stiffness_variance: dict[str, float]
    state: FloatArray
    covariance: FloatArray
    state_names: tuple[str, ...]
    health: FilterHealth
    stamp_ns: int = -1
    tyre_slope: dict[str, float] | None = None
    tyre_saturation: dict[str, float] | None = None


_R = TypeVar("_R")
_new_object = object.__new__
_object_setattr = object.__setattr__


def record_from_fields(cls: type[_R], fields: dict[str, Any]) -> _R:
    """Fast construction of one of the records above (hot paths of the package).

    Equivalent to ``cls(**fields)`` when ``fields`` names every field (defaults
    included) with a value of the declared kind: the instance's ``__dict__`` is
    ``fields`` itself (do not reuse the dict). ~3x cheaper than the generated
    __init__ of a frozen dataclass, which pays one object.__setattr__ per field.
    The records stay frozen (assignment raises FrozenInstanceError).
    """
    obj = _new_object(cls)
    _object_setattr(obj, "__dict__", fields)
    return obj


for _cls in (VehicleSignals, FilterHealth, Estimate):  # what record_from_fields relies on
    assert "__slots__" not in vars(_cls) and not hasattr(_cls, "__post_init__"), _cls
