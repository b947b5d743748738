"""The vehicle models of SPEC.md, declared once: names, units, f and h.

Each model is one module (``bicycle``, ``four_wheel``) exposing the same names;
``MODELS`` maps the settings' model name to a ``ModelSpec`` bundling them, and
``state_names`` / ``measurement_names`` answer the parameter schema's questions
(list lengths) without building a filter.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

from vehicle_state_estimator.models import bicycle, four_wheel
from vehicle_state_estimator.signals import AXLES, WHEELS, FloatArray


@dataclass(frozen=True)
class ModelSpec:
    """Everything the filters need to know about one model.

    Attributes:
        name: settings name ("bicycle", "four_wheel").
        model_id: integer the numba kernel dispatches on.
        state_names / state_units: state vector, in order.
        input_names / input_units: input vector u, in order.
        angle_states: state indices wrapped to (-pi, pi].
        stiffness_states: indices of the cornering stiffness states.
        stiffness_keys: Estimate.cornering_stiffness keys, one per stiffness state.
        stiffness_per_tyre: tyres per stiffness state (limits are per tyre).
        process: numpy f(x, u, p, dt) for (n,) or (N, n) states.
        measure: numpy h(x, u, p, measure_velocity).
        axle_slip_angles: numpy (alpha_front, alpha_rear) of one state, rad.
        axle_of_stiffness: axle index (0 front, 1 rear) of each stiffness state.
    """

    name: str
    model_id: int
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    angle_states: tuple[int, ...]
    stiffness_states: tuple[int, ...]
    stiffness_keys: tuple[str, ...]
    stiffness_per_tyre: float
    process: Callable[[FloatArray, FloatArray, FloatArray, float], FloatArray]
    measure: Callable[[FloatArray, FloatArray, FloatArray, bool], FloatArray]
    axle_slip_angles: Callable[[FloatArray, FloatArray, FloatArray], FloatArray]
    axle_of_stiffness: tuple[int, ...]
    module: ModuleType

    @property
    def n_state(self) -> int:
        """Length of the state vector."""
        return len(self.state_names)

    def measurement_names(self, measure_velocity: bool) -> tuple[str, ...]:
        """Full measurement vector of the variant, in order."""
        if measure_velocity:
            return self.module.MEASUREMENT_NAMES_VELOCITY
        return self.module.MEASUREMENT_NAMES

    def measurement_units(self, measure_velocity: bool) -> tuple[str, ...]:
        """Units of ``measurement_names(measure_velocity)``."""
        return tuple(
            self.module.MEASUREMENT_UNITS[k] for k in self.measurement_names(measure_velocity)
        )

    def angle_measurements(self, measure_velocity: bool) -> tuple[int, ...]:
        """Measurement indices wrapped to (-pi, pi] (the bicycle's measured beta)."""
        return (0,) if (measure_velocity and self.name == "bicycle") else ()


MODELS: dict[str, ModelSpec] = {
    "bicycle": ModelSpec(
        name="bicycle",
        model_id=bicycle.MODEL_ID,
        state_names=bicycle.STATE_NAMES,
        state_units=bicycle.STATE_UNITS,
        input_names=bicycle.INPUT_NAMES,
        input_units=bicycle.INPUT_UNITS,
        angle_states=bicycle.ANGLE_STATES,
        stiffness_states=bicycle.STIFFNESS_STATES,
        stiffness_keys=AXLES,
        stiffness_per_tyre=bicycle.STIFFNESS_PER_TYRE,
        process=bicycle.process,
        measure=bicycle.measure,
        axle_slip_angles=bicycle.axle_slip_angles,
        axle_of_stiffness=(0, 1),
        module=bicycle,
    ),
    "four_wheel": ModelSpec(
        name="four_wheel",
        model_id=four_wheel.MODEL_ID,
        state_names=four_wheel.STATE_NAMES,
        state_units=four_wheel.STATE_UNITS,
        input_names=four_wheel.INPUT_NAMES,
        input_units=four_wheel.INPUT_UNITS,
        angle_states=four_wheel.ANGLE_STATES,
        stiffness_states=four_wheel.STIFFNESS_STATES,
        stiffness_keys=WHEELS,
        stiffness_per_tyre=four_wheel.STIFFNESS_PER_TYRE,
        process=four_wheel.process,
        measure=four_wheel.measure,
        axle_slip_angles=four_wheel.axle_slip_angles,
        axle_of_stiffness=(0, 0, 1, 1),
        module=four_wheel,
    ),
}


def get_model(model: str) -> ModelSpec:
    """The ``ModelSpec`` of a model name; ValueError naming the known models otherwise."""
    try:
        return MODELS[model]
    except KeyError:
        raise ValueError(f"model must be one of {sorted(MODELS)}, got {model!r}") from None


def state_names(model: str) -> tuple[str, ...]:
    """State vector names of ``model`` (``FilterSettings.initial_state`` order)."""
    return get_model(model).state_names


def measurement_names(model: str, measure_velocity: bool = False) -> tuple[str, ...]:
    """Measurement vector names of ``model`` and variant (``measurement_noise`` order)."""
    return get_model(model).measurement_names(measure_velocity)
