"""The estimator: one ``VehicleSignals`` in, one ``Estimate`` out, never an exception.

It owns the filter state x and covariance P, turns the signals into the model's
input u and measurement z (NaN rows dropped), decides holds, scales the process
noise, and runs one predict + update of the configured UKF backend.

Behaviour worth knowing (all reported in ``FilterHealth``):

- Initialisation (first step, and first step after ``reset`` or an automatic
  reset): the state starts from ``settings.initial_state`` but the model's
  ``init_point`` takes the measurable states from the measurements (four-wheel
  Vx = signals.speed, Vy = 0, r = yaw_rate and FyXX = measured fy, each where
  finite; bicycle r = yaw_rate and, in the velocity variant,
  beta = atan2(sensor_vy, sensor_vx)). P starts at ``initial_covariance``. That
  step then runs predict + update as usual.
- Process noise: Q_step = process_noise * dt / nominal_sample_time (the SPEC Q
  are per-step variances at T = 1 ms; this keeps the noise density per second).
- Holds (state and covariance unchanged, held=True, hold_reason set): dt not
  finite or <= 0; any steer or Fx not finite; measured speed not finite (a model
  without a Vx state, the bicycle) or below ``min_speed`` (reversing included, the
  models divide by Vx > 0). A model with a Vx state (four-wheel) with NaN speed
  uses the state's Vx for the test and drops the Vx row.
- Resume after a hold: when the holds since the last step with measurements span
  more than ``resume_after_hold`` (summed dt), the next step with measurements
  takes the motion states (velocity, yaw rate, tyre forces) from x0, P0 and
  ``init_point`` as a first step does, and keeps the tyre states (stiffness, mu)
  and the adaptation memory: a state held through a second of driving is stale,
  and the filter would otherwise refuse its measurements as outliers while mu
  absorbed the difference.
- Bicycle from four wheels: axle Fy = left + right (a NaN in either wheel
  drops the row), axle Fx = left + right, axle steer = mean of the two wheels;
  Vx is the step's measured speed. Velocity variants: bicycle measures
  beta = atan2(sensor_vy, sensor_vx), four-wheel measures Vy = sensor_vy.
- Stiffness observability: |axle slip angle| (from the previous posterior and
  this step's input; four-wheel axle = mean of its two wheels) above
  ``observability_slip_threshold`` for every axle. With
  ``freeze_unobservable_stiffness`` the Kalman-gain rows of the stiffness
  states of an axle below the threshold are zeroed for that update, once the
  axle has stayed below it for ``observability_dwell_time``.
- Numerical trouble: the backend symmetrises P every step and repairs it by
  eigenvalue flooring (covariance_repaired=True); if that fails or anything
  becomes non-finite the estimator resets to initial state/covariance with the
  current (or last good) speed (reset=True).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.tyre_state import tyre_dicts_function
from vehicle_state_estimator.settings import FilterSettings
from vehicle_state_estimator.signals import (
    Estimate,
    FilterHealth,
    FloatArray,
    VehicleSignals,
)
from vehicle_state_estimator.signals import record_from_fields as _record
from vehicle_state_estimator.ukf.adaptation import (
    A_STEER_OFFSET,
    A_STILL_BIAS,
    A_YAW_BIAS,
    learn_standstill_bias,
    restart_learnt,
)
from vehicle_state_estimator.ukf.backends import make_reinitialise, make_step
from vehicle_state_estimator.ukf.health import FAILED, REPAIRED
from vehicle_state_estimator.ukf.kernel import StepBuffers
from vehicle_state_estimator.ukf.layout import (
    H_STANDSTILL_BIAS_TIME,
    H_YAW_RATE_BIAS,
    O_EXCITATION,
    O_FY_OFFSET,
    O_GATED,
    O_LOG_DET,
    O_MASS,
    O_NIS,
    O_SIDESLIP,
    O_SIDESLIP_VARIANCE,
    O_STEER_OFFSET,
    O_YAW_RATE_BIAS,
    aux_views,
    mem_views,
)
from vehicle_state_estimator.ukf.step import STEP_HOLD_INPUT, start_of


def _frozen(a: FloatArray) -> FloatArray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def _learners_to_restart(old: FilterSettings, new: FilterSettings) -> tuple[bool, bool, bool, bool]:
    """(steering offset, yaw-rate bias while driving, at standstill, Fy offsets): which restart.

    A learnt zero error restarts when its configured value or its learning time
    changes; the steering offset also when the wheelbase does (its samples use it),
    the yaw-rate bias learnt while driving also when the standstill one restarts (it
    learns what the standstill bias leaves), the Fy offsets also when the mass, the
    CoG position or the configured yaw-rate bias do (their samples use them).
    """
    wheelbase = (old.vehicle.cog_to_front_axle + old.vehicle.cog_to_rear_axle) != (
        new.vehicle.cog_to_front_axle + new.vehicle.cog_to_rear_axle
    )
    bias = old.yaw_rate_bias != new.yaw_rate_bias
    standstill = bias or old.yaw_rate_bias_standstill_time != new.yaw_rate_bias_standstill_time
    steering = (
        wheelbase
        or old.steering_offset != new.steering_offset
        or old.steering_offset_learning_time != new.steering_offset_learning_time
    )
    driving = standstill or old.yaw_rate_bias_learning_time != new.yaw_rate_bias_learning_time
    forces = (
        standstill
        or old.lateral_force_offset_learning_time != new.lateral_force_offset_learning_time
        or old.lateral_force_offsets != new.lateral_force_offsets
        or old.vehicle.mass != new.vehicle.mass
        or old.vehicle.cog_to_front_axle != new.vehicle.cog_to_front_axle
        or old.vehicle.cog_to_rear_axle != new.vehicle.cog_to_rear_axle
    )
    return steering, driving, standstill, forces


class Estimator:
    """Sideslip / cornering-stiffness UKF for one model and variant."""

    def __init__(self, settings: FilterSettings) -> None:
        """Build the step (JIT compiled or loaded from cache and warmed here)."""
        self._model = get_model(settings.model)
        self._state_names = self._model.state_names
        self._mnames = self._model.measurement_names(settings.measure_velocity)
        self._keys = self._model.stiffness_keys
        self._used_names: dict[int, tuple[str, ...]] = {}
        self._initialised = False
        self._held_time = 0.0
        """Summed dt of the holds since the last step that used measurements, s."""
        self._last_speed = float("nan")
        self._bind(settings, None)

    # --- public properties
    @property
    def settings(self) -> FilterSettings:
        """The settings in force."""
        return self._settings

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state entries."""
        return self._model.state_names

    @property
    def measurement_names(self) -> tuple[str, ...]:
        """Names of the full measurement vector of the variant."""
        return self._mnames

    # --- lifecycle
    def retune(self, settings: FilterSettings) -> None:
        """Swap in new Q/R/vehicle/UKF/limits; state, covariance and what was learnt are kept.

        The adaptation's memory (excitation, adaptive R, load filter, learnt zero
        errors) carries over, so a retune to the same settings changes no estimate. A
        learnt zero error starts again when what it refines changes
        (``_learners_to_restart``).

        Raises:
            ValueError: model, measure_velocity or backend differ from the current ones.
        """
        old = self._settings
        for name in ("model", "measure_velocity", "backend"):
            if getattr(settings, name) != getattr(old, name):
                raise ValueError(
                    f"retune cannot change {name} ({getattr(old, name)!r} -> "
                    f"{getattr(settings, name)!r}); build a new Estimator"
                )
        self._bind(settings, (self._x, self._P), self._buffers.mem)
        restart_learnt(self._aux, *_learners_to_restart(old, settings))

    def _bind(
        self,
        settings: FilterSettings,
        state: tuple[FloatArray, FloatArray] | None,
        memory: FloatArray | None = None,
    ) -> None:
        """Constants, memory and step function of ``settings``.

        The state is kept if given, and the step's memory (same model and variant: same
        layout) copied from ``memory`` if given.
        """
        buffers = StepBuffers(settings)
        if memory is not None:
            buffers.mem[:] = memory
        self._kernel = make_step(settings, buffers)
        self._reinitialise = make_reinitialise(settings)
        if state is None:
            buffers.x[:] = settings.initial_state
            buffers.P[:] = settings.initial_covariance
        else:
            buffers.x[:] = state[0]
            buffers.P[:] = state[1]
        self._settings = settings
        self._buffers = buffers
        self._x, self._P = buffers.x, buffers.P
        self._head_size = buffers.o_vel
        self._out_block = _OutBlock(buffers)
        self._stiffness_dicts = _stiffness_dicts(self._keys, buffers.o_stiff, buffers.o_var)
        sizes = (buffers.n, buffers.mfull, pv.SIZE, self._model.n_input)
        views = mem_views(buffers.mem, *sizes)
        self._tyre_dicts = tyre_dicts_function(self._model, views[4], views[7])  # u, p
        self._aux = aux_views(buffers.mem, *sizes)[0]
        self._yaw_rate_bias = float(buffers.consts[H_YAW_RATE_BIAS])
        self._standstill_time = float(buffers.consts[H_STANDSTILL_BIAS_TIME])
        zero4 = np.zeros(4)
        learn_standstill_bias(self._aux, 0.0, 0.0, zero4, zero4, 1e-3, 0.0)  # compile now

    def zero_errors_in_use(self) -> tuple[float, float]:
        """(steering offset, rad; yaw-rate bias, rad/s) that the next filter step takes off.

        The configured ``steering_offset`` / ``yaw_rate_bias`` plus what was learnt
        (``ukf.adaptation``: the offset and the bias while driving where their learning
        time is > 0, the bias at standstill), as ``ukf.step`` adds them. A held step
        reports neither in its health; this is what the diagnostics show then (a car
        standing still learns its gyro's bias).
        """
        settings, aux = self._settings, self._aux
        offset = settings.steering_offset
        if settings.steering_offset_learning_time > 0.0:
            offset += float(aux[A_STEER_OFFSET])
        bias = settings.yaw_rate_bias + float(aux[A_STILL_BIAS])
        if settings.yaw_rate_bias_learning_time > 0.0:
            bias += float(aux[A_YAW_BIAS])
        return offset, bias

    def reset(self) -> None:
        """Back to the initial state/covariance; the next step re-initialises from measurements."""
        self._x = np.array(self._settings.initial_state, dtype=float)
        self._P = np.array(self._settings.initial_covariance, dtype=float)
        self._initialised = False
        self._held_time = 0.0

    # --- the step
    def step(self, signals: VehicleSignals) -> Estimate:
        """Run one filter step on ``signals`` (uses signals.dt); never raises for bad numbers."""
        try:
            return self._step(signals)
        except Exception as exc:  # noqa: BLE001 - the contract: nothing escapes
            self.reset()
            return self._estimate(
                signals,
                self._last_speed,
                FilterHealth(
                    held=True, hold_reason=f"internal error, filter reset: {exc!r}", reset=True
                ),
            )

    def _step(self, s: VehicleSignals) -> Estimate:
        steer, fx, fy, fz = s.steer, s.fx, s.fy, s.fz
        # np.asarray(a, dtype=float), skipped for the float64 arrays the assembler builds
        if not (
            type(steer) is type(fx) is type(fy) is type(fz) is _ndarray
            and steer.dtype is fx.dtype is fy.dtype is fz.dtype is _FLOAT64
        ):
            steer, fx, fy, fz = (np.asarray(a, dtype=float) for a in (steer, fx, fy, fz))
        if fz.shape != _SHAPE_4:  # loads are optional: a malformed set counts as missing
            fz = _NO_LOADS
        speed = float(s.speed)
        dt = float(s.dt)
        if steer.shape != _SHAPE_4 or fx.shape != _SHAPE_4 or fy.shape != _SHAPE_4:
            return self._hold(s, "steer, fx and fy must each have 4 entries (FL, FR, RL, RR)")
        if not (math.isfinite(dt) and dt > 0.0):
            return self._hold(s, f"dt must be finite and > 0, got {dt!r}")
        if math.isfinite(speed):
            check = speed
        else:
            check = self._speed_without_measurement(s, steer, fx)
            if type(check) is not float:
                return check
        min_speed = self._settings.min_speed
        if not check >= min_speed:
            return self._slow_hold(s, steer, fx, fy, fz, speed, dt, check)
        buffers = self._buffers
        if self._x is not buffers.x or self._P is not buffers.P:  # state rebound: take it in
            buffers.x[:] = self._x
            buffers.P[:] = self._P
            self._x, self._P = buffers.x, buffers.P
        out_block = self._out_block
        if out_block.used == _OUT_ROWS:
            out_block = self._out_block = _OutBlock(buffers)
        row = out_block.used
        out_block.used = row + 1
        out = out_block.rows[row]
        start = start_of(self._initialised, self._held_time, self._settings.resume_after_hold)
        code, status, used, bits, observable = self._kernel(
            start, steer, fx, fy, fz, speed, float(s.yaw_rate),
            float(s.sensor_vx), float(s.sensor_vy), dt, buffers.consts, buffers.mem, out,
        )  # fmt: skip
        if code == STEP_HOLD_INPUT:
            return self._hold(s, "non-finite input (steer or fx)")
        self._initialised = True
        if used > 0 or status == FAILED:  # a prediction-only step resumes nothing
            self._held_time = 0.0
        if status == FAILED:
            return self._failed(s, speed, bool(observable))
        if math.isfinite(speed):
            self._last_speed = speed
        head = out[: self._head_size].tolist()
        row_names = self._used_names
        names = row_names.get(bits)
        if names is None:
            names = self._row_names(bits)
        gated = head[O_GATED]
        # The records are built field by field like their __init__ would (same values,
        # all fields set), without the per-field object.__setattr__ of a frozen dataclass.
        hl = _record(
            FilterHealth,
            {
                "held": False,
                "hold_reason": "",
                "covariance_repaired": status == REPAIRED,
                "reset": False,
                "nis": head[O_NIS],
                "nis_dof": used,
                "measurements_used": names,
                "stiffness_observable": observable,
                "innovation_log_det": head[O_LOG_DET],
                "gated_rows": () if gated == 0.0 else self._row_names(int(gated)),
                "excitation": head[O_EXCITATION],
                "steering_offset": head[O_STEER_OFFSET],
                "yaw_rate_bias": head[O_YAW_RATE_BIAS],
                "mass": head[O_MASS],
                "lateral_force_offsets": tuple(head[O_FY_OFFSET : O_FY_OFFSET + 4]),
            },
        )
        stiffness, stiffness_variance = self._stiffness_dicts(head)
        return _record(
            Estimate,
            {
                "stamp": float(s.stamp),
                "sideslip": head[O_SIDESLIP],
                "sideslip_variance": head[O_SIDESLIP_VARIANCE],
                "velocity": out_block.velocity[row],
                "velocity_covariance": out_block.velocity_covariance[row],
                "cornering_stiffness": stiffness,
                "cornering_stiffness_variance": stiffness_variance,
                "state": out_block.state[row],
                "covariance": out_block.covariance[row],
                "state_names": self._state_names,
                "health": hl,
                "stamp_ns": s.stamp_ns,
                **self._tyre_dicts(out_block.state[row]),
            },
        )

    def _speed_without_measurement(
        self, s: VehicleSignals, steer: FloatArray, fx: FloatArray
    ) -> float | Estimate:
        """The speed to test against min_speed when none is measured, or the hold."""
        speed_state = self._model.speed_state
        if speed_state < 0:
            reason = f"no finite speed measurement ({self._model.name} model needs Vx)"
        elif self._initialised:
            return float(self._x[speed_state])
        else:
            reason = "no finite speed measurement to initialise Vx"
        return self._input_or_speed_hold(s, steer, fx, reason)

    def _row_names(self, bits: int) -> tuple[str, ...]:
        """Names of the measurement rows in ``bits`` (bit r = row r), cached per bit set."""
        names = self._used_names.get(bits)
        if names is None:
            names = tuple(n for r, n in enumerate(self._mnames) if bits >> r & 1)
            self._used_names[bits] = names
        return names

    def _failed(self, s: VehicleSignals, speed: float, observable: bool) -> Estimate:
        """The UKF failed: back to x0, P0, re-initialised from this step's measurements."""
        finite = math.isfinite(speed)
        p_speed = speed if finite else float(self._x[max(self._model.speed_state, 0)])
        buffers = self._buffers
        self._reinitialise(buffers.consts, buffers.mem, speed if finite else self._last_speed)
        self._x, self._P = buffers.x, buffers.P
        self._initialised = True
        if finite:
            self._last_speed = speed
        hl = FilterHealth(reset=True, stiffness_observable=observable)
        return self._estimate(s, p_speed, hl)

    def _slow_hold(
        self, s: VehicleSignals, steer: FloatArray, fx: FloatArray, fy: FloatArray,
        fz: FloatArray, speed: float, dt: float, check: float,
    ) -> Estimate:  # fmt: skip
        """The hold below min_speed (``check``, m/s); at standstill the gyro's bias is learnt.

        The input check comes first, as in ``_input_or_speed_hold``.
        """
        if not _inputs_finite(steer, fx):
            return self._hold(s, "non-finite input (steer or fx)")
        learn_standstill_bias(
            self._aux, float(s.yaw_rate) - self._yaw_rate_bias, speed, fy, fz, dt,
            self._standstill_time,
        )  # fmt: skip
        min_speed = self._settings.min_speed
        return self._hold(s, f"speed {check:.3f} m/s below min_speed {min_speed} m/s")

    def _input_or_speed_hold(
        self, s: VehicleSignals, steer: FloatArray, fx: FloatArray, reason: str
    ) -> Estimate:
        """A speed hold; the input check comes first (the kernel checks it on a step)."""
        if not _inputs_finite(steer, fx):
            return self._hold(s, "non-finite input (steer or fx)")
        return self._hold(s, reason)

    def _hold(self, s: VehicleSignals, reason: str) -> Estimate:
        dt = float(s.dt)
        if math.isfinite(dt) and dt > 0.0:
            self._held_time += dt
        speed = float(s.speed) if math.isfinite(float(s.speed)) else self._last_speed
        return self._estimate(s, speed, FilterHealth(held=True, hold_reason=reason))

    def _estimate(self, s: VehicleSignals, speed: float, hl: FilterHealth) -> Estimate:
        """The Estimate of the current state (holds, resets): the model's ``pack_estimate``."""
        x = np.ascontiguousarray(self._x, dtype=float)
        P = np.ascontiguousarray(self._P, dtype=float)
        velocity = np.empty(3)
        vcov = np.empty((3, 3))
        sideslip, svar = self._model.pack_estimate(x, P, speed, velocity, vcov)
        stiff = self._model.stiffness_states
        keys = self._keys
        return Estimate(
            stamp=float(s.stamp),
            sideslip=float(sideslip),
            sideslip_variance=float(svar),
            velocity=_frozen(velocity),
            velocity_covariance=_frozen(vcov),
            cornering_stiffness={k: float(x[i]) for k, i in zip(keys, stiff, strict=True)},
            cornering_stiffness_variance={
                k: float(P[i, i]) for k, i in zip(keys, stiff, strict=True)
            },
            state=_frozen(x),
            covariance=_frozen(P),
            state_names=self._model.state_names,
            health=hl,
            stamp_ns=s.stamp_ns,
        )


