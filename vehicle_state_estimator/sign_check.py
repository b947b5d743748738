"""Sign agreement of steering, yaw rate and lateral force: a mirrored input.

A steering sensor, gyro or set of force sensors wired or configured with the wrong sign
convention (positive right instead of left, an IMU mounted upside down, forces in a
mirrored frame) gives plausible values of the wrong sign. The filter follows them: on
the sample lane change a mirrored steering took the bicycle filter's sideslip 4.6 deg
off (1.9 deg RMS) with every step valid.

Physics (REP-103, positive left): while a road car corners, its front road-wheel angle
delta, its yaw rate r and the sum of its lateral tyre forces F (m times the lateral
acceleration) share one sign: delta leads r through the tyre forces and F = m (vy' +
vx r). Counter-steering at the limit breaks this for moments, not over seconds. So,
over a window:

- delta (the mean of the front road-wheel angles), r and F are low-passed (first order,
  ``FILTER_TIME``), and their exponentially weighted variances and covariances taken
  over ``WINDOW_TIME``, while the car drives forward faster than ``MIN_SPEED``;
- judged when each of the three varies: standard deviations of at least
  ``MIN_STEER_STD``, ``MIN_YAW_RATE_STD`` and ``MIN_FORCE_STD`` times m g;
- an input is mirrored when its correlations with both others are below
  ``-MIN_CORRELATION`` while the other two correlate above ``MIN_CORRELATION``: the one
  input that disagrees with two that agree (two mirrored inputs look like the third
  one mirrored: the reason says so; estimates stop either way).
- cleared when all three correlate above ``MIN_CORRELATION`` again.

The pipeline then publishes nothing (invalid, logged at ERROR) until the verdict
clears: the estimate of a filter fed a mirrored input is wrong, not degraded.
"""

from __future__ import annotations

import math

from vehicle_state_estimator.signals import FloatArray

FILTER_TIME = 0.05
"""Time constant of the low-pass of delta, r and F, s."""
WINDOW_TIME = 2.0
"""Time constant of the exponentially weighted window, s."""
JUDGE_PERIOD = 0.005
"""The window and the verdict are updated every this long (the low-passes every step), s."""
MIN_SPEED = 5.0
"""Below this Vx, m/s, nothing is added to the window (parking: large angles, no force)."""
MIN_STEER_STD = 0.003
"""Smallest standard deviation of delta over the window that is judged, rad."""
MIN_YAW_RATE_STD = 0.02
"""Smallest standard deviation of r over the window that is judged, rad/s."""
MIN_FORCE_STD = 0.05
"""Smallest standard deviation of F over the window that is judged, times m g."""
MIN_CORRELATION = 0.5
"""A correlation beyond +-this counts as agreement / disagreement."""
MIN_WINDOW_WEIGHT = 1.0 - math.exp(-0.25)
"""Judged once the window has gathered a quarter ``WINDOW_TIME`` of samples (its
moments, weight-normalised, are those of the samples seen)."""

STEERING_SIGN = "steering"
YAW_RATE_SIGN = "yaw rate"
FORCE_SIGN = "lateral forces"
INPUTS = (STEERING_SIGN, YAW_RATE_SIGN, FORCE_SIGN)


