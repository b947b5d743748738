"""The estimates of a replay as arrays (what the report, the plot and the bag writer use)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vehicle_state_estimator.signals import Estimate, FloatArray


@dataclass
class EstimateLog:
    """Append-only record of estimates; ``arrays()`` converts once at the end."""

    stamp: list[float] = field(default_factory=list)
    sideslip: list[float] = field(default_factory=list)
    sideslip_variance: list[float] = field(default_factory=list)
    velocity: list[FloatArray] = field(default_factory=list)
    velocity_covariance: list[FloatArray] = field(default_factory=list)
    stiffness: dict[str, list[float]] = field(default_factory=dict)
    held: list[bool] = field(default_factory=list)
    nis: list[float] = field(default_factory=list)
    nis_dof: list[int] = field(default_factory=list)
    observable: list[bool] = field(default_factory=list)

    def append(self, estimate: Estimate) -> None:
        """Record one estimate."""
        self.stamp.append(estimate.stamp)
        self.sideslip.append(estimate.sideslip)
        self.sideslip_variance.append(estimate.sideslip_variance)
        self.velocity.append(estimate.velocity)
        self.velocity_covariance.append(estimate.velocity_covariance)
        for tyre, value in estimate.cornering_stiffness.items():
            self.stiffness.setdefault(tyre, []).append(value)
        self.held.append(estimate.health.held)
        self.nis.append(estimate.health.nis)
        self.nis_dof.append(estimate.health.nis_dof)
        self.observable.append(estimate.health.stiffness_observable)

    def __len__(self) -> int:
        return len(self.stamp)

    def arrays(self) -> dict[str, FloatArray]:
        """Name -> array (``stiffness/<tyre>`` for each tyre)."""
        out: dict[str, FloatArray] = {
            "stamp": np.asarray(self.stamp),
            "sideslip": np.asarray(self.sideslip),
            "sideslip_variance": np.asarray(self.sideslip_variance),
            "velocity": np.asarray(self.velocity).reshape(-1, 3),
            "velocity_covariance": np.asarray(self.velocity_covariance).reshape(-1, 3, 3),
            "held": np.asarray(self.held, dtype=bool),
            "nis": np.asarray(self.nis),
            "nis_dof": np.asarray(self.nis_dof),
            "observable": np.asarray(self.observable, dtype=bool),
        }
        for tyre, values in self.stiffness.items():
            out[f"stiffness/{tyre}"] = np.asarray(values)
        return out
