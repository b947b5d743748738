"""The flat parameter vector the model kernels read (one layout for every model).

The numba kernels cannot take a dataclass, so the vehicle parameters and the
step's measured speed travel as one float64 vector with the indices below.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from vehicle_state_estimator.signals import FloatArray


class VehicleParameters(Protocol):
    """The vehicle values the models read (``settings.VehicleParameters``)."""

    mass: float
    yaw_inertia: float
    cog_to_front_axle: float
    cog_to_rear_axle: float
    track_front: float
    track_rear: float
    relaxation_length: float
    tyre_friction: float
    tyre_shape: float


MASS = 0
"""m, kg."""
YAW_INERTIA = 1
"""Iz, kg m^2."""
LF = 2
"""CoG to front axle, m."""
LR = 3
"""CoG to rear axle, m."""
TRACK_FRONT = 4
"""Ef, m."""
TRACK_REAR = 5
"""Er, m."""
RELAXATION_LENGTH = 6
"""Tyre relaxation length sigma, m (0: instantaneous tyre)."""
SPEED = 7
"""Measured longitudinal speed Vx of this step, m/s (bicycle model parameter)."""
TYRE_FRICTION = 8
"""Friction coefficient mu of the load-aware models' force-peak tyre, -."""
TYRE_SHAPE = 9
"""Shape factor Cs of that tyre, -."""
# friction-state adaptation options the step template (ukf.step) reads; set from the
# filter settings by ukf.backend (parameter_vector leaves them off). The state index of
# mu is a compile-time constant of the kernel (``ukf.kernel.model_constants``).
MU_ADAPT_SATURATION = 10
"""Saturation (0 linear .. 1 at the force peak) of the most saturated tyre below which
the Kalman gain of mu is zeroed (``friction_adapt_saturation``; 0 = mu always adapts)."""
MU_REVERSION_TIME = 11
"""Time constant of mu's pull back to its initial value while the gain is zeroed, s
(``friction_reversion_time``; 0 = none)."""
SIZE = 12


def parameter_vector(vehicle: VehicleParameters, speed: float = 0.0) -> FloatArray:
    """Pack the vehicle parameters and the measured speed (m/s) into the kernel layout."""
    p = np.empty(SIZE)
    p[MASS] = vehicle.mass
    p[YAW_INERTIA] = vehicle.yaw_inertia
    p[LF] = vehicle.cog_to_front_axle
    p[LR] = vehicle.cog_to_rear_axle
    p[TRACK_FRONT] = vehicle.track_front
    p[TRACK_REAR] = vehicle.track_rear
    p[RELAXATION_LENGTH] = vehicle.relaxation_length
    p[SPEED] = speed
    p[TYRE_FRICTION] = getattr(vehicle, "tyre_friction", 1.0)
    p[TYRE_SHAPE] = getattr(vehicle, "tyre_shape", 1.35)
    p[MU_ADAPT_SATURATION] = 0.0
    p[MU_REVERSION_TIME] = 0.0
    return p


# --- published measurement variances (SPEC.md "Tuning published in the study") ----
FORCE_MEASUREMENT_VARIANCE = 6.3458e3
"""SPEC force measurement variance, N^2 (sigma about 80 N)."""
BETA_MEASUREMENT_VARIANCE = 3.0e-6
"""Velocity variant, bicycle: beta sigma ~0.1 deg = 1.75e-3 rad -> 3e-6 rad^2 (optical sensor)."""
VY_MEASUREMENT_VARIANCE = 4.0e-4
"""Velocity variant, four-wheel: Vy sigma 0.02 m/s -> 4e-4 (m/s)^2."""
DEFAULT_TYRE_STIFFNESS = 6.0e4
"""Initial guess per tyre, N/rad (~1050 N/deg, a D-class sedan tyre); axle 1.2e5."""
