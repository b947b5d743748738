"""Vehicles the simulator supports and the rigid-body parameters an estimator needs.

The plant is the commonroad multibody model (``vehiclemodels.vehicle_dynamics_mb``).
Its parameter sets are ``parameters_vehicle1`` (Ford Escort), ``parameters_vehicle2``
(BMW 320i) and ``parameters_vehicle3`` (VW Vanagon), as their docstrings and YAML
headers state.

What the plant uses (read from ``vehicle_dynamics_mb``):

- Longitudinal motion: ``dVx/dt = sumX / m + r*Vy`` with ``m`` the total mass
  (``m = m_s + m_uf + m_ur``).
- Yaw: ``dr/dt = (sumN + I_xz_s/I_Phi_s*sumL) / (I_z - I_xz_s^2/I_Phi_s)``; all three
  vehicles have ``I_xz_s = 0``, so the yaw inertia of the whole car is ``I_z``
  (the YAML calls it the sprung-mass yaw inertia, but it is the only one in the
  yaw equation; the unsprung masses have no yaw degree of freedom).
- Wheel positions: front axle ``a`` ahead of and rear axle ``b`` behind the
  reference point (the sprung-mass CoG, which is also where ``Vx``, ``Vy`` and the
  sideslip are defined); tracks ``T_f`` and ``T_r``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from vehiclemodels.parameters_vehicle1 import parameters_vehicle1
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
from vehiclemodels.parameters_vehicle3 import parameters_vehicle3
from vehiclemodels.vehicle_parameters import VehicleParameters

VEHICLE_LOADERS: dict[str, Callable[[], VehicleParameters]] = {
    "ford_escort": parameters_vehicle1,
    "bmw_320i": parameters_vehicle2,
    "vw_vanagon": parameters_vehicle3,
}
"""Supported vehicle names -> commonroad parameter-set loader."""


@dataclass(frozen=True)
class EstimatorParameters:
    """Rigid-body parameters of one vehicle as the plant uses them, SI units.

    Attributes:
        name: vehicle name (a key of ``VEHICLE_LOADERS``).
        mass: total mass m (sprung + both unsprung), kg.
        yaw_inertia: yaw inertia about the CoG, Iz, kg m^2.
        lf: CoG to front axle, m.
        lr: CoG to rear axle, m.
        track_front: front track width, m.
        track_rear: rear track width, m.
    """

    name: str
    mass: float
    yaw_inertia: float
    lf: float
    lr: float
    track_front: float
    track_rear: float

    def parameter_values(self) -> dict[str, float]:
        """The ``vehicle.*`` block of the estimator's parameters for this vehicle."""
        return {
            "vehicle.mass": self.mass,
            "vehicle.yaw_inertia": self.yaw_inertia,
            "vehicle.cog_to_front_axle": self.lf,
            "vehicle.cog_to_rear_axle": self.lr,
            "vehicle.track_front": self.track_front,
            "vehicle.track_rear": self.track_rear,
        }


CAMBER_THRUST_TERMS = ("p_hy1", "p_hy3", "p_vy1", "p_vy3")
"""The commonroad lateral tyre's camber terms. ``formula_lateral`` shifts the curve by
``S_hy = sign(gamma) (p_hy1 + p_hy3 |gamma|)`` (rad) and ``S_vy = sign(gamma) Fz (p_vy1 +
p_vy3 |gamma|)`` (N): a force that switches with the sign of the camber (p_hy1, p_vy1)
plus one proportional to it (p_hy3, p_vy3)."""


def static_wheel_load(p: VehicleParameters) -> float:
    """Mean static wheel load m g / 4 of a parameter set, N."""
    return float(p.m) * 9.81 / 4.0