_ndarray = np.ndarray
_FLOAT64 = np.dtype(np.float64)
_SHAPE_4 = (4,)
_NO_LOADS = np.full(4, np.nan)


def _inputs_finite(steer: FloatArray, fx: FloatArray) -> bool:
    """Every steer and Fx entry finite (what a hold checks before its own reason)."""
    return bool(np.all(np.isfinite(steer)) and np.all(np.isfinite(fx)))


_OUT_ROWS = 64
"""Steps per ``_OutBlock``."""


class _OutBlock:
    """The kernel's ``out`` of ``_OUT_ROWS`` steps in one allocation, with read-only views.

    Step k writes row k (``rows[k]``) once; its Estimate's arrays are views of row k
    through a read-only view of the block (cheaper per step than a fresh ``out`` with
    its slices and reshapes, and the Estimate stays immutable).
    """

    def __init__(self, buffers: StepBuffers) -> None:
        n = buffers.n
        self.rows = np.empty((_OUT_ROWS, buffers.out_size))
        read_only = self.rows.view()
        read_only.setflags(write=False)
        o_vel, o_vcov, o_state, o_cov = (
            buffers.o_vel,
            buffers.o_vcov,
            buffers.o_state,
            buffers.o_cov,
        )
        self.velocity = read_only[:, o_vel:o_vcov]
        self.velocity_covariance = read_only[:, o_vcov:o_state].reshape((_OUT_ROWS, 3, 3))
        self.state = read_only[:, o_state:o_cov]
        self.covariance = read_only[:, o_cov:].reshape((_OUT_ROWS, n, n))
        self.used = 0


