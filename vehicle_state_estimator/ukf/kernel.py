"""One compiled UKF kernel per model, built from the model's functions.

``make_kernel(model)`` binds the model's numba functions, sizes and index tuples
into the generic templates of ``ukf.core`` and ``ukf.step`` and compiles them:
``ukf_core_ws`` (predict + masked update in caller memory), ``ukf_step`` (the same
on fresh arrays, backend "numba") and ``estimator_step`` (the estimator's whole
numeric step). Sizes are compile-time constants; there is no dispatch on a model.

Binding is by the templates' globals rather than by closure: numba's on-disk cache
cannot key a closure over other jitted functions (it misses on every start), but a
copy of the template function with its own globals and a per-model name caches
like any module-level function. The name carries a hash of the bound functions'
code, the constants and the generic sources, so an edit of a model function or of
the UKF code gets a fresh cache entry (numba itself would only see an edit of the
template's own file).

Calling the compiled step from another numba function (a batch loop): write the
loop as a template calling ``step_views`` and ``step_on_views`` as globals and
``specialise`` it with those of ``make_kernel(model)``: ``views = step_views(consts,
mem, out)`` once, with ``StepBuffers(settings).consts / .mem / new_out()``, then
``step_on_views(..., consts, views)`` per step (the arguments of
``ukf.step.estimator_step`` up to dt). ``estimator_step`` is the same step building
the views on every call (what a Python caller uses).
"""

from __future__ import annotations

import functools
import hashlib
import types
from collections.abc import Callable
from typing import Any, NamedTuple, TypeVar

import numba
import numpy as np

from vehicle_state_estimator import numba_cache
from vehicle_state_estimator.models import ModelSpec
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.base import FUNCTION_NAMES
from vehicle_state_estimator.settings import FilterSettings
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf import adaptation, core, health, step, unscented
from vehicle_state_estimator.ukf import layout as lay
from vehicle_state_estimator.ukf.backend import UkfProblem


class Kernel(NamedTuple):
    """The per-model compiled functions (numba dispatchers)."""

    ukf_core_ws: Any
    ukf_step: Any
    estimator_step: Any
    sigma_update_moments: Any
    reinitialise: Any
    step_views: Any
    step_on_views: Any


def _fingerprint(value: Any) -> str:
    """Stable text of a bound value: code of a (jitted) function, repr of a constant."""
    fn = getattr(value, "py_func", value)
    if isinstance(fn, types.FunctionType):
        code = fn.__code__
        return f"{fn.__module__}.{fn.__qualname__}:{code.co_code.hex()}:{code.co_consts!r}"
    return repr(value)


def specialise(template: Callable, tag: str, *, jit: bool = True, **bind: Any) -> Any:
    """A copy of ``template`` whose globals ``bind`` replaces, numba-compiled unless not ``jit``.

    ``tag`` names the copy (``<template>__<tag>``, also its numba cache entry): give
    every distinct binding its own tag (``make_kernel`` uses model name + hash).
    """
    globs = dict(template.__globals__)
    globs.update(bind)
    fn = types.FunctionType(
        template.__code__, globs, template.__name__, template.__defaults__, template.__closure__
    )
    fn.__qualname__ = f"{template.__name__}__{tag}"
    fn.__doc__ = template.__doc__
    return numba.njit(cache=True)(fn) if jit else fn


def model_constants(model: ModelSpec) -> dict[str, Any]:
    """The compile-time globals of ``ukf.step.estimator_step`` for ``model``."""
    return {
        "N": model.n_state,
        "N_INPUT": model.n_input,
        "M_BASE": len(model.measurement_names(False)),
        "M_VELOCITY": len(model.measurement_names(True)),
        "N_STIFF": len(model.stiffness_states),
        "STIFF": tuple(int(i) for i in model.stiffness_states),
        "STIFF_AXLE": tuple(int(a) for a in model.axle_of_stiffness),
        "SPEED_STATE": int(model.speed_state),
        "MU_STATE_INDEX": model.mu_state,
        "YAW_RATE_STATE": model.yaw_rate_state,
        **{name: getattr(model, name) for name in FUNCTION_NAMES},
    }


