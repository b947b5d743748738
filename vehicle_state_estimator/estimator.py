"""The estimator: one ``VehicleSignals`` in, one ``Estimate`` out, never an exception.

It owns the filter state x and covariance P, turns the signals into the model's
input u and measurement z (NaN rows dropped), decides holds, scales the process
noise, and runs one predict + update of the configured UKF backend.

Behaviour worth knowing (all reported in ``FilterHealth``):

- Initialisation (first step, and first step after ``reset`` or an automatic
  reset): the state starts from ``settings.initial_state`` but the speed-like
  states come from the measurements: four-wheel Vx = signals.speed, Vy = 0,
  r = yaw_rate and FyXX = measured fy (each where finite); bicycle r = yaw_rate
  and, in the velocity variant, beta = atan2(sensor_vy, sensor_vx) (where finite).
  P starts at ``initial_covariance``. That step then runs predict + update as usual.
- Process noise: Q_step = process_noise * dt / nominal_sample_time (the SPEC Q
  are per-step variances at T = 1 ms; this keeps the noise density per second).
- Holds (state and covariance unchanged, held=True, hold_reason set): dt not
  finite or <= 0; any steer or Fx not finite; measured speed not finite
  (bicycle) or below ``min_speed`` (both models; reversing included, the models
  divide by Vx > 0). Four-wheel with NaN speed uses the state's Vx for the test
  and drops the Vx row.
- Bicycle from four wheels: axle Fy = left + right (a NaN in either wheel
  drops the row), axle Fx = left + right, axle steer = mean of the two wheels;
  Vx is the step's measured speed. Velocity variants: bicycle measures
  beta = atan2(sensor_vy, sensor_vx), four-wheel measures Vy = sensor_vy.
- Stiffness observability: |axle slip angle| (from the previous posterior and
  this step's input; four-wheel axle = mean of its two wheels) above
  ``observability_slip_threshold`` for every axle. With
  ``freeze_unobservable_stiffness`` the Kalman-gain rows of the stiffness
  states of an axle below the threshold are zeroed for that update.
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
from vehicle_state_estimator.settings import FilterSettings
from vehicle_state_estimator.signals import (
    Estimate,
    FilterHealth,
    FloatArray,
    VehicleSignals,
)
from vehicle_state_estimator.signals import record_from_fields as _record
from vehicle_state_estimator.ukf import health
from vehicle_state_estimator.ukf.backend import UkfBackend, UkfProblem, make_backend


def _frozen(a: FloatArray) -> FloatArray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


class Estimator:
    """Sideslip / cornering-stiffness UKF for one model and variant."""

    def __init__(self, settings: FilterSettings) -> None:
        """Build the backend (JIT compiled or loaded from cache and warmed here)."""
        self._settings = settings
        self._spec = get_model(settings.model)
        self._bicycle = settings.model == "bicycle"
        self._mnames = self._spec.measurement_names(settings.measure_velocity)
        self._stiff = np.array(self._spec.stiffness_states, dtype=np.int64)
        self._stiff_axle = np.array(self._spec.axle_of_stiffness, dtype=np.int64)
        self._backend: UkfBackend = make_backend(settings)
        self._params = _params_of(settings)
        self._x = np.array(settings.initial_state, dtype=float)
        self._P = np.array(settings.initial_covariance, dtype=float)
        self._initialised = False
        self._last_speed = float("nan")
        self._keys = self._spec.stiffness_keys
        self._used_names: dict[int, tuple[str, ...]] = {}
        self._fused: _FusedStep | None = None
        self._bind_fused()

    # --- public properties
    @property
    def settings(self) -> FilterSettings:
        """The settings in force."""
        return self._settings

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state entries."""
        return self._spec.state_names

    @property
    def measurement_names(self) -> tuple[str, ...]:
        """Names of the full measurement vector of the variant."""
        return self._mnames

    # --- lifecycle
    def retune(self, settings: FilterSettings) -> None:
        """Swap in new Q/R/vehicle/UKF/limits; state and covariance are kept.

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
        backend = make_backend(settings)
        self._backend = backend
        self._params = _params_of(settings)
        self._settings = settings
        self._bind_fused()

    def _bind_fused(self) -> None:
        """Bind the constants of the numba fast path (numba backend only) and warm it."""
        self._fused = None
        if self._settings.backend == "numba":
            fused = _FusedStep(self._settings, self._stiff, self._stiff_axle)
            fused.x[:] = self._x
            fused.P[:] = self._P
            self._fused = fused
            self._x, self._P = fused.x, fused.P

    def _set_state(self, x: FloatArray, P: FloatArray) -> None:
        """Make (x, P) the filter state (the fast path copies it into its memory when it runs)."""
        self._x, self._P = x, P

    def reset(self) -> None:
        """Back to the initial state/covariance; the next step re-initialises from measurements."""
        self._set_state(
            np.array(self._settings.initial_state, dtype=float),
            np.array(self._settings.initial_covariance, dtype=float),
        )
        self._initialised = False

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
        st = self._settings
        # np.asarray(a, dtype=float), skipped for the float64 arrays the assembler builds
        steer = s.steer
        if type(steer) is not _ndarray or steer.dtype is not _FLOAT64:
            steer = np.asarray(steer, dtype=float)
        fx = s.fx
        if type(fx) is not _ndarray or fx.dtype is not _FLOAT64:
            fx = np.asarray(fx, dtype=float)
        fy = s.fy
        if type(fy) is not _ndarray or fy.dtype is not _FLOAT64:
            fy = np.asarray(fy, dtype=float)
        speed = float(s.speed)
        dt = float(s.dt)
        if steer.shape != (4,) or fx.shape != (4,) or fy.shape != (4,):
            return self._hold(s, "steer, fx and fy must each have 4 entries (FL, FR, RL, RR)")
        if not (math.isfinite(dt) and dt > 0.0):
            return self._hold(s, f"dt must be finite and > 0, got {dt!r}")
        fused = self._fused
        if fused is None and not (np.all(np.isfinite(steer)) and np.all(np.isfinite(fx))):
            return self._hold(s, "non-finite input (steer or fx)")
        if math.isfinite(speed):
            check = speed
        elif self._bicycle:
            return self._input_or_speed_hold(
                s, steer, fx, "no finite speed measurement (bicycle model needs Vx)"
            )
        elif self._initialised:
            check = float(self._x[0])
        else:
            return self._input_or_speed_hold(
                s, steer, fx, "no finite speed measurement to initialise Vx"
            )
        if not check >= st.min_speed:
            return self._input_or_speed_hold(
                s, steer, fx, f"speed {check:.3f} m/s below min_speed {st.min_speed} m/s"
            )
        if fused is not None:
            return self._fused_step(fused, s, steer, fx, fy, speed, dt)

        if self._bicycle:
            u = np.array(
                [
                    0.5 * (steer[0] + steer[1]),
                    0.5 * (steer[2] + steer[3]),
                    fx[0] + fx[1],
                    fx[2] + fx[3],
                ]
            )
            rows = [s.yaw_rate, fy[0] + fy[1], fy[2] + fy[3]]
            if st.measure_velocity:
                rows.insert(0, math.atan2(s.sensor_vy, s.sensor_vx))
        else:
            u = np.concatenate([steer, fx])
            rows = [speed, s.yaw_rate, *fy]
            if st.measure_velocity:
                rows.insert(1, s.sensor_vy)
        z = np.array(rows, dtype=float)
        mask = np.isfinite(z)
        z = np.where(mask, z, 0.0)

        reset = False
        if not self._initialised:
            self._initialise(speed, s, fy)
        p = self._params.copy()
        p[pv.SPEED] = speed if math.isfinite(speed) else float(self._x[0])

        slip = self._spec.axle_slip_angles(self._x, u, p)
        axle_ok = np.abs(slip) > st.observability_slip_threshold
        freeze = np.zeros(self._x.shape[0], dtype=np.bool_)
        if st.freeze_unobservable_stiffness:
            freeze[self._stiff] = ~axle_ok[self._stiff_axle]

        Q = st.process_noise * (dt / st.nominal_sample_time)
        res = self._backend.step(self._x, self._P, u, p, dt, z, mask, Q, freeze)
        if res.status == health.FAILED:
            self.reset()
            self._initialise(speed if math.isfinite(speed) else self._last_speed, s, fy)
            reset = True
        else:
            self._x = np.asarray(res.x, dtype=float)
            self._P = np.asarray(res.P, dtype=float)
        if math.isfinite(speed):
            self._last_speed = speed
        used = tuple(n for n, k in zip(self._mnames, mask, strict=True) if k) if not reset else ()
        hl = FilterHealth(
            held=False,
            hold_reason="",
            covariance_repaired=res.status == health.REPAIRED,
            reset=reset,
            nis=float(res.nis) if not reset else float("nan"),
            nis_dof=int(res.used) if not reset else 0,
            measurements_used=used,
            stiffness_observable=bool(np.all(axle_ok)),
        )
        return self._estimate(s, p[pv.SPEED], hl)

    def _input_or_speed_hold(
        self, s: VehicleSignals, steer: FloatArray, fx: FloatArray, reason: str
    ) -> Estimate:
        """A speed hold; the input check comes first (the fast path defers it to the kernel)."""
        if not (np.all(np.isfinite(steer)) and np.all(np.isfinite(fx))):
            return self._hold(s, "non-finite input (steer or fx)")
        return self._hold(s, reason)

    def _fused_step(
        self,
        fused: _FusedStep,
        s: VehicleSignals,
        steer: FloatArray,
        fx: FloatArray,
        fy: FloatArray,
        speed: float,
        dt: float,
    ) -> Estimate:
        """Numba backend: all the numbers in one kernel call (same results as the generic path)."""
        if self._x is not fused.x or self._P is not fused.P:  # state rebound since: take it in
            fused.x[:] = self._x
            fused.P[:] = self._P
            self._x, self._P = fused.x, fused.P
        out = np.empty(fused.out_size)
        code, status, used, bits, observable = fused.kernel(
            self._initialised,
            steer,
            fx,
            fy,
            speed,
            float(s.yaw_rate),
            float(s.sensor_vx),
            float(s.sensor_vy),
            dt,
            fused.consts,
            fused.mem,
            out,
        )
        if code == _HOLD_INPUT:
            return self._hold(s, "non-finite input (steer or fx)")
        self._initialised = True
        if status == health.FAILED:
            p_speed = speed if math.isfinite(speed) else float(self._x[0])
            self.reset()
            self._initialise(speed if math.isfinite(speed) else self._last_speed, s, fy)
            if math.isfinite(speed):
                self._last_speed = speed
            hl = FilterHealth(
                held=False,
                hold_reason="",
                covariance_repaired=False,
                reset=True,
                nis=float("nan"),
                nis_dof=0,
                measurements_used=(),
                stiffness_observable=bool(observable),
            )
            return self._estimate(s, p_speed, hl)
        if math.isfinite(speed):
            self._last_speed = speed
        names = self._used_names.get(bits)
        if names is None:
            names = tuple(n for r, n in enumerate(self._mnames) if bits >> r & 1)
            self._used_names[bits] = names
        # The records are built field by field like their __init__ would (same values,
        # all fields set), without the per-field object.__setattr__ of a frozen dataclass.
        hl = _record(
            FilterHealth,
            {
                "held": False,
                "hold_reason": "",
                "covariance_repaired": status == health.REPAIRED,
                "reset": False,
                "nis": float(out[2]),
                "nis_dof": used,
                "measurements_used": names,
                "stiffness_observable": observable,
            },
        )
        out.setflags(write=False)  # the views below inherit it
        o = fused.head_size
        head = out[:o].tolist()
        stiffness, stiffness_variance = fused.stiffness_dicts(head)
        n = fused.n
        return _record(
            Estimate,
            {
                "stamp": float(s.stamp),
                "sideslip": head[0],
                "sideslip_variance": head[1],
                "velocity": out[o : o + 3],
                "velocity_covariance": out[o + 3 : o + 12].reshape(_SHAPE_3X3),
                "cornering_stiffness": stiffness,
                "cornering_stiffness_variance": stiffness_variance,
                "state": out[o + 12 : o + 12 + n],
                "covariance": out[o + 12 + n :].reshape(fused.shape_nxn),
                "state_names": self._spec.state_names,
                "health": hl,
                "stamp_ns": s.stamp_ns,
            },
        )

    def _initialise(self, speed: float, s: VehicleSignals, fy: FloatArray) -> None:
        """Initial state with the speed-like states taken from the measurements."""
        x = np.array(self._settings.initial_state, dtype=float)
        if math.isfinite(s.yaw_rate):
            x[self._spec.state_names.index("r")] = s.yaw_rate
        if self._bicycle:
            if self._settings.measure_velocity:
                beta = math.atan2(s.sensor_vy, s.sensor_vx)
                if math.isfinite(beta):
                    x[0] = beta
        else:
            if math.isfinite(speed):
                x[0] = speed
            x[1] = 0.0
            x[3:7] = np.where(np.isfinite(fy), fy, x[3:7])
        self._set_state(x, np.array(self._settings.initial_covariance, dtype=float))
        self._initialised = True

    def _hold(self, s: VehicleSignals, reason: str) -> Estimate:
        speed = float(s.speed) if math.isfinite(float(s.speed)) else self._last_speed
        return self._estimate(s, speed, FilterHealth(held=True, hold_reason=reason))

    def _estimate(self, s: VehicleSignals, speed: float, hl: FilterHealth) -> Estimate:
        x, P = self._x, self._P
        if self._bicycle:
            beta, r = float(x[0]), float(x[1])
            vx = speed if math.isfinite(speed) else float("nan")
            velocity = np.array([vx, vx * math.tan(beta), r])
            # Vx is a measured parameter (no variance in this model); d(Vy)/d(beta) = Vx sec^2 beta
            J = np.array([[0.0, 0.0], [vx / math.cos(beta) ** 2, 0.0], [0.0, 1.0]])
            vcov = J @ P[:2, :2] @ J.T
            sideslip, svar = beta, float(P[0, 0])
        else:
            vx, vy = float(x[0]), float(x[1])
            velocity = x[:3].copy()
            vcov = P[:3, :3].copy()
            sideslip = math.atan2(vy, vx)
            den = vx * vx + vy * vy
            g = np.array([-vy / den, vx / den]) if den > 0.0 else np.zeros(2)
            svar = float(g @ P[:2, :2] @ g)
        keys = self._spec.stiffness_keys
        return Estimate(
            stamp=float(s.stamp),
            sideslip=sideslip,
            sideslip_variance=svar,
            velocity=_frozen(velocity),
            velocity_covariance=_frozen(vcov),
            cornering_stiffness={k: float(x[i]) for k, i in zip(keys, self._stiff, strict=True)},
            cornering_stiffness_variance={
                k: float(P[i, i]) for k, i in zip(keys, self._stiff, strict=True)
            },
            state=_frozen(x),
            covariance=_frozen(P),
            state_names=self._spec.state_names,
            health=hl,
            stamp_ns=s.stamp_ns,
        )


_ndarray = np.ndarray
_FLOAT64 = np.dtype(np.float64)
_HOLD_INPUT = 1  # numba_ukf.STEP_HOLD_INPUT (imported lazily with the kernel)
_SHAPE_3X3 = (3, 3)

StiffnessDicts = Callable[[list[float]], tuple[dict[str, float], dict[str, float]]]


def _stiffness_dicts(keys: tuple[str, ...]) -> StiffnessDicts:
    """Build ``head -> (stiffness, variance)``: dicts of ``keys`` from head[3:3+k], head[3+k:].

    Dict displays for the two and four tyres of the models: ~4x cheaper than
    dict(zip(...)) per step.
    """
    if len(keys) == 2:
        a, b = keys

        def two(h: list[float]) -> tuple[dict[str, float], dict[str, float]]:
            return {a: h[3], b: h[4]}, {a: h[5], b: h[6]}

        return two
    if len(keys) == 4:
        a, b, c, d = keys

        def four(h: list[float]) -> tuple[dict[str, float], dict[str, float]]:
            return {a: h[3], b: h[4], c: h[5], d: h[6]}, {a: h[7], b: h[8], c: h[9], d: h[10]}

        return four
    k = len(keys)

    def general(h: list[float]) -> tuple[dict[str, float], dict[str, float]]:
        return dict(zip(keys, h[3 : 3 + k], strict=True)), dict(
            zip(keys, h[3 + k : 3 + 2 * k], strict=True)
        )

    return general


class _FusedStep:
    """Constants and memory of ``numba_ukf.estimator_step`` for one settings (numba fast path).

    ``consts`` packs every constant array in one float64 vector and ``mem`` holds
    the filter state (x, P: ``x`` and ``P`` are views of it) and the kernel's
    scratch, so that a step passes six arrays instead of two dozen.
    """

    def __init__(self, settings: FilterSettings, stiff: np.ndarray, stiff_axle: np.ndarray) -> None:
        from vehicle_state_estimator.ukf import numba_ukf

        assert numba_ukf.STEP_HOLD_INPUT == _HOLD_INPUT
        pb = UkfProblem.from_settings(settings)
        self.kernel = numba_ukf.estimator_step
        self.model_id = int(pb.model_id)
        self.measure_velocity = bool(pb.measure_velocity)
        self.freeze = bool(settings.freeze_unobservable_stiffness)
        self.slip_threshold = float(settings.observability_slip_threshold)
        self.gamma = float(pb.weights.gamma)
        n = pb.n
        params = _params_of(settings)
        self.npar = int(params.shape[0])
        self.n = n
        self.n_stiff = len(stiff)
        parts = [
            np.array(settings.initial_state, dtype=float),
            np.array(settings.initial_covariance, dtype=float),
            params,
            np.ascontiguousarray(settings.process_noise, dtype=float),
            np.ascontiguousarray(pb.R, dtype=float),
            pb.weights.wm,
            pb.weights.wc,
            pb.angle_x,
            pb.angle_z,
            pb.lo,
            pb.hi,
            pb.fallback_variance,
            stiff,
            stiff_axle,
            np.array(  # numba_ukf.FUSED_SCALARS, in the kernel's order
                [
                    self.model_id,
                    self.measure_velocity,
                    self.freeze,
                    self.npar,
                    self.n_stiff,
                    self.slip_threshold,
                    self.gamma,
                    float(settings.nominal_sample_time),
                ],
                dtype=float,
            ),
        ]
        mfull = int(np.asarray(pb.R).shape[0])
        n_consts, n_mem = numba_ukf.fused_layout(n, mfull, self.npar, self.n_stiff)
        self.consts = np.concatenate([np.asarray(a, dtype=float).ravel() for a in parts])
        assert self.consts.shape[0] == n_consts
        self.mem = np.zeros(n_mem)
        self.x = self.mem[:n]
        self.P = self.mem[n : n + n * n].reshape(n, n)
        self.head_size = 3 + 2 * self.n_stiff
        self.out_size = self.head_size + 12 + n + n * n
        self.shape_nxn = (n, n)
        self.nominal_sample_time = float(settings.nominal_sample_time)
        self.stiffness_dicts = _stiffness_dicts(get_model(settings.model).stiffness_keys)
        self._warm_up()

    def _warm_up(self) -> None:
        """One call on scratch state so that the kernel is compiled / loaded now."""
        zero4 = np.zeros(4)
        self.kernel(
            False, zero4, zero4, zero4, 10.0, 0.0, 10.0, 0.0, 1e-3,
            self.consts, self.mem.copy(), np.empty(self.out_size),
        )  # fmt: skip


def _params_of(settings: FilterSettings) -> FloatArray:
    return pv.parameter_vector(settings.vehicle, 0.0)