class InputSignCheck:
    """Which of steering, yaw rate and lateral forces, if any, has the wrong sign."""

    def __init__(self, enabled: bool, weight: float) -> None:
        """Judge when ``enabled``; ``weight``: the vehicle's m g, N (scales F)."""
        self.enabled = enabled
        self.settings = (enabled, weight)
        """What it was built with (the pipeline rebuilds it when they change)."""
        self._force_scale = 1.0 / weight if weight > 0.0 and math.isfinite(weight) else 0.0
        self.correlations = [math.nan, math.nan, math.nan]
        """(delta, r), (delta, F), (r, F) of the last judgement, updated in place (the
        pipeline's statistics hold this list)."""
        self.reset()

    def reset(self) -> None:
        """Forget everything, the verdict too."""
        self.mirrored = ""
        """The input judged mirrored ("" = none)."""
        self.correlations[:] = (math.nan, math.nan, math.nan)
        self.judged_time = 0.0
        """How long the three were judged, s."""
        self.restart()

    def restart(self) -> None:
        """Forget the filters and the window, keep the verdict (timing restarted)."""
        self._filtered: list[float] | None = None
        self._sums = [0.0] * 10
        """Window sums of 1, delta, r, F, delta^2, r^2, F^2, delta r, delta F, r F."""
        self._since = 0.0

    def update(
        self, steer: FloatArray, yaw_rate: float, fy: FloatArray, speed: float, dt: float
    ) -> str:
        """Take one step (rad, rad/s, N, m/s, s; NaN = missing); return the mirrored input or ""."""
        if not self.enabled:
            return ""
        front_left, front_right, _, _ = steer.tolist()
        delta = 0.5 * (front_left + front_right)
        force = sum(fy.tolist()) * self._force_scale
        if not abs(delta) + abs(yaw_rate) + abs(force) < math.inf:  # a value missing
            return self.mirrored
        filtered = self._filtered
        if filtered is None:
            self._filtered = [delta, yaw_rate, force]
            return self.mirrored
        gain = min(1.0, dt / FILTER_TIME)
        filtered[0] += gain * (delta - filtered[0])
        filtered[1] += gain * (yaw_rate - filtered[1])
        filtered[2] += gain * (force - filtered[2])
        self._since += dt
        if self._since < JUDGE_PERIOD - 1e-9:
            return self.mirrored
        period, self._since = self._since, 0.0
        if not speed > MIN_SPEED:
            return self.mirrored
        self._judge(filtered, period)
        return self.mirrored

    def _judge(self, filtered: list[float], period: float) -> None:
        window_gain = min(1.0, period / WINDOW_TIME)
        keep = 1.0 - window_gain
        d, r, f = filtered
        sums = self._sums
        for i, value in enumerate((1.0, d, r, f, d * d, r * r, f * f, d * r, d * f, r * f)):
            sums[i] = keep * sums[i] + window_gain * value
        weight = sums[0]
        if weight < MIN_WINDOW_WEIGHT:
            return
        md, mr, mf = sums[1] / weight, sums[2] / weight, sums[3] / weight
        vd = sums[4] / weight - md * md
        vr = sums[5] / weight - mr * mr
        vf = sums[6] / weight - mf * mf
        if not (
            vd >= MIN_STEER_STD * MIN_STEER_STD
            and vr >= MIN_YAW_RATE_STD * MIN_YAW_RATE_STD
            and vf >= MIN_FORCE_STD * MIN_FORCE_STD
        ):
            return
        self.judged_time += period
        c_dr = (sums[7] / weight - md * mr) / math.sqrt(vd * vr)
        c_df = (sums[8] / weight - md * mf) / math.sqrt(vd * vf)
        c_rf = (sums[9] / weight - mr * mf) / math.sqrt(vr * vf)
        self.correlations[:] = (c_dr, c_df, c_rf)
        agree, disagree = MIN_CORRELATION, -MIN_CORRELATION
        if c_dr < disagree and c_df < disagree and c_rf > agree:
            self.mirrored = STEERING_SIGN
        elif c_dr < disagree and c_rf < disagree and c_df > agree:
            self.mirrored = YAW_RATE_SIGN
        elif c_df < disagree and c_rf < disagree and c_dr > agree:
            self.mirrored = FORCE_SIGN
        elif c_dr > agree and c_df > agree and c_rf > agree:
            self.mirrored = ""

    def reason(self) -> str:
        """The invalid reason the pipeline reports while an input is judged mirrored."""
        c_dr, c_df, c_rf = self.correlations
        return (
            f"{self.mirrored} mirrored (or the other two both are): its sign disagrees with "
            "the other two of steering, "
            f"yaw rate and lateral forces (correlations steering/yaw rate {c_dr:+.2f}, "
            f"steering/forces {c_df:+.2f}, yaw rate/forces {c_rf:+.2f}); check its sign "
            "convention (REP-103: positive left)"
        )
