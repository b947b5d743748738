"""The vehicle models of SPEC.md and their registry.

Each model is one module (``bicycle``, ``four_wheel``) building a ``ModelSpec``
(``models.base``) named ``MODEL``; ``MODELS`` maps the settings' model name to it.
Adding a model is one module and one ``register`` line below (or a ``register``
call from the code that defines it, as the tests do).
"""

from __future__ import annotations

from vehicle_state_estimator.models import (
    bicycle,
    bicycle_load,
    four_wheel,
    four_wheel_load,
    friction_state,
)
from vehicle_state_estimator.models.base import ModelSpec

MODELS: dict[str, ModelSpec] = {}
"""Model name -> model, in registration order."""


def register(model: ModelSpec) -> ModelSpec:
    """Make ``model`` known by its name (a second model of the same name is refused)."""
    known = MODELS.get(model.name)
    if known is not None and known is not model:
        raise ValueError(f"a model named {model.name!r} is already registered")
    MODELS[model.name] = model
    return model


register(bicycle.MODEL)
register(four_wheel.MODEL)
register(bicycle_load.MODEL)  # load-aware, force-peak tyre (accuracy options)
register(four_wheel_load.MODEL)
register(friction_state.BICYCLE)  # + road friction state
register(friction_state.FOUR_WHEEL)

PACKAGE_MODELS: tuple[str, ...] = tuple(MODELS)
"""The models this package ships (registered above); others come from a team's own module."""


def model_names() -> tuple[str, ...]:
    """Names of the registered models."""
    return tuple(MODELS)


def get_model(model: str) -> ModelSpec:
    """The ``ModelSpec`` of a model name; ValueError naming the known models otherwise."""
    try:
        return MODELS[model]
    except (KeyError, TypeError):
        raise ValueError(f"model must be one of {sorted(MODELS)}, got {model!r}") from None


def state_names(model: str) -> tuple[str, ...]:
    """State vector names of ``model`` (``FilterSettings.initial_state`` order)."""
    return get_model(model).state_names


def measurement_names(model: str, measure_velocity: bool = False) -> tuple[str, ...]:
    """Measurement vector names of ``model`` and variant (``measurement_noise`` order)."""
    return get_model(model).measurement_names(measure_velocity)


__all__ = [
    "MODELS",
    "PACKAGE_MODELS",
    "ModelSpec",
    "get_model",
    "measurement_names",
    "model_names",
    "register",
]