_SOURCE_HASH = numba_cache.SOURCE_HASH
"""Hash of the ``ukf`` and ``models`` sources this process compiles (``numba_cache``)."""


def model_tag(model: ModelSpec) -> str:
    """Model name + hash of its functions, constants and the generic sources (cache names)."""
    bound = model_constants(model)
    # called as module globals (not bound): fingerprinted so an edit recompiles
    for name in ("aux_reset", "advance_clocks", "filter_loads", "update_excitation",
                 "scaled_noise", "adapt_measurement_noise", "low_slip_time",
                 "free_rolling_time", "learn_yaw_rate_bias", "learn_steering_offset",
                 "learn_standstill_bias", "gyro_interval", "scale_yaw_rate_noise"):  # fmt: skip
        bound[f"adaptation.{name}"] = getattr(adaptation, name)
    text = "|".join(f"{k}={_fingerprint(bound[k])}" for k in sorted(bound))
    text += "|" + _SOURCE_HASH
    return f"{model.name}_{hashlib.sha1(text.encode()).hexdigest()[:12]}"


Built = TypeVar("Built")


def once_per_model(build: Callable[[ModelSpec], Built]) -> Callable[[ModelSpec], Built]:
    """``build`` memoised per model object (keyed by identity; the model is kept alive)."""
    memo: dict[int, tuple[ModelSpec, Built]] = {}

    @functools.wraps(build)
    def cached(model: ModelSpec) -> Built:
        hit = memo.get(id(model))
        if hit is not None and hit[0] is model:
            return hit[1]
        value = build(model)
        memo[id(model)] = (model, value)
        return value

    return cached


@once_per_model
def make_kernel(model: ModelSpec) -> Kernel:
    """The compiled kernel of ``model`` (built once per model, compiled lazily by numba)."""
    tag = model_tag(model)
    moments = specialise(unscented.sigma_update_moments, tag, measure_point=model.measure_point)
    ukf_core_ws = specialise(
        core.ukf_core_ws,
        tag,
        process_points=model.process_points,
        sigma_update_moments=moments,
    )
    bind = model_constants(model)
    ukf_step = specialise(step.ukf_step, tag, ukf_core_ws=ukf_core_ws, **bind)
    views, on_views, estimator_step = _estimator_step(tag, True, ukf_core_ws, bind)
    reinitialise = specialise(step.reinitialise, tag, **bind)
    return Kernel(ukf_core_ws, ukf_step, estimator_step, moments, reinitialise, views, on_views)


def _estimator_step(
    tag: str, jit: bool, core_ws: Callable, bind: dict[str, Any]
) -> tuple[Any, Any, Any]:
    """(``step_views``, ``step_on_views``, ``estimator_step``) of ``ukf.step``, bound."""
    views = specialise(step.step_views, tag, jit=jit, **bind)
    on_views = specialise(step.step_on_views, tag, jit=jit, ukf_core_ws=core_ws, **bind)
    fn = specialise(
        step.estimator_step, tag, jit=jit, step_views=views, step_on_views=on_views, **bind
    )
    return views, on_views, fn


def python_estimator_step(model: ModelSpec, core_ws: Callable) -> Callable:
    """``ukf.step.estimator_step`` as Python with ``core_ws`` as the UKF (reference backends)."""
    return _estimator_step(model.name, False, core_ws, model_constants(model))[2]


