"""Typed, validated settings of one estimator (vehicle, model, noise, UKF).

The parameter schema (``parameters.py``) builds these from ROS parameters or a
YAML file; the estimator takes them as they are. Construction validates the
whole bundle and raises ``ValueError`` with the reason, so a bad live change can
be refused while the old settings stay in force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vehicle_state_estimator.models import get_model, model_names
from vehicle_state_estimator.models import parameters as _pv
from vehicle_state_estimator.signals import FloatArray

ModelName = str
"""A registered model name (``models.model_names()``)."""
BackendName = str
"""One of ``BACKEND_NAMES``."""
BACKEND_NAMES: tuple[str, ...] = ("numba", "numpy", "filterpy")
"""The UKF backends: compiled kernels, readable numpy reference, filterpy reference."""


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    """Raise ``ValueError`` naming the choices unless ``value`` is one of them."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")


@dataclass(frozen=True)
class VehicleParameters:
    """Rigid-body and geometry parameters of the vehicle.

    Attributes:
        mass: total mass m, kg.
        yaw_inertia: yaw moment of inertia Iz about the CoG, kg m^2.
        cog_to_front_axle: lf, m.
        cog_to_rear_axle: lr, m.
        track_front: front track width Ef, m.
        track_rear: rear track width Er, m.
        relaxation_length: tyre relaxation length sigma, m; the four-wheel
            model's Fy states follow tau dFy/dt + Fy = C alpha with
            tau = sigma / Vx. 0 selects the study's instantaneous tyre.
        tyre_friction: friction coefficient mu of the force-peak tyre of the
            load-aware models (``bicycle_load``, ``four_wheel_load``), -.
        tyre_shape: shape factor Cs of that tyre's sine-arctan curve, -.
    """

    mass: float = 1530.0
    yaw_inertia: float = 2315.3
    cog_to_front_axle: float = 1.110
    cog_to_rear_axle: float = 1.670
    track_front: float = 1.550
    track_rear: float = 1.550
    relaxation_length: float = 0.0
    tyre_friction: float = 1.0
    tyre_shape: float = 1.35

    def __post_init__(self) -> None:
        for name in (
            "mass",
            "yaw_inertia",
            "cog_to_front_axle",
            "cog_to_rear_axle",
            "track_front",
            "track_rear",
            "tyre_friction",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"vehicle.{name} must be finite and > 0, got {value!r}")
        if not (np.isfinite(self.tyre_shape) and 1.0 <= self.tyre_shape < 2.0):
            raise ValueError(f"vehicle.tyre_shape must be in [1, 2), got {self.tyre_shape!r}")
        if not (np.isfinite(self.relaxation_length) and self.relaxation_length >= 0.0):
            raise ValueError(
                f"vehicle.relaxation_length must be finite and >= 0, got {self.relaxation_length!r}"
            )


@dataclass(frozen=True)
class UkfScaling:
    """Merwe scaled sigma-point parameters (alpha in (0, 1], beta >= 0, kappa >= 3 - n)."""

    alpha: float = 1e-3
    beta: float = 2.0
    kappa: float = 0.0


_SYMMETRY_RTOL = 1e-9
"""Relative tolerance (of the largest |entry|) for a matrix to count as symmetric."""
_PSD_RTOL = 1e-12
"""Eigenvalues down to -tol * largest eigenvalue count as zero (positive semi-definite)."""


