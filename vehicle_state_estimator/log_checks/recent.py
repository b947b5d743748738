"""vse-replay's log checks, live: the forces' lag, the lateral balance, the load split, Iz.

Over a whole bag ``vse-replay`` measures how far the wheel forces lag the yaw rate
(``log_checks.force_lag``: forces derived from low-passed accelerations need
``wheel_force_delay``) and whether the speed, the yaw rate and the forces close the
lateral balance (``log_checks.lateral_balance``: a wheel radius, a gyro scale or a force
calibration off moves a steady sideslip by about 1 deg per 3 %, with every step
valid) and whether the wheel loads put the CoG where the vehicle block does
(``log_checks.load_split``) and the forces imply the configured yaw inertia
(``log_checks.yaw_inertia``). The node has no whole bag. ``RecentLogChecks`` keeps the
last ``WINDOW_S`` of the steps it is given, at most ``SAMPLE_RATE_HZ`` of them per
second (a 1 kHz log every fifth step: the lag moved by 0.3-0.6 ms on the sample bags
against the whole rate), and every ``PERIOD_S`` of message time hands them to the
same measurements.
A determined result replaces the last one; an undetermined one (a stretch without yaw
transients or without steady cornering) keeps it, so the diagnostics show the last
thing the log could tell. ``hints`` are the one-line advice the node logs and shows.

A run over 60 s at 200 Hz takes about 10 ms (the four checks): in the node's executor
that would stall the 1 kHz subscriptions (their queues hold 5 messages), so it runs on a
worker thread (numpy and scipy release the GIL) on a copy of the kept steps; the
result is taken up at the first step after it is done, or by ``finish`` (the end of a
bag). A run still busy when the next one is due is waited for, so every period is
measured.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from vehicle_state_estimator.log_checks.force_lag import ForceLag, lag_advice, measure_force_lag
from vehicle_state_estimator.log_checks.lateral_balance import (
    LateralBalance,
    balance_advice,
    measure_lateral_balance,
    unit_advice,
)
from vehicle_state_estimator.log_checks.load_split import LoadSplit, measure_load_split
from vehicle_state_estimator.log_checks.yaw_inertia import YawInertia, measure_yaw_inertia
from vehicle_state_estimator.signals import VehicleSignals

WINDOW_S = 60.0
"""Message time the checks look back over, s."""
PERIOD_S = 5.0
"""Message time between two runs of the checks, s."""
SAMPLE_RATE_HZ = 200.0
"""Largest rate of the steps kept, Hz."""
_COLUMNS = 19
"""stamp, speed, yaw rate, steer x4, Fx x4, Fy x4, Fz x4."""


_Results = tuple[ForceLag, LateralBalance, LoadSplit, YawInertia]


@dataclass(frozen=True)
class CheckedVehicle:
    """What the checks measure and judge with: the vehicle block and the force delay.

    Attributes:
        lf: CoG to front axle, m.
        lr: CoG to rear axle, m.
        wheel_force_delay: the delay the steps' forces were assembled with, s.
        track_front: front track width, m.
        track_rear: rear track width, m.
        yaw_inertia: the configured Iz, kg m^2.
    """

    lf: float
    lr: float
    wheel_force_delay: float
    track_front: float
    track_rear: float
    yaw_inertia: float


class RecentLogChecks:
    """vse-replay's log checks over the recent steps (module docstring)."""

    def __init__(self, vehicle: CheckedVehicle) -> None:
        """Checks for ``vehicle``."""
        self._rows = np.full((int(WINDOW_S * SAMPLE_RATE_HZ) + 1, _COLUMNS), math.nan)
        self._count = 0  # rows written in all (the ring index is count % len)
        self._last_kept = -math.inf
        self._next_run = math.nan
        self._worker: ThreadPoolExecutor | None = None
        self._pending: Future[_Results] | None = None
        self.configure(vehicle)
        self.force_lag: ForceLag | None = None
        """The last determined force lag (None: none yet)."""
        self.lateral_balance: LateralBalance | None = None
        """The last determined lateral balance (None: none yet)."""
        self.cornering_balance: LateralBalance | None = None
        """The last lateral balance with a cornering ratio (None: none yet)."""
        self.load_split: LoadSplit | None = None
        """The last determined load split (None: none yet)."""
        self.yaw_inertia: YawInertia | None = None
        """The last determined yaw inertia (None: none yet)."""

    def configure(self, vehicle: CheckedVehicle) -> None:
        """New vehicle geometry or delay: what was kept is measured afresh from now on."""
        self._vehicle = vehicle
        self.reset()

    def reset(self) -> None:
        """Forget the kept steps (a time jump, a reset); the last results stay shown."""
        if self._pending is not None:
            self._take()
        self._count = 0
        self._last_kept = -math.inf
        self._next_run = math.nan

    def add(self, signals: VehicleSignals) -> bool:
        """Keep ``signals`` (at most ``SAMPLE_RATE_HZ``); True when new results were taken up."""
        taken = self._pending is not None and self._pending.done() and self._take()
        stamp = signals.stamp
        if stamp - self._last_kept < 1.0 / SAMPLE_RATE_HZ - 1e-6:
            return taken
        self._last_kept = stamp
        row = self._rows[self._count % self._rows.shape[0]]
        row[0] = stamp
        row[1] = signals.speed
        row[2] = signals.yaw_rate
        row[3:7] = signals.steer
        row[7:11] = signals.fx
        row[11:15] = signals.fy
        row[15:19] = signals.fz
        self._count += 1
        if math.isnan(self._next_run):
            self._next_run = stamp + PERIOD_S
        if stamp < self._next_run:
            return taken
        self._next_run = stamp + PERIOD_S
        if self._pending is not None:
            taken = self._take() or taken  # still busy: waited for
        n = self._rows.shape[0]
        if self._count <= n:
            rows = self._rows[: self._count].copy()
        else:  # oldest first
            start = self._count % n
            rows = np.concatenate((self._rows[start:], self._rows[:start]))
        if self._worker is None:
            self._worker = ThreadPoolExecutor(1, thread_name_prefix="recent_log_checks")
        self._pending = self._worker.submit(_measure, rows, self._vehicle)
        return taken

    def finish(self) -> bool:
        """Wait for a run still busy and take up its results; True when there were some."""
        return self._pending is not None and self._take()

    def _take(self) -> bool:
        pending, self._pending = self._pending, None
        assert pending is not None
        try:
            lag, balance, split, inertia = pending.result()
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):
            return False  # data the measurements cannot take (none known): as undetermined
        if lag.determined:
            self.force_lag = lag
        if balance.determined:
            self.lateral_balance = balance
        if not math.isnan(balance.cornering_ratio):
            self.cornering_balance = balance
        if split.determined:
            self.load_split = split
        if inertia.determined:
            self.yaw_inertia = inertia
        return True

    def hints(self) -> list[tuple[str, str]]:
        """(key, advice) for each result worth acting on (the advice of ``vse-replay``)."""
        out = []
        lag = self.force_lag
        if lag is not None and lag.suggested_s is not None:
            advice = lag_advice(lag.lag_s, lag.correlation, lag.configured_s, lag.suggested_s)
            if advice:
                out.append(("wheel_force_lag", advice))
        cornering = self.cornering_balance
        advice = (
            ""
            if cornering is None
            else unit_advice(cornering.cornering_ratio, cornering.cornering_s)
        )
        balance = self.lateral_balance
        if not advice and balance is not None:
            advice = balance_advice(balance.ratio, balance.steady_s)
        if advice:
            out.append(("lateral_balance", advice))
        vehicle = self._vehicle
        split = self.load_split
        advice = "" if split is None else split.advice(vehicle.lf, vehicle.lr)
        if advice:
            out.append(("load_split", advice))
        inertia = self.yaw_inertia
        advice = "" if inertia is None else inertia.advice(vehicle.yaw_inertia)
        if advice:
            out.append(("yaw_inertia", advice))
        return out


