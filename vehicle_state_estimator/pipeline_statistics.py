"""What the pipeline counts, ROS-free: per-input counters, step counts by validity, NIS.

The diagnostics judge the change of these cumulative counters over their window; the
replay report prints them. ``count_health`` adds one estimator step's health.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field

from scipy.stats import chi2

from vehicle_state_estimator.log_checks.force_lag import ForceLag
from vehicle_state_estimator.log_checks.lateral_balance import LateralBalance
from vehicle_state_estimator.log_checks.load_split import LoadSplit
from vehicle_state_estimator.log_checks.yaw_inertia import YawInertia
from vehicle_state_estimator.signals import FilterHealth
from vehicle_state_estimator.step_timing import ALL_INPUTS

VALID, DEGRADED, INVALID = "valid", "degraded", "invalid"

NIS_QUANTILE = 0.99
"""A step's NIS above chi2.ppf(NIS_QUANTILE, dof) counts as high (1 % of a consistent filter)."""

NIS_HIGH = tuple(float(chi2.ppf(NIS_QUANTILE, dof)) if dof else math.inf for dof in range(33))


@dataclass(frozen=True)
class StepStatus:
    """Validity of the latest step: ``level`` (VALID / DEGRADED / INVALID) and why."""

    level: str = INVALID
    reasons: tuple[str, ...] = ("no filter step yet",)
    stamp_ns: int = -1


class SecondsOfNs:
    """An attribute in float seconds (NaN for None) over an integer-ns attribute, settable.

    Reading gives ns * 1e-9; setting stores round(s * 1e9), or None for NaN.
    """

    def __init__(self, ns_attribute: str, doc: str) -> None:
        self._ns_attribute = ns_attribute
        self.__doc__ = doc + " NaN before the first (a view of ``" + ns_attribute + "``)."

    def __get__(self, owner: object, owner_type: type | None = None) -> float:
        if owner is None:
            return self  # type: ignore[return-value]  # the class attribute: the descriptor
        stamp = getattr(owner, self._ns_attribute)
        return math.nan if stamp is None else stamp * 1e-9

    def __set__(self, owner: object, seconds: float) -> None:
        setattr(owner, self._ns_attribute, None if math.isnan(seconds) else round(seconds * 1e9))


@dataclass
class InputStatistics:
    """Counters of one input (message-time based, so replay and live agree)."""

    received: int = 0
    """Messages given to the pipeline."""
    accepted: int = 0
    """Messages that became samples (passed the adapter and the stream checks)."""
    rejected: Counter[str] = field(default_factory=Counter)
    """Refused messages by reason code."""
    first_rejection: dict[str, str] = field(default_factory=dict)
    """Reason code -> the detail of its first refused message (what a summary quotes)."""
    stamp_minus_log_time_s: float = math.nan
    """A replay's median of header stamp minus the bag's log time, s (NaN live)."""
    first_frame_id: str | None = None
    """A replay's header.frame_id of the input's first message (None live, or no header)."""
    stale_steps: int = 0
    """Steps at which the input had no fresh sample."""
    substituted_steps: int = 0
    """Stale steps at which its last value stood in."""
    missed: int = 0
    """Messages missing by the stamps (gaps longer than 1.5 expected periods)."""
    lost: int = 0
    """Messages the middleware reported lost."""
    last_stamp_ns: int | None = None
    """Stamp of the newest accepted sample, integer ns (None before the first)."""
    first_stamp_ns: int | None = None
    """Stamp of the first accepted sample since the stamps last went back (a confirmed time
    jump: a player restarted), integer ns (None before the first)."""
    accepted_at_first_stamp: int = 1
    """``accepted`` when the sample of ``first_stamp_ns`` was accepted."""

    last_stamp = SecondsOfNs("last_stamp_ns", "Stamp of the newest accepted sample, s.")
    first_stamp = SecondsOfNs("first_stamp_ns", "Stamp of the first accepted sample, s.")

    def rate_hz(self) -> float:
        """Mean rate of accepted samples over their stamps since ``first_stamp``, Hz.

        NaN before two samples. After a time jump back the count starts again: the
        samples before it are not of the stamps since (a rate of 8000 Hz on a 1 kHz
        input for seconds after a player restarted).
        """
        samples = self.accepted - self.accepted_at_first_stamp
        span = self.last_stamp - self.first_stamp
        return samples / span if samples > 0 and span > 0 else math.nan


