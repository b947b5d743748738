"""Left/right agreement of each axle's measured lateral tyre forces: a wrong Fy calibration.

A load-sensing bearing whose Fy channel is mirrored (sign), mis-scaled (gain) or dead
(a constant while Fx and Fz are fine) still gives plausible numbers, and the filter
follows them: the wrong wheel's stiffness runs to a clamp, the others and the friction
with it, and the sideslip goes degrees off with every step valid. No single value is
absurd, but the two wheels of one axle disagree.

Physics: the two tyres of an axle run at nearly one slip angle (the track width changes
it only at second order), so their normalised lateral forces mu_i = Fy_i / Fz_i move
together while the lateral load transfer makes the forces themselves differ. Per axle:

- both wheels' Fy and Fz are low-passed (first order, gain a = dt / ``FILTER_TIME``)
  and divided: mu_L, mu_R;
- over an exponential window (``WINDOW_TIME``) their variances var_L, var_R about the
  window means, their covariance cov, and the noise variances n_L, n_R of the
  low-passed mu: a sample's noise s^2 from var(x_k - x_k-1) = 2 s^2 of the raw Fy and
  Fz, of which the low-pass passes a / (2 - a); judged once a window is full
  (``MIN_WINDOW_WEIGHT``);
- judged only while the axle is excited, the signals s_i = var_i - n_i summing to at
  least 2 ``MIN_EXCITATION``^2, and the larger signal ``MIN_SIGNAL_TO_NOISE`` times its
  noise (steady cornering, straight running or noise alone tell nothing; a constant Fy
  offset changes no variance, so it is not judged here);
- gain: ratio = s_big / var_small, the larger signal over the other side's raw variance,
  which noise only inflates, so that noise never makes the ratio large; g = sqrt(ratio)
  (reported left over right). Suspect when g > max_gain (a gain error, a dead channel);
- correlation rho = cov / sqrt(var_L var_R), judged where the smaller side's signal is
  ``CORRELATION_SIGNAL_TO_NOISE`` times its noise. Suspect when rho <
  ``MIN_CORRELATION`` (a mirrored channel: rho ~ -1);
- cleared when judged in agreement again: rho >= ``CLEAR_CORRELATION`` and g <=
  sqrt(max_gain). Between judgements the verdict stays as it was.

While an axle is suspect the pipeline drops both its wheels' Fy (the check cannot tell
which of the two is wrong) and flags the steps degraded; the filter goes on with the
other axle and the yaw rate. A missing (non-finite) value restarts the axle's filters
and window; a wheel whose low-passed load is below ``MIN_LOAD_SHARE`` of the axle's
mean (a wheel lifting), or loads that are not positive, are not judged.

Where the thresholds come from: the Ford's 70 runs of the accuracy plan (tuning seed;
the sample-suite manoeuvres, low friction, the limit runs, the load-degressive plant, the
high-friction runs and the laps, at 1 kHz and 100 Hz, with bearing forces at the sensor
noise, at 10x that noise with a 300 N bias, and forces derived from the IMU): no axle was
ever suspect; judged, healthy axles reached a gain of 1.33 at the sensor noise and 1.59
at 10x it (the load-degressive plant), and correlations down to 0.86. Noise: every
variance is taken about a window mean, and the noise part of the low-passed mu is
estimated from the samples' step-to-step differences and taken off the larger side;
without that, 10x noise at 100 Hz raised false suspicions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vehicle_state_estimator.signals import AXLES, FloatArray

FILTER_TIME = 0.05
"""Time constant of the low-pass of Fy and Fz before they are divided, s."""
WINDOW_TIME = 1.0
"""Time constant of the exponentially weighted means, variances and covariance, s."""
JUDGE_PERIOD = 0.005
"""The window and the verdict are updated every this long (the low-passes every step), s."""
MIN_EXCITATION = 0.15
"""Smallest standard deviation of the normalised lateral forces mu that is judged."""
MIN_SIGNAL_TO_NOISE = 20.0
"""Smallest ratio of signal to noise variance of the low-passed mu on the side with the
larger signal for the axle to be judged: the variances are taken over ~20 independent
noise samples (``WINDOW_TIME`` over the low-pass's correlation time), so their noise
parts scatter by ~30 %, which this keeps to a few per cent of the ratio."""
CORRELATION_SIGNAL_TO_NOISE = 4.0
"""The correlation is judged only where the smaller side's signal is this many times its
noise (the noise then attenuates a legitimate correlation to no less than ~0.85)."""
MIN_CORRELATION = 0.0
"""Below this left/right correlation of mu an axle becomes suspect: the two sides varying
against each other, which no healthy axle does (0.83 the least seen). At 0.3 a 29 kN
burst of one wheel for 0.1 s, which the filter's gate refuses, raised it."""
CLEAR_CORRELATION = 0.6
"""A suspect axle is cleared only at this correlation or above (and the gain in band)."""
MIN_WINDOW_WEIGHT = 1.0 - math.exp(-1.0)
"""An axle is judged once its moments have gathered one ``WINDOW_TIME`` of samples."""
OUTLIER_LIMIT = 3.0
"""A low-passed mu enters the window at most this many standard deviations (of the window,
at least ``MIN_EXCITATION``) from the window mean."""
MIN_LOAD_SHARE = 0.3
"""A wheel carrying less than this share of its axle's mean load is not judged."""

_WHEELS_OF_AXLE = ((0, 1), (2, 3))


def _within(mu: float, mean: float, mean_square: float) -> float:
    """``mu`` held within OUTLIER_LIMIT window standard deviations of ``mean``."""
    variance = max(mean_square - mean * mean, MIN_EXCITATION * MIN_EXCITATION)
    limit = OUTLIER_LIMIT * math.sqrt(variance)
    return min(max(mu, mean - limit), mean + limit)


@dataclass(frozen=True)
class AxleVerdict:
    """What the check says of one axle at a step.

    Attributes:
        axle: "front" or "rear".
        gain: g of the last judgement, left over right (module docstring: the larger
            side's signal over the other side's raw variance, square-rooted).
        correlation: rho of the last judgement (NaN when the smaller side was too noisy
            for it to be judged).
    """

    axle: str
    gain: float
    correlation: float

    def reason(self) -> str:
        """The degraded reason the pipeline reports while the axle is suspect."""
        correlation = self.correlation
        judged = f"{correlation:.2f}" if correlation == correlation else "not judged"
        return (
            f"{self.axle} wheel forces disagree left/right (Fy/Fz gain {self.gain:.2f}, "
            f"correlation {judged}): a wheel's Fy calibration or sign is wrong, "
            f"{self.axle} Fy rows dropped"
        )


class _AxleState:
    """Filters and moments of one axle (see the module docstring)."""

    __slots__ = (
        "fy_left", "fy_right", "fz_left", "fz_right", "last", "noise", "noise_weight",
        "step_noise", "settle", "sums", "judged_time",
        "suspect", "gain", "correlation",
    )  # fmt: skip

    def __init__(self) -> None:
        self.suspect = False
        self.gain = 1.0
        self.correlation = 1.0
        self.judged_time = 0.0
        self.restart()

    def restart(self) -> None:
        """Forget the filters and the window (a value went missing); keep the verdict."""
        self.fy_left = self.fy_right = self.fz_left = self.fz_right = math.nan
        self.last = (math.nan,) * 4
        self.noise = [0.0, 0.0, 0.0, 0.0]
        """Sample noise variances of Fy left, right, Fz left, right, N^2, times
        ``noise_weight`` (exponentially weighted sums)."""
        self.noise_weight = 0.0
        self.step_noise = (0.0, 0.0, 0.0, 0.0)
        self.settle = 0.0
        self.sums = [0.0] * 8
        """Window sums of 1, mu_L, mu_R, mu_L^2, mu_R^2, mu_L mu_R, n_L, n_R."""


class WheelForceCheck:
    """Per step, which axles' lateral forces disagree left/right (module docstring)."""

    def __init__(self, max_gain: float) -> None:
        """Judge with the gain band [1 / max_gain, max_gain]; ``max_gain`` 0 turns it off.

        Raises:
            ValueError: ``max_gain`` neither 0 nor finite and > 1.
        """
        if not (max_gain == 0.0 or (math.isfinite(max_gain) and max_gain > 1.0)):
            raise ValueError(f"max_gain must be 0 (off) or finite and > 1, got {max_gain!r}")
        self.max_gain = max_gain
        self._max_ratio = max_gain * max_gain
        """Largest variance ratio judged in agreement (the gain squared)."""
        self._clear_ratio = max_gain
        """A suspect axle is cleared at this variance ratio or below (gain sqrt(max_gain))."""
        self._axles = (_AxleState(), _AxleState())
        self._since = 0.0
        self.gains = [math.nan, math.nan]
        """Front and rear gain of the last judgement (left over right; NaN: not yet),
        updated in place (the pipeline's statistics hold this list)."""

    @property
    def judged_time(self) -> tuple[float, float]:
        """How long the front and the rear axle were judged (excited, above noise), s."""
        return (self._axles[0].judged_time, self._axles[1].judged_time)

    def reset(self) -> None:
        """Forget everything, the verdicts too (the pipeline was reset)."""
        self._axles = (_AxleState(), _AxleState())
        self._since = 0.0
        self.gains[:] = (math.nan, math.nan)

    def restart(self) -> None:
        """Forget the filters and moments, keep the verdicts (timing restarted).

        A wrong calibration outlives a gap in the stamps.
        """
        for state in self._axles:
            state.restart()

    @staticmethod
    def without(fy: FloatArray, verdicts: tuple[AxleVerdict, ...]) -> FloatArray:
        """``fy`` with the wheels of the axles of ``verdicts`` NaN (their rows dropped)."""
        dropped = fy.copy()
        for verdict in verdicts:
            left, right = _WHEELS_OF_AXLE[AXLES.index(verdict.axle)]
            dropped[left] = dropped[right] = math.nan
        return dropped

    def update(self, fy: FloatArray, fz: FloatArray, dt: float) -> tuple[AxleVerdict, ...]:
        """Take one step's forces (N, FL FR RL RR; NaN = missing) over ``dt`` (s).

        The low-passes run at every step, the window and the judgement every
        ``JUDGE_PERIOD`` (the low-passed signals change little in between).
        Returns the suspect axles' verdicts, front first (empty when both agree).
        """
        if not self.max_gain:
            return ()
        fy_values = fy.tolist()
        fz_values = fz.tolist()
        filter_gain = min(1.0, dt / FILTER_TIME)
        self._since += dt
        period = self._since
        judge = period >= JUDGE_PERIOD - 1e-9  # five 1 ms steps may sum to a hair under
        if judge:
            self._since = 0.0
        suspect: list[AxleVerdict] = []
        for index, (left, right) in enumerate(_WHEELS_OF_AXLE):
            state = self._axles[index]
            if self._filter(
                state,
                fy_values[left],
                fy_values[right],
                fz_values[left],
                fz_values[right],
                dt,
                filter_gain,
                judge,
            ) and self._judge(state, period, filter_gain):
                self.gains[index] = state.gain
            if state.suspect:
                suspect.append(AxleVerdict(AXLES[index], state.gain, state.correlation))
        return tuple(suspect)

    @staticmethod
    def _filter(
        state: _AxleState,
        fy_left: float,
        fy_right: float,
        fz_left: float,
        fz_right: float,
        dt: float,
        filter_gain: float,
        judge: bool,
    ) -> bool:
        """The low-passes (every step); True when the window is to be updated now."""
        finite = abs(fy_left) + abs(fy_right) + abs(fz_left) + abs(fz_right) < math.inf
        if not finite:  # NaN fails the comparison too
            state.restart()
            return False
        if state.settle == 0.0:
            state.fy_left, state.fy_right = fy_left, fy_right
            state.fz_left, state.fz_right = fz_left, fz_right
            judge = False  # no step-to-step difference yet
        else:
            if judge:
                # sample noise: var(x_k - x_k-1) = 2 s^2 (the signal moves little per step)
                last = state.last
                state.step_noise = (
                    0.5 * (fy_left - last[0]) ** 2,
                    0.5 * (fy_right - last[1]) ** 2,
                    0.5 * (fz_left - last[2]) ** 2,
                    0.5 * (fz_right - last[3]) ** 2,
                )
            state.fy_left += filter_gain * (fy_left - state.fy_left)
            state.fy_right += filter_gain * (fy_right - state.fy_right)
            state.fz_left += filter_gain * (fz_left - state.fz_left)
            state.fz_right += filter_gain * (fz_right - state.fz_right)
        state.last = (fy_left, fy_right, fz_left, fz_right)
        state.settle += dt
        return judge

    def _judge(self, state: _AxleState, period: float, filter_gain: float) -> bool:
        """Window update over ``period`` (s) and the verdict; True when it judged."""
        window_gain = min(1.0, period / WINDOW_TIME)
        keep = 1.0 - window_gain
        noise = state.noise
        for i, value in enumerate(state.step_noise):
            noise[i] = keep * noise[i] + window_gain * value
        state.noise_weight = keep * state.noise_weight + window_gain
        load_left, load_right = state.fz_left, state.fz_right
        least = MIN_LOAD_SHARE * 0.5 * (load_left + load_right)
        if not (state.settle >= 3.0 * FILTER_TIME and least > 0.0):
            return False
        if load_left < least or load_right < least:  # a wheel lifting: not judged
            return False
        mu_left = state.fy_left / load_left
        mu_right = state.fy_right / load_right
        # white noise of variance s^2 leaves s^2 a / (2 - a) after the low-pass (gain a);
        # mu = Fy / Fz carries the Fy noise and mu times the Fz noise. It is averaged
        # over the window as the variances are: the loads, and so mu's noise, move.
        passed = filter_gain / (2.0 - filter_gain) / max(state.noise_weight, window_gain)
        noise_left = passed * (noise[0] + mu_left * mu_left * noise[2]) / (load_left * load_left)
        noise_right = (
            passed * (noise[1] + mu_right * mu_right * noise[3]) / (load_right * load_right)
        )
        sums = state.sums
        weight = sums[0]
        if weight >= MIN_WINDOW_WEIGHT:
            # a burst of one wheel (a glitch the filter's gate refuses) would fill the
            # window's variance for seconds: each mu is held within OUTLIER_LIMIT
            # standard deviations (at least MIN_EXCITATION) of its window mean
            mu_left = _within(mu_left, sums[1] / weight, sums[3] / weight)
            mu_right = _within(mu_right, sums[2] / weight, sums[4] / weight)
        # exponentially weighted sums of 1, mu, mu^2, mu_L mu_R and the noise; divided by
        # the weight they are the window's moments from its first sample on
        sums[0] = keep * sums[0] + window_gain
        sums[1] = keep * sums[1] + window_gain * mu_left
        sums[2] = keep * sums[2] + window_gain * mu_right
        sums[3] = keep * sums[3] + window_gain * mu_left * mu_left
        sums[4] = keep * sums[4] + window_gain * mu_right * mu_right
        sums[5] = keep * sums[5] + window_gain * mu_left * mu_right
        sums[6] = keep * sums[6] + window_gain * noise_left
        sums[7] = keep * sums[7] + window_gain * noise_right
        weight = sums[0]
        if weight < MIN_WINDOW_WEIGHT or state.noise_weight < MIN_WINDOW_WEIGHT:
            return False
        mean_left, mean_right = sums[1] / weight, sums[2] / weight
        var_left = max(sums[3] / weight - mean_left * mean_left, 0.0)
        var_right = max(sums[4] / weight - mean_right * mean_right, 0.0)
        covariance = sums[5] / weight - mean_left * mean_right
        noise_left, noise_right = sums[6] / weight, sums[7] / weight
        signal_left = max(var_left - noise_left, 0.0)
        signal_right = max(var_right - noise_right, 0.0)
        if signal_left + signal_right < 2.0 * MIN_EXCITATION * MIN_EXCITATION:
            return False
        # noise only ever inflates a variance: the larger signal (noise taken off, which
        # needs it well above its noise) over the other side's raw variance can be too
        # large only by a fault, never by noise
        if signal_left >= signal_right:
            big, noise_big, small, noise_small = signal_left, noise_left, var_right, noise_right
        else:
            big, noise_big, small, noise_small = signal_right, noise_right, var_left, noise_left
        if big < MIN_SIGNAL_TO_NOISE * noise_big:
            return False
        state.judged_time += period
        ratio = big / small if small > 0.0 else math.inf
        gain = math.sqrt(ratio)
        state.gain = gain if signal_left >= signal_right else 1.0 / gain
        correlated = small >= (1.0 + CORRELATION_SIGNAL_TO_NOISE) * noise_small and small > 0.0
        correlation = covariance / math.sqrt(var_left * var_right) if correlated else math.nan
        state.correlation = correlation
        if ratio > self._max_ratio or correlation < MIN_CORRELATION:
            state.suspect = True
        elif correlation >= CLEAR_CORRELATION and ratio <= self._clear_ratio:
            state.suspect = False
        return True
