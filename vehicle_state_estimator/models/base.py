"""What a vehicle model declares, once: ``ModelSpec``.

A model is one module of this package that builds a ``ModelSpec`` (``MODEL``) and is
named by one line of the registry (``models/__init__.py``). The filter code
(``ukf/``, ``estimator.py``) reads sizes, indices and behaviour only from here.

The model functions are numba-jitted (callable from Python as well) and write into
caller-provided arrays; their signatures, with x (n,) state, X (N, n) sigma points,
u input, p the parameter vector of ``models.parameters``, mv the measure_velocity
variant flag:

- ``process_points(X, u, p, dt, out)``: f for every row of X into the rows of out.
- ``measure_point(x, u, p, mv, out)``: h of one state into out (full variant rows).
- ``step_inputs(sig, mv, u, z)``: the step's signals (``sig``, packed as below; per
  wheel, SI; NaN where missing) into u and z (NaN where a signal is missing).
- ``init_point(x, sig, mv)``: overwrite the measurable states of the initial state x
  from the first measurements (where finite).
- ``slip_point(x, u, p, out)``: the axle slip angles (front, rear), rad, into out (2,).
- ``pack_estimate(x, P, speed, velocity, vcov)``: (Vx, Vy, r) and its 3x3 covariance
  into velocity/vcov; returns (sideslip, sideslip variance).
- ``stiffness_point(x, u, p, out, scale)``: the published cornering stiffness of each
  stiffness state, N/rad, into out, and d(out)/d(state) into scale (the published
  variance is P_ii scale^2); the identity for models whose state is the stiffness.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from vehicle_state_estimator.signals import FloatArray, VehicleSignals

# --- the packed signals ``sig`` of one step (float64, SIG_SIZE entries; named offsets)
SIG_STEER = 0
"""Road-wheel steer, 4 entries (FL, FR, RL, RR), rad."""
SIG_FX = 4
"""Longitudinal tyre forces, wheel frame, 4 entries, N."""
SIG_FY = 8
"""Lateral tyre forces, wheel frame, 4 entries, N."""
SIG_FZ = 12
"""Wheel loads, 4 entries, N (NaN where missing; low-passed by the step when configured)."""
SIG_SPEED = 16
"""Measured longitudinal speed Vx, m/s."""
SIG_YAW_RATE = 17
"""Yaw rate r, rad/s."""
SIG_SENSOR_VX = 18
"""Velocity sensor Vx, m/s."""
SIG_SENSOR_VY = 19
"""Velocity sensor Vy, m/s."""
SIG_SIZE = 20


def pack_signals(s: VehicleSignals, out: FloatArray | None = None) -> FloatArray:
    """``s`` as the packed ``sig`` of the model functions (into ``out`` when given)."""
    sig = np.empty(SIG_SIZE) if out is None else out
    sig[SIG_STEER : SIG_STEER + 4] = s.steer
    sig[SIG_FX : SIG_FX + 4] = s.fx
    sig[SIG_FY : SIG_FY + 4] = s.fy
    sig[SIG_FZ : SIG_FZ + 4] = s.fz
    sig[SIG_SPEED] = s.speed
    sig[SIG_YAW_RATE] = s.yaw_rate
    sig[SIG_SENSOR_VX] = s.sensor_vx
    sig[SIG_SENSOR_VY] = s.sensor_vy
    return sig


FUNCTION_NAMES: tuple[str, ...] = (
    "process_points",
    "measure_point",
    "step_inputs",
    "init_point",
    "slip_point",
    "pack_estimate",
    "stiffness_point",
)
"""The model functions, by the names a model module defines them under (module docstring)."""

MODULE_NAMES: dict[str, str] = {
    "state_names": "STATE_NAMES",
    "state_units": "STATE_UNITS",
    "input_names": "INPUT_NAMES",
    "input_units": "INPUT_UNITS",
    "measurement_names_base": "MEASUREMENT_NAMES",
    "measurement_names_velocity": "MEASUREMENT_NAMES_VELOCITY",
    "measurement_units": "MEASUREMENT_UNITS",
    **{name: name for name in FUNCTION_NAMES},
}
"""``ModelSpec`` field -> the name a model module declares it under (``ModelSpec.of_module``)."""


@dataclass(frozen=True, eq=False)
class ModelSpec:
    """Everything the filter needs to know about one model.

    Attributes:
        name: settings name of the model.
        state_names / state_units: state vector, in order.
        input_names / input_units: input vector u, in order.
        measurement_names_base / measurement_names_velocity: full measurement vector
            without and with the velocity sensor (``measure_velocity``).
        measurement_units: unit of each measurement name.
        angle_states: state indices wrapped to (-pi, pi].
        angle_measurements_velocity: measurement indices wrapped (velocity variant;
            the base variant wraps none).
        stiffness_states: indices of the cornering stiffness states.
        stiffness_keys: ``Estimate.cornering_stiffness`` key of each stiffness state.
        axle_of_stiffness: axle (0 front, 1 rear) of each stiffness state.
        stiffness_per_tyre: tyres per stiffness state (the settings' limits are per tyre).
        speed_state: index of the Vx state, or -1 when Vx is the step's measured
            speed (then a step without a finite speed is held).
        measured_states_base / measured_states_velocity: when h(x) = x[sel] (a
            selection of states), sel per variant; None otherwise (the UKF then uses
            the exact moments of a selection instead of sigma points through h).
        process_points ... stiffness_point: the numba model functions (module docstring).
        default_process_noise / default_initial_state / default_initial_covariance:
            the published defaults (``settings.default_settings``).
        default_measurement_noise: callable(measure_velocity) -> diagonal of R.
    """

    name: str
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    measurement_names_base: tuple[str, ...]
    measurement_names_velocity: tuple[str, ...]
    measurement_units: dict[str, str]
    angle_states: tuple[int, ...]
    angle_measurements_velocity: tuple[int, ...]
    stiffness_states: tuple[int, ...]
    stiffness_keys: tuple[str, ...]
    axle_of_stiffness: tuple[int, ...]
    stiffness_per_tyre: float
    speed_state: int
    measured_states_base: tuple[int, ...] | None
    measured_states_velocity: tuple[int, ...] | None
    process_points: Any
    measure_point: Any
    step_inputs: Any
    init_point: Any
    slip_point: Any
    pack_estimate: Any
    stiffness_point: Any
    default_process_noise: tuple[float, ...]
    default_measurement_noise: Callable[[bool], tuple[float, ...]]
    default_initial_state: tuple[float, ...]
    default_initial_covariance: tuple[float, ...]

    @classmethod
    def of_module(cls, namespace: Mapping[str, Any], **fields: Any) -> ModelSpec:
        """The spec of a model module: its ``MODULE_NAMES`` declarations plus ``fields``.

        ``namespace`` is the module's ``globals()``; a model module declares its names,
        units and functions once, under the names of ``MODULE_NAMES``.
        """
        declared = {field: namespace[name] for field, name in MODULE_NAMES.items()}
        return cls(**declared, **fields)

    def __post_init__(self) -> None:
        n = len(self.state_names)
        if len(self.state_units) != n or len(self.input_units) != len(self.input_names):
            raise ValueError(f"model {self.name}: names and units differ in length")
        k = len(self.stiffness_states)
        if len(self.stiffness_keys) != k or len(self.axle_of_stiffness) != k:
            raise ValueError(f"model {self.name}: one key and one axle per stiffness state")
        for sel, names in (
            (self.measured_states_base, self.measurement_names_base),
            (self.measured_states_velocity, self.measurement_names_velocity),
        ):
            if sel is not None and len(sel) != len(names):
                raise ValueError(f"model {self.name}: measured_states needs one state per row")

    @property
    def n_state(self) -> int:
        """Length of the state vector."""
        return len(self.state_names)

    @property
    def mu_state(self) -> int:
        """Index of the road-friction state named "mu" (``*_friction`` models), -1 without one."""
        return self.state_names.index("mu") if "mu" in self.state_names else -1

    @property
    def yaw_rate_state(self) -> int:
        """Index of the yaw-rate state named "r", -1 without one."""
        return self.state_names.index("r") if "r" in self.state_names else -1

    @property
    def n_input(self) -> int:
        """Length of the input vector."""
        return len(self.input_names)

    def measurement_names(self, measure_velocity: bool) -> tuple[str, ...]:
        """Full measurement vector of the variant, in order."""
        if measure_velocity:
            return self.measurement_names_velocity
        return self.measurement_names_base

    def measurement_units_of(self, measure_velocity: bool) -> tuple[str, ...]:
        """Units of ``measurement_names(measure_velocity)``."""
        return tuple(self.measurement_units[k] for k in self.measurement_names(measure_velocity))

    def angle_measurements(self, measure_velocity: bool) -> tuple[int, ...]:
        """Measurement indices wrapped to (-pi, pi] in the variant."""
        return self.angle_measurements_velocity if measure_velocity else ()

    def measured_states(self, measure_velocity: bool) -> tuple[int, ...] | None:
        """State index of each measurement row when h is a selection of states, else None."""
        return self.measured_states_velocity if measure_velocity else self.measured_states_base

    def process(self, x: FloatArray, u: FloatArray, p: FloatArray, dt: float) -> FloatArray:
        """F of one state (n,) or many (N, n), as a new array (Python convenience)."""
        X = np.atleast_2d(np.asarray(x, dtype=float))
        out = np.empty_like(X)
        self.process_points(np.ascontiguousarray(X), u, p, dt, out)
        return out if np.ndim(x) == 2 else out[0]

    def measure(self, x: FloatArray, u: FloatArray, p: FloatArray, mv: bool) -> FloatArray:
        """H of one state (n,) or many (N, n), as a new array (Python convenience)."""
        X = np.atleast_2d(np.asarray(x, dtype=float))
        out = np.empty((X.shape[0], len(self.measurement_names(mv))))
        for i in range(X.shape[0]):
            self.measure_point(np.ascontiguousarray(X[i]), u, p, mv, out[i])
        return out if np.ndim(x) == 2 else out[0]

    def axle_slip_angles(self, x: FloatArray, u: FloatArray, p: FloatArray) -> FloatArray:
        """(front, rear) axle slip angles of one state, rad (Python convenience)."""
        out = np.empty(2)
        self.slip_point(np.asarray(x, dtype=float), u, p, out)
        return out