StiffnessDicts = Callable[[list[float]], tuple[dict[str, float], dict[str, float]]]


def _stiffness_dicts(keys: tuple[str, ...], o_stiff: int, o_var: int) -> StiffnessDicts:
    """Build ``head -> (stiffness, variance)``: dicts of ``keys`` from head[o_stiff:], head[o_var:].

    Dict displays for the two and four tyres of the models: ~4x cheaper than
    dict(zip(...)) per step.
    """
    s0, v0 = o_stiff, o_var
    if len(keys) == 2:
        a, b = keys
        s1, v1 = s0 + 1, v0 + 1

        def two(h: list[float]) -> tuple[dict[str, float], dict[str, float]]:
            return {a: h[s0], b: h[s1]}, {a: h[v0], b: h[v1]}

        return two
    if len(keys) == 4:
        a, b, c, d = keys
        s1, s2, s3, v1, v2, v3 = s0 + 1, s0 + 2, s0 + 3, v0 + 1, v0 + 2, v0 + 3

        def four(h: list[float]) -> tuple[dict[str, float], dict[str, float]]:
            return (
                {a: h[s0], b: h[s1], c: h[s2], d: h[s3]},
                {a: h[v0], b: h[v1], c: h[v2], d: h[v3]},
            )

        return four
    k = len(keys)

    def general(h: list[float]) -> tuple[dict[str, float], dict[str, float]]:
        return dict(zip(keys, h[s0 : s0 + k], strict=True)), dict(
            zip(keys, h[v0 : v0 + k], strict=True)
        )

    return general