@dataclass
class PipelineStatistics:
    """Everything the diagnostics report, ROS-free.

    Counters are cumulative; the diagnostics judge their change over a window.

    Attributes:
        inputs: per-input counters.
        steps: filter steps run or held.
        held: held steps by reason.
        resets: filter re-initialisations (timing restarts, numerical resets, service calls).
        divergences: resets because the filter diverged (numerical, or an absurd estimate).
        time_jumps: confirmed time jumps (each also a reset).
        covariance_repairs: steps at which the covariance was repaired.
        observable_steps: steps at which the stiffness was observable.
        last_excitation: the latest step's stiffness excitation level in [0, 1]
            (``FilterHealth.excitation``; NaN before the first step or when not computed).
        excitation_sum, excitation_steps: sum and count of the finite excitation levels.
        last_steering_offset: the front steering offset in use at the latest step, rad
            (``FilterHealth.steering_offset`` of a step that ran the filter, the
            estimator's ``zero_errors_in_use`` at a held one; NaN before a step).
        last_yaw_rate_bias: the yaw-rate bias in use at that step, rad/s (the same way).
        last_mass: the vehicle mass of the latest step's process model, kg (NaN
            before the first step that ran the filter).
        last_lateral_force_offsets: the Fy zero errors (FL FR RL RR) taken off at
            that step, N (``FilterHealth.lateral_force_offsets``; NaN before it).
        wheel_force_gains: the front and rear axle's left/right Fy/Fz gain of the wheel
            force check's last judgement (NaN: not judged yet or the check off; the
            check's own list).
        sign_correlations: the sign check's last correlations steering / yaw rate,
            steering / lateral forces, yaw rate / lateral forces (the check's own list).
        force_lag, lateral_balance, load_split, yaw_inertia: the recent log checks' last
            determined results (``log_checks.recent``; None: none yet, or the checks off).
        log_hints: their (key, advice) worth acting on, as of their last run.
        valid_steps, degraded_steps, invalid_steps: steps by validity.
        invalid: invalid steps by reason.
        degraded: degraded steps by reason.
        gated: measurement rows refused by the filter's innovation gate, by row.
        nis_sum, nis_dof_sum, nis_steps, nis_high: sum of NIS, of its degrees of freedom,
            updates, and updates with NIS above its per-step chi-square NIS_QUANTILE.
        predicted_steps: prediction-only sub-steps run through trigger gaps.
        status: validity of the latest step.
        nis: recent (NIS, dof) pairs.
        step_time_s: recent wall-clock durations of estimator steps, s.
    """

    inputs: dict[str, InputStatistics] = field(
        default_factory=lambda: {name: InputStatistics() for name in ALL_INPUTS}
    )
    steps: int = 0
    held: Counter[str] = field(default_factory=Counter)
    resets: int = 0
    divergences: int = 0
    time_jumps: int = 0
    covariance_repairs: int = 0
    observable_steps: int = 0
    last_observable: bool = False
    last_excitation: float = math.nan
    excitation_sum: float = 0.0
    excitation_steps: int = 0
    last_steering_offset: float = math.nan
    last_yaw_rate_bias: float = math.nan
    last_mass: float = math.nan
    last_lateral_force_offsets: tuple[float, ...] = (math.nan,) * 4
    wheel_force_gains: list[float] = field(default_factory=lambda: [math.nan, math.nan])
    sign_correlations: list[float] = field(default_factory=lambda: [math.nan] * 3)
    force_lag: ForceLag | None = None
    lateral_balance: LateralBalance | None = None
    load_split: LoadSplit | None = None
    yaw_inertia: YawInertia | None = None
    log_hints: list[tuple[str, str]] = field(default_factory=list)
    last_stamp: float = math.nan
    valid_steps: int = 0
    degraded_steps: int = 0
    invalid_steps: int = 0
    invalid: Counter[str] = field(default_factory=Counter)
    degraded: Counter[str] = field(default_factory=Counter)
    gated: Counter[str] = field(default_factory=Counter)
    nis_sum: float = 0.0
    nis_dof_sum: int = 0
    nis_steps: int = 0
    nis_high: int = 0
    predicted_steps: int = 0
    status: StepStatus = field(default_factory=StepStatus)
    nis: deque[tuple[float, int]] = field(default_factory=lambda: deque(maxlen=1000))
    step_time_s: deque[float] = field(default_factory=lambda: deque(maxlen=1000))

    def count_health(self, health: FilterHealth) -> None:
        """Count one estimator step's health: holds, repairs, resets, NIS, gated rows.

        A numerical reset of the filter counts as a reset and a divergence. An update's
        NIS is high above chi2.ppf(NIS_QUANTILE, dof).
        """
        held, repaired, reset = health.held, health.covariance_repaired, health.reset
        if held or repaired or reset:  # rare: one test on the common path
            if held:
                self.held[health.hold_reason or "held"] += 1
            self.covariance_repairs += repaired
            self.resets += reset
            self.divergences += reset
        dof = health.nis_dof
        nis = health.nis
        if dof > 0 and math.isfinite(nis):
            self.nis.append((nis, dof))
            self.nis_sum += nis
            self.nis_dof_sum += dof
            self.nis_steps += 1
            if nis > NIS_HIGH[dof if dof < len(NIS_HIGH) else -1]:
                self.nis_high += 1
        for row in health.gated_rows:
            self.gated[row] += 1
        observable = health.stiffness_observable
        self.last_observable = observable
        excitation = health.excitation
        self.last_excitation = excitation
        if excitation == excitation:  # finite (NaN: not computed)
            self.excitation_sum += excitation
            self.excitation_steps += 1
        if observable:
            self.observable_steps += 1
        offset = health.steering_offset
        if offset == offset:
            self.last_steering_offset = offset
        bias = health.yaw_rate_bias
        if bias == bias:
            self.last_yaw_rate_bias = bias
        mass = health.mass
        if mass == mass:
            self.last_mass = mass
        offsets = health.lateral_force_offsets
        if offsets[0] == offsets[0]:
            self.last_lateral_force_offsets = offsets

    def total_rejected(self) -> int:
        """All refused messages of all inputs."""
        return sum(sum(s.rejected.values()) for s in self.inputs.values())


VALID_STATUS = StepStatus(VALID, (), -1)
"""The status of a plainly valid step (shared: no object per step)."""


def reason_key(reason: str) -> str:
    """A reason without its numbers (for counting and for change detection)."""
    return reason.split(" (", 1)[0].split(":", 1)[0]