def _matrix(name: str, value: object, size: int, *, definite: bool) -> FloatArray:
    """Validate a covariance-like matrix and return a read-only float64 copy."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric {size}x{size} matrix: {exc}") from None
    if a.shape != (size, size):
        raise ValueError(f"{name} must have shape ({size}, {size}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN/inf)")
    diag = np.diag(a)
    if np.any(diag < 0.0):
        bad = int(np.argmin(diag))
        raise ValueError(f"{name} has a negative variance {diag[bad]!r} at index {bad}")
    scale = max(float(np.max(np.abs(a))), 1e-300)
    asym = float(np.max(np.abs(a - a.T)))
    if asym > _SYMMETRY_RTOL * scale:
        raise ValueError(f"{name} is not symmetric (max |A - A^T| = {asym:.3g})")
    a = 0.5 * (a + a.T)
    # Positive (semi-)definiteness is judged on the correlation-scaled matrix, so
    # that states of very different units (rad^2 vs (N/rad)^2) do not mask each other.
    d = np.sqrt(np.where(diag > 0.0, diag, 1.0))
    eig = np.linalg.eigvalsh(a / np.outer(d, d))
    if definite:
        if np.any(diag <= 0.0) or float(eig.min()) <= 1e-12:
            raise ValueError(
                f"{name} must be positive definite (min scaled eigenvalue {float(eig.min()):.3g})"
            )
    elif float(eig.min()) < -_PSD_RTOL * max(float(eig.max()), 1.0) - 1e-12:
        raise ValueError(
            f"{name} must be positive semi-definite (min scaled eigenvalue {float(eig.min()):.3g})"
        )
    a.setflags(write=False)
    return a


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and np.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True, eq=False)
class FilterSettings:
    """Everything one estimator needs; validated as a whole on construction.

    Matrices and vectors are stored as read-only float64 copies. Vector orders
    are ``models.state_names(model)`` and ``models.measurement_names(model,
    measure_velocity)``.

    Attributes:
        model: a registered model name (``models.model_names()``: "bicycle", "four_wheel").
        measure_velocity: variant; the bicycle also measures beta (rad), the
            four-wheel model also measures Vy (m/s), from a velocity sensor.
        vehicle: rigid-body and geometry parameters.
        ukf: Merwe sigma-point scaling.
        process_noise: Q, n x n, per-step variances at ``nominal_sample_time``
            (SPEC values are at T = 1 ms). A step of length dt uses
            Q * dt / nominal_sample_time, i.e. the same noise density
            (variance per second) at any sample rate.
        measurement_noise: R, m x m for the variant's full measurement vector.
        initial_state: x0, n (the first step overrides the speed-like states
            from the measurements, see ``Estimator``). A model with a road-friction
            state ("mu", the ``*_friction`` models) takes mu's entry from
            ``vehicle.tyre_friction``: that is its prior and the value the
            ``friction_reversion_time`` pull-back returns to.
        initial_covariance: P0, n x n, positive definite.
        min_speed: below this measured |Vx| (m/s) the filter holds (the models divide by Vx).
        resume_after_hold: after the filter held (speed below min_speed, no speed, a
            non-finite input) for longer than this (s, summed step dt), its next step
            re-initialises the motion states (velocity, yaw rate, tyre forces) from x0,
            P0 and the measurements, as a first step does, and keeps the tyre states
            (stiffness, mu) and the adaptation memory; 0 = never (it goes on from the
            held state).
        nominal_sample_time: the sample time Q refers to, s.
        stiffness_min / stiffness_max: clamp of every cornering stiffness state
            after each update, per TYRE, N/rad (an axle state uses 2x).
        observability_slip_threshold: |slip angle| (rad) every axle must exceed
            for the stiffness to count as observable.
        freeze_unobservable_stiffness: when an axle's |slip angle| is below the
            threshold, zero the Kalman-gain rows of that axle's stiffness states
            (the stiffness keeps its value; only process noise grows its variance).
        observability_dwell_time: with ``freeze_unobservable_stiffness``, an axle's
            stiffness is frozen only once its |slip angle| has stayed below the
            threshold for this long, s (0: at once). A lane change's zero crossings
            then keep their gain; a corner's exit onto a straight does not.
        steering_offset: zero error of the measured front road-wheel angles, rad
            (measured = true + offset); the step takes it off them.
        yaw_rate_bias: bias of the measured yaw rate, rad/s; taken off it.
        steering_offset_learning_time: T > 0 learns the rest of the front steering
            offset where both axles carry almost no lateral force
            (``ukf.adaptation.learn_steering_offset``), s; 0 = off.
        yaw_rate_bias_learning_time: T > 0 learns the rest of the yaw-rate bias
            where both axles have rolled free for a while
            (``ukf.adaptation.learn_yaw_rate_bias``), s; 0 = off.
        yaw_rate_bias_standstill_time: T > 0 learns the yaw-rate bias while the
            car stands still (held steps: measured |Vx| <= 0.05 m/s for 1 s;
            ``ukf.adaptation.learn_standstill_bias``), s; 0 = off. Kept through
            filter resets (a property of the gyro, not of the filter's state).
        lateral_force_offset_learning_time: T > 0 learns each wheel's Fy zero error
            (a bearing's offset) while the car drives straight, judged from the yaw
            rate alone, and takes it off the measured Fy
            (``ukf.adaptation.learn_lateral_force_offsets``), s; 0 = off.
        lateral_force_offsets: each wheel's configured Fy zero error (FL FR RL RR,
            measured = true + offset), N; the step takes it off the measured Fy
            before its learner and the filter read them (the learner learns what
            remains).
        mass_from_loads_time: T > 0 takes the mass of the process model's balances
            from the measured wheel loads, sum Fz / g averaged over T seconds
            (``ukf.adaptation.vehicle_mass``), s; 0 = ``vehicle.mass``.
        yaw_rate_noise_interval_exponent: k in [0, 1]: the yaw-rate state's process
            noise is scaled by (T / nominal_sample_time)^k, T the gyro's measured
            sample interval (``ukf.adaptation.scale_yaw_rate_noise``); 0 = as
            configured at any gyro rate.
        backend: "numba" (fast kernels), "numpy" (readable reference) or
            "filterpy" (filterpy.kalman.UnscentedKalmanFilter, for comparison).
        excitation_window / excitation_reference / excitation_filter_time /
            excitation_freeze_below: excitation-aware stiffness adaptation
            (``ukf.adaptation``): window W (s, 0 = off), kinematic-slip range that
            counts as full excitation (rad), its low-pass time constant (s), and the
            excitation below which the stiffness gain is frozen.
        adaptive_noise_time_constant / adaptive_noise_max_scale: adaptive R
            (``ukf.adaptation``): time constant (s, 0 = off; numba backend only) and
            the largest factor on R.
        adaptive_noise_colour_time: low-pass time constant of the adaptive R's
            colour factor (coloured measurement noise, ``ukf.adaptation``), s;
            0 = off (white noise assumed); no effect while the adaptive R is off.
        load_filter_time: low-pass time constant of the measured wheel loads the
            load-aware models read, s (0 = raw).
        innovation_gate: chi-square gate per measurement row, in standard deviations
            of its predicted innovation (y_r^2 > gate^2 S_rr refuses row r for that
            update; 0 = off; numba backend only).
        innovation_gate_max_time: a row refused continuously for longer than this is
            taken again (s), so that a filter that drifted away re-converges.
        friction_adapt_saturation: models with a road-friction state (``*_friction``):
            the Kalman gain of mu is zeroed while the estimated saturation of the most
            saturated tyre (``models.load_tyre.saturation``, 0 linear .. 1 at the force
            peak) is below this (0 = mu adapts wherever the stiffness does).
        friction_reversion_time: mu is pulled back to its initial value x0 with this
            time constant every step (except while the saturation gate lets it adapt),
            s, 0 = off; 15 s chosen on the Ford Escort tuning runs (docs/accuracy.md).
    """

    model: ModelName
    measure_velocity: bool
    vehicle: VehicleParameters
    ukf: UkfScaling
    process_noise: FloatArray
    measurement_noise: FloatArray
    initial_state: FloatArray
    initial_covariance: FloatArray
    min_speed: float = 1.0
    resume_after_hold: float = 0.5
    nominal_sample_time: float = 0.001
    stiffness_min: float = 1.0e3
    stiffness_max: float = 1.0e6
    observability_slip_threshold: float = float(np.deg2rad(0.2))
    freeze_unobservable_stiffness: bool = False
    observability_dwell_time: float = 0.0
    steering_offset: float = 0.0
    yaw_rate_bias: float = 0.0
    steering_offset_learning_time: float = 0.0
    yaw_rate_bias_learning_time: float = 0.0
    yaw_rate_bias_standstill_time: float = 0.0
    lateral_force_offset_learning_time: float = 0.0
    lateral_force_offsets: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    mass_from_loads_time: float = 0.0
    yaw_rate_noise_interval_exponent: float = 0.0
    backend: BackendName = "numba"
    excitation_window: float = 0.0
    excitation_reference: float = 0.002
    excitation_filter_time: float = 0.1
    excitation_freeze_below: float = 0.5
    adaptive_noise_time_constant: float = 0.0
    adaptive_noise_max_scale: float = 1000.0
    adaptive_noise_colour_time: float = 0.0
    load_filter_time: float = 0.0
    innovation_gate: float = 0.0
    innovation_gate_max_time: float = 0.1
    friction_adapt_saturation: float = 0.0
    friction_reversion_time: float = 15.0

    def __post_init__(self) -> None:
        check_choice("model", self.model, model_names())
        check_choice("backend", self.backend, BACKEND_NAMES)
        if not isinstance(self.measure_velocity, bool | np.bool_):
            raise ValueError(f"measure_velocity must be a bool, got {self.measure_velocity!r}")
        if not isinstance(self.freeze_unobservable_stiffness, bool | np.bool_):
            raise ValueError("freeze_unobservable_stiffness must be a bool")
        if not isinstance(self.vehicle, VehicleParameters):
            raise ValueError("vehicle must be a VehicleParameters")
        if not isinstance(self.ukf, UkfScaling):
            raise ValueError("ukf must be a UkfScaling")
        spec = get_model(self.model)
        n = spec.n_state
        m = len(spec.measurement_names(bool(self.measure_velocity)))
        a, b, k = self.ukf.alpha, self.ukf.beta, self.ukf.kappa
        if not (np.isfinite(a) and 0.0 < a <= 1.0):
            raise ValueError(f"ukf.alpha must be in (0, 1], got {a!r}")
        if not (np.isfinite(b) and b >= 0.0):
            raise ValueError(f"ukf.beta must be finite and >= 0, got {b!r}")
        if not (np.isfinite(k) and n + k > 0.0):
            raise ValueError(f"ukf.kappa must be finite with n + kappa > 0 (n = {n}), got {k!r}")
        for name in ("min_speed", "nominal_sample_time", "stiffness_min", "stiffness_max"):
            _positive(name, getattr(self, name))
        if self.stiffness_min >= self.stiffness_max:
            raise ValueError(
                f"stiffness_min must be below stiffness_max ({self.stiffness_min} >= "
                f"{self.stiffness_max})"
            )
        thr = self.observability_slip_threshold
        if not (isinstance(thr, int | float) and np.isfinite(thr) and 0.0 <= thr < np.pi / 2):
            raise ValueError(f"observability_slip_threshold must be in [0, pi/2) rad, got {thr!r}")
        try:
            offsets = tuple(float(o) for o in self.lateral_force_offsets)
        except (TypeError, ValueError):
            raise ValueError(
                f"lateral_force_offsets must be 4 numbers, got {self.lateral_force_offsets!r}"
            ) from None
        object.__setattr__(self, "lateral_force_offsets", offsets)
        _check_accuracy_options(self)
        q = _matrix("process_noise", self.process_noise, n, definite=False)
        r = _matrix("measurement_noise", self.measurement_noise, m, definite=False)
        if np.any(np.diag(r) <= 0.0):
            raise ValueError("measurement_noise must have positive variances on the diagonal")
        p0 = _matrix("initial_covariance", self.initial_covariance, n, definite=True)
        try:
            x0 = np.array(self.initial_state, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"initial_state must be numeric: {exc}") from None
        if x0.shape != (n,):
            raise ValueError(f"initial_state must have length {n} for {self.model}, got {x0.shape}")
        if not np.all(np.isfinite(x0)):
            raise ValueError("initial_state must be finite (no NaN/inf)")
        lo = self.stiffness_min * spec.stiffness_per_tyre
        hi = self.stiffness_max * spec.stiffness_per_tyre
        for i in spec.stiffness_states:
            if not lo <= x0[i] <= hi:
                raise ValueError(
                    f"initial_state[{i}] ({spec.state_names[i]}) = {x0[i]!r} is outside the "
                    f"stiffness limits [{lo}, {hi}] N/rad"
                )
        if spec.mu_state >= 0:
            x0[spec.mu_state] = self.vehicle.tyre_friction
        x0.setflags(write=False)
        object.__setattr__(self, "process_noise", q)
        object.__setattr__(self, "measurement_noise", r)
        object.__setattr__(self, "initial_covariance", p0)
        object.__setattr__(self, "initial_state", x0)
        object.__setattr__(self, "measure_velocity", bool(self.measure_velocity))
        object.__setattr__(
            self, "freeze_unobservable_stiffness", bool(self.freeze_unobservable_stiffness)
        )


MAX_LATERAL_FORCE_OFFSET = 3000.0
"""Largest configured Fy zero error, N (a bearing further off is broken, not offset)."""


def _check_accuracy_options(s: FilterSettings) -> None:
    """Ranges of the excitation, adaptive-R and load-filter settings (ValueError)."""
    sat = s.friction_adapt_saturation
    if not (np.isfinite(sat) and 0.0 <= sat <= 1.0):
        raise ValueError(f"friction_adapt_saturation must be in [0, 1], got {sat!r}")
    k = s.yaw_rate_noise_interval_exponent
    if not (np.isfinite(k) and 0.0 <= k <= 1.0):
        raise ValueError(f"yaw_rate_noise_interval_exponent must be in [0, 1], got {k!r}")
    dwell = s.observability_dwell_time
    if not (np.isfinite(dwell) and 0.0 <= dwell <= 10.0):
        raise ValueError(f"observability_dwell_time must be in [0, 10] s, got {dwell!r}")
    for name, bound in (("steering_offset", 0.05), ("yaw_rate_bias", 0.1)):
        value = getattr(s, name)
        if not (np.isfinite(value) and abs(value) <= bound):
            raise ValueError(f"{name} must be in [-{bound}, {bound}], got {value!r}")
    offsets = s.lateral_force_offsets
    if len(offsets) != 4 or not all(
        np.isfinite(o) and abs(o) <= MAX_LATERAL_FORCE_OFFSET for o in offsets
    ):
        raise ValueError(
            "lateral_force_offsets must be 4 values (FL, FR, RL, RR) within "
            f"+-{MAX_LATERAL_FORCE_OFFSET:g} N, got {offsets!r}"
        )
    for name in (
        "steering_offset_learning_time",
        "yaw_rate_bias_learning_time",
        "yaw_rate_bias_standstill_time",
        "lateral_force_offset_learning_time",
        "mass_from_loads_time",
    ):
        learn = getattr(s, name)
        if not (np.isfinite(learn) and 0.0 <= learn <= 3600.0):
            raise ValueError(f"{name} must be in [0, 3600] s, got {learn!r}")
    hold = s.resume_after_hold
    if not (np.isfinite(hold) and 0.0 <= hold <= 60.0):
        raise ValueError(f"resume_after_hold must be in [0, 60] s, got {hold!r}")
    rev = s.friction_reversion_time
    if not (np.isfinite(rev) and 0.0 <= rev <= 1000.0):
        raise ValueError(f"friction_reversion_time must be in [0, 1000] s, got {rev!r}")
    for name in ("excitation_window", "excitation_filter_time", "load_filter_time"):
        v = getattr(s, name)
        if not (np.isfinite(v) and v >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
    if s.excitation_window > 5.0:
        raise ValueError(f"excitation_window must be <= 5 s, got {s.excitation_window!r}")
    if not (np.isfinite(s.excitation_reference) and s.excitation_reference > 0.0):
        raise ValueError("excitation_reference must be finite and > 0")
    if not (np.isfinite(s.excitation_freeze_below) and 0.0 <= s.excitation_freeze_below <= 1.0):
        raise ValueError("excitation_freeze_below must be in [0, 1]")
    t = s.adaptive_noise_time_constant
    if not (np.isfinite(t) and t >= 0.0):
        raise ValueError(f"adaptive_noise_time_constant must be finite and >= 0, got {t!r}")
    if not (np.isfinite(s.adaptive_noise_max_scale) and s.adaptive_noise_max_scale >= 1.0):
        raise ValueError("adaptive_noise_max_scale must be finite and >= 1")
    tc = s.adaptive_noise_colour_time
    if not (np.isfinite(tc) and tc >= 0.0):
        raise ValueError(f"adaptive_noise_colour_time must be finite and >= 0, got {tc!r}")
    g = s.innovation_gate
    if not (np.isfinite(g) and g >= 0.0):
        raise ValueError(f"innovation_gate must be finite and >= 0, got {g!r}")
    numba_only = [
        f"{name} = {value:g}"
        for name, value in (
            ("adaptive_noise_time_constant", s.adaptive_noise_time_constant),
            ("innovation_gate", g),
        )
        if value > 0.0
    ]
    if numba_only and s.backend != "numba":
        zeros = " and ".join(f"{text.split(' =')[0]} = 0" for text in numba_only)
        raise ValueError(
            f"ukf_backend '{s.backend}' has no adaptive R nor innovation gate, which "
            f"{', '.join(numba_only)} turn on (numba only); with {zeros} the "
            f"'{s.backend}' backend runs the same filter without them"
        )
    t = s.innovation_gate_max_time
    if not (np.isfinite(t) and t >= 0.0):
        raise ValueError(f"innovation_gate_max_time must be finite and >= 0, got {t!r}")


# --- published defaults (SPEC.md "Tuning published in the study") -----------------

BETA_MEASUREMENT_VARIANCE = _pv.BETA_MEASUREMENT_VARIANCE
VY_MEASUREMENT_VARIANCE = _pv.VY_MEASUREMENT_VARIANCE
DEFAULT_TYRE_STIFFNESS = _pv.DEFAULT_TYRE_STIFFNESS


def default_settings(
    model: ModelName, measure_velocity: bool = False, backend: BackendName = "numba"
) -> FilterSettings:
    """SPEC's vehicle and UKF scaling with the model's published Q, R, x0 and P0.

    The model module declares its defaults (diagonals of Q, R, P0 and x0; see
    ``models.bicycle`` / ``models.four_wheel`` for the reasoning behind P0).
    """
    spec = get_model(model)
    return FilterSettings(
        model=model,
        measure_velocity=measure_velocity,
        vehicle=VehicleParameters(),
        ukf=UkfScaling(),
        process_noise=np.diag(spec.default_process_noise),
        measurement_noise=np.diag(spec.default_measurement_noise(measure_velocity)),
        initial_state=np.array(spec.default_initial_state),
        initial_covariance=np.diag(spec.default_initial_covariance),
        backend=backend,
    )


def state_names(model: ModelName) -> tuple[str, ...]:
    """State vector names of ``model`` (order of initial_state / process_noise)."""
    return get_model(model).state_names


def measurement_names(model: ModelName, measure_velocity: bool = False) -> tuple[str, ...]:
    """Measurement vector names of ``model`` and variant (order of measurement_noise)."""
    return get_model(model).measurement_names(measure_velocity)