def _measure(rows: np.ndarray, vehicle: CheckedVehicle) -> _Results:
    """The measurements of kept steps (rows: stamp, speed, yaw rate, steer, Fx, Fy, Fz).

    Each over the newest stretch in which every row carries what it needs (since the last
    missing value): a gap (a wheel refused for half a second) would join the signals
    across it, and on the sample lane change that measured a 10 ms lag instead of 5.
    """
    lag_rows = _since_last_gap(rows, _LAG_COLUMNS)
    t, yaw_rate = lag_rows[:, 0], lag_rows[:, 2]
    steer, fx, fy = lag_rows[:, 3:7], lag_rows[:, 7:11], lag_rows[:, 11:15]
    v = vehicle
    lag = measure_force_lag(t, yaw_rate, steer, fx, fy, v.lf, v.lr, v.wheel_force_delay)
    inertia = measure_yaw_inertia(
        t, yaw_rate, steer, fx, fy, v.lf, v.lr, v.track_front, v.track_rear
    )
    b = _since_last_gap(rows, slice(0, _COLUMNS))
    balance = measure_lateral_balance(
        b[:, 0], b[:, 1], b[:, 2], b[:, 3:7], b[:, 7:11], b[:, 11:15], b[:, 15:19]
    )
    s = _since_last_gap(rows, _SPLIT_COLUMNS)
    split = measure_load_split(s[:, 0], s[:, 1], s[:, 7:11], s[:, 15:19])
    return lag, balance, split, inertia


_LAG_COLUMNS = np.r_[0, 2:15]
"""The columns the force lag and the yaw inertia need: stamp, yaw rate, steer, Fx, Fy."""
_SPLIT_COLUMNS = np.r_[0, 1, 7:11, 15:19]
"""The columns the load split needs: stamp, speed, Fx, Fz."""


def _since_last_gap(rows: np.ndarray, columns: np.ndarray | slice) -> np.ndarray:
    """The rows after the last one with a non-finite value in ``columns``."""
    bad = np.flatnonzero(~np.all(np.isfinite(rows[:, columns]), axis=1))
    return rows[bad[-1] + 1 :] if bad.size else rows