class StepBuffers:
    """``consts``, ``mem`` and the ``out`` layout of ``estimator_step`` for one settings.

    The UKF constants (R, weights, flags, clamps, fallback variances) are those of the
    settings' ``UkfProblem`` (``ukf.backend``), written once there.

    ``x`` and ``P`` are views of ``mem`` (the filter state the kernel updates in place).
    """

    def __init__(self, settings: FilterSettings, problem: UkfProblem | None = None) -> None:
        """The buffers of ``settings``; the UKF constants from ``problem`` when given."""
        pb = UkfProblem.from_settings(settings) if problem is None else problem
        model = pb.spec
        n, mfull = pb.n, pb.m
        self.model = model
        self.n = n
        self.mfull = mfull
        self.n_stiff = len(model.stiffness_states)
        n_consts, n_mem = lay.sizes(n, mfull, pv.SIZE, model.n_input)
        self.consts = np.zeros(n_consts)
        self.mem = np.zeros(n_mem)
        (header, x0, P0, params, Q, R, wm, wc, angle_x, angle_z, h_sel, lo, hi, fallback, _) = (
            lay.const_views(self.consts, n, mfull, pv.SIZE)
        )
        header[lay.H_MEASURE_VELOCITY] = float(pb.measure_velocity)
        header[lay.H_FREEZE_UNOBSERVABLE] = float(settings.freeze_unobservable_stiffness)
        header[lay.H_SLIP_THRESHOLD] = settings.observability_slip_threshold
        header[lay.H_OBS_DWELL] = settings.observability_dwell_time
        header[lay.H_STEER_OFFSET] = settings.steering_offset
        header[lay.H_YAW_RATE_BIAS] = settings.yaw_rate_bias
        header[lay.H_STEER_OFFSET_TIME] = settings.steering_offset_learning_time
        header[lay.H_YAW_RATE_BIAS_TIME] = settings.yaw_rate_bias_learning_time
        header[lay.H_STANDSTILL_BIAS_TIME] = settings.yaw_rate_bias_standstill_time
        header[lay.H_MASS_TIME] = settings.mass_from_loads_time
        header[lay.H_FY_OFFSET_TIME] = settings.lateral_force_offset_learning_time
        header[lay.H_FY_OFFSET : lay.H_FY_OFFSET + 4] = settings.lateral_force_offsets
        header[lay.H_YAW_Q_EXPONENT] = settings.yaw_rate_noise_interval_exponent
        header[lay.H_GAMMA] = pb.weights.gamma
        header[lay.H_NOMINAL_SAMPLE_TIME] = settings.nominal_sample_time
        header[lay.H_LINEAR_H] = float(pb.linear_h)
        header[lay.H_EXC_WINDOW] = settings.excitation_window
        header[lay.H_EXC_REFERENCE] = settings.excitation_reference
        header[lay.H_EXC_FILTER_TIME] = settings.excitation_filter_time
        header[lay.H_EXC_FREEZE_BELOW] = settings.excitation_freeze_below
        header[lay.H_ADAPT_R_TIME] = settings.adaptive_noise_time_constant
        header[lay.H_ADAPT_R_MAX] = settings.adaptive_noise_max_scale
        header[lay.H_ADAPT_R_COLOUR] = settings.adaptive_noise_colour_time
        header[lay.H_LOAD_FILTER_TIME] = settings.load_filter_time
        header[lay.H_GATE] = settings.innovation_gate
        header[lay.H_GATE_MAX_TIME] = settings.innovation_gate_max_time
        x0[:] = settings.initial_state
        P0[:] = settings.initial_covariance
        params[:] = pb.params_template
        Q[:] = settings.process_noise
        R[:] = pb.R
        wm[:] = pb.weights.wm
        wc[:] = pb.weights.wc
        angle_x[:] = pb.angle_x
        angle_z[:] = pb.angle_z
        h_sel[:] = pb.h_sel
        lo[:] = pb.lo
        hi[:] = pb.hi
        fallback[:] = pb.fallback_variance
        views = lay.mem_views(self.mem, n, mfull, pv.SIZE, model.n_input)
        self.x: FloatArray = views[0]
        self.P: FloatArray = views[1]
        offsets = lay.out_offsets(n, self.n_stiff)
        self.o_stiff, self.o_var, self.o_vel, self.o_vcov, self.o_state, self.o_cov = offsets[:6]
        self.out_size = int(offsets[6])

    def new_out(self) -> FloatArray:
        """A fresh ``out`` array of the step."""
        return np.empty(self.out_size)


__all__ = [
    "Kernel",
    "StepBuffers",
    "health",
    "make_kernel",
    "model_tag",
    "once_per_model",
    "python_estimator_step",
    "specialise",
]