def plant_parameters(
    vehicle: str,
    mu: float = 1.0,
    steer_rate_max: float | None = None,
    load_degression: float = 0.0,
    camber_thrust: bool = True,
    cog_height: float = 0.0,
) -> VehicleParameters:
    """Return a fresh commonroad parameter set, friction and steer-rate limit applied.

    The package has no friction parameter; ``mu`` scales the peak coefficients of
    the Pacejka tyre: ``p_dy1 *= mu`` (lateral) and ``p_dx1 *= mu`` (longitudinal).
    ``load_degression`` = d > 0 makes the lateral slip stiffness degressive in the
    load, ``K_y = p_ky1 Fz (1 - d (Fz/Fz0 - 1))`` with Fz0 = ``static_wheel_load``
    (see ``tyres``); 0 keeps the package's tyre (stiffness proportional to Fz).
    ``camber_thrust`` False zeroes every camber term of the lateral tyre
    (``CAMBER_THRUST_TERMS``): a diagnostic plant variant whose tyres produce no
    lateral force from camber, used to show how much of the estimators' error comes
    from camber thrust, which their tyre models do not have (docs/accuracy.md).

    Args:
        vehicle: a key of ``VEHICLE_LOADERS``.
        mu: road friction scale, 1.0 = the package's dry-road tyre.
        steer_rate_max: road-wheel steer-rate limit, rad/s (the package clips at
            0.4 rad/s); None keeps the package value.
        load_degression: d, - (0 = the package's tyre).
        camber_thrust: keep the package's camber terms (False: zero them).
        cog_height: sprung-mass CoG height ``h_s``, m (0 keeps the package value);
            the whole car's ``h_cg`` moves by m_s / m times the change.

    Returns:
        A new ``VehicleParameters`` (never shared with another caller).

    Raises:
        ValueError: unknown vehicle, non-positive mu or load_degression outside [0, 1).
    """
    if vehicle not in VEHICLE_LOADERS:
        raise ValueError(f"unknown vehicle {vehicle!r}; choose from {sorted(VEHICLE_LOADERS)}")
    if not mu > 0.0:
        raise ValueError(f"mu must be positive, got {mu}")
    if not 0.0 <= load_degression < 1.0:
        raise ValueError(f"load_degression must be in [0, 1), got {load_degression}")
    p = VEHICLE_LOADERS[vehicle]()
    if load_degression > 0.0:
        p.tire.vse_load_degression = float(load_degression)
        p.tire.vse_nominal_load = static_wheel_load(p)
    if not camber_thrust:
        for name in CAMBER_THRUST_TERMS:
            setattr(p.tire, name, 0.0)
    p.tire.p_dy1 *= mu
    p.tire.p_dx1 *= mu
    if cog_height > 0.0:
        # the whole car's CoG (h_cg, which the multibody plant does not read but the
        # simulated logger's load transfer does) moves with the sprung mass
        p.h_cg += (p.m_s / p.m) * (float(cog_height) - p.h_s)
        p.h_s = float(cog_height)
    if steer_rate_max is not None:
        p.steering.v_max = float(steer_rate_max)
        p.steering.v_min = -float(steer_rate_max)
    return p


def estimator_parameters(vehicle: str) -> EstimatorParameters:
    """Return the rigid-body parameters an estimator needs for ``vehicle``.

    Args:
        vehicle: a key of ``VEHICLE_LOADERS``.

    Returns:
        mass = ``m``, yaw_inertia = ``I_z``, lf = ``a``, lr = ``b``,
        track_front = ``T_f``, track_rear = ``T_r`` of the commonroad set.
    """
    p = plant_parameters(vehicle)
    return EstimatorParameters(
        name=vehicle,
        mass=float(p.m),
        yaw_inertia=float(p.I_z),
        lf=float(p.a),
        lr=float(p.b),
        track_front=float(p.T_f),
        track_rear=float(p.T_r),
    )


def all_estimator_parameters() -> dict[str, EstimatorParameters]:
    """Return ``estimator_parameters`` of every supported vehicle, keyed by name."""
    return {name: estimator_parameters(name) for name in VEHICLE_LOADERS}
