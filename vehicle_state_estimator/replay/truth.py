"""Ground-truth topics of the simulator's bags and their collection into arrays.

Truth messages are std_msgs/Float64 without a header: their bag log time is the
sample time they belong to (that is how the simulator writes them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vehicle_state_estimator.signals import AXLES, WHEELS, FloatArray

FLOAT64 = "std_msgs/msg/Float64"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
SIDESLIP_TOPIC = "/ground_truth/sideslip_angle"
LATERAL_ACCELERATION_TOPIC = "/ground_truth/lateral_acceleration"
TWIST_TOPIC = "/ground_truth/twist"
TYRES: tuple[str, ...] = (*WHEELS, *AXLES)
STIFFNESS_TOPICS: dict[str, str] = {t: f"/ground_truth/cornering_stiffness/{t}" for t in TYRES}

TRUTH_TOPICS: dict[str, str] = {
    SIDESLIP_TOPIC: FLOAT64,
    LATERAL_ACCELERATION_TOPIC: FLOAT64,
    TWIST_TOPIC: TWIST_STAMPED,
    **{topic: FLOAT64 for topic in STIFFNESS_TOPICS.values()},
}


@dataclass
class TruthSeries:
    """Time series of one truth quantity: log times (s) and values (lists or arrays)."""

    time: list[float] | FloatArray = field(default_factory=list)
    value: list[float] | FloatArray = field(default_factory=list)

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        """(time s, value) as arrays."""
        return np.asarray(self.time, dtype=float), np.asarray(self.value, dtype=float)


@dataclass
class TruthCollector:
    """Collects the truth topics of a bag, keyed by topic."""

    series: dict[str, TruthSeries] = field(default_factory=dict)

    def add(self, topic: str, log_time_ns: int, message: object) -> None:
        """Record one truth message (Float64 data, or the twist's Vx, Vy, r)."""
        t = log_time_ns * 1e-9
        if topic == TWIST_TOPIC:
            twist = message.twist  # type: ignore[attr-defined]
            for suffix, value in (
                ("vx", twist.linear.x),
                ("vy", twist.linear.y),
                ("yaw_rate", twist.angular.z),
            ):
                self._append(f"{topic}/{suffix}", t, value)
        else:
            self._append(topic, t, message.data)  # type: ignore[attr-defined]

    def add_arrays(self, topic: str, log_time_ns: np.ndarray, values: np.ndarray) -> None:
        """Record all messages of one truth topic at once (replaces what ``add`` collected).

        Args:
            topic: a ``TRUTH_TOPICS`` topic.
            log_time_ns: log times, int64 ns.
            values: (n, fields) ``cdr_bulk.decode_values`` rows (Float64: data; the
                twist: linear x, y, z, angular x, y, z).
        """
        if len(log_time_ns) == 0:
            return
        t = np.asarray(log_time_ns, dtype=np.int64) * 1e-9  # as add: float(ns) * 1e-9
        values = np.asarray(values, dtype=float)
        if topic == TWIST_TOPIC:
            for suffix, column in (("vx", 0), ("vy", 1), ("yaw_rate", 5)):
                self.series[f"{topic}/{suffix}"] = TruthSeries(
                    t, np.ascontiguousarray(values[:, column])
                )
        else:
            self.series[topic] = TruthSeries(t, np.ascontiguousarray(values[:, 0]))

    def _append(self, key: str, t: float, value: float) -> None:
        entry = self.series.setdefault(key, TruthSeries())
        entry.time.append(t)
        entry.value.append(float(value))

    def has(self, key: str) -> bool:
        """True when the bag had this truth series."""
        return key in self.series and len(self.series[key].time) > 0

    def get(self, key: str) -> tuple[FloatArray, FloatArray]:
        """(time s, value) of a series (empty arrays when absent)."""
        if key not in self.series:
            return np.zeros(0), np.zeros(0)
        return self.series[key].arrays()
