"""The estimates of a replay as arrays (what the report, the plot and the bag writer use)."""

from __future__ import annotations

import numpy as np

from vehicle_state_estimator.signals import Estimate, FloatArray

_ndarray = np.ndarray
_SHAPE_3 = (3,)
_SHAPE_3X3 = (3, 3)
_NAN4 = (float("nan"),) * 4


class EstimateLog:
    """Append-only record of estimates; ``arrays()`` converts once at the end.

    One tuple of Python scalars per estimate, and the velocity and its covariance
    as Python floats on two flat lists (cheap to append, small to keep: the
    estimates' arrays are not retained; flat lists convert ~10x faster than nested).
    """

    def __init__(self) -> None:
        self._rows: list[tuple] = []
        self._velocity: list[float] = []  # 3 per estimate
        self._velocity_covariance: list[float] = []  # 9 per estimate, row-major
        self._tyres: tuple[str, ...] | None = None
        self._stiffness: list[tuple[float, ...]] = []
        self._other_stiffness: dict[str, list[float]] | None = None

    def append(self, estimate: Estimate) -> None:
        """Record one estimate."""
        health = estimate.health
        self._rows.append(
            (
                estimate.stamp,
                estimate.sideslip,
                estimate.sideslip_variance,
                health.held,
                health.nis,
                health.nis_dof,
                health.stiffness_observable,
                getattr(health, "excitation", float("nan")),
                getattr(health, "steering_offset", float("nan")),
                getattr(health, "yaw_rate_bias", float("nan")),
                getattr(health, "mass", float("nan")),
                getattr(health, "lateral_force_offsets", _NAN4),
            )
        )
        velocity = estimate.velocity
        covariance = estimate.velocity_covariance
        if type(velocity) is not _ndarray:  # the estimator's are arrays; spare the asarray
            velocity = np.asarray(velocity)
        if type(covariance) is not _ndarray:
            covariance = np.asarray(covariance)
        if velocity.shape != _SHAPE_3 or covariance.shape != _SHAPE_3X3:
            raise ValueError(
                f"velocity {velocity.shape} / covariance {covariance.shape}: expected (3,), (3, 3)"
            )
        self._velocity += velocity.tolist()
        self._velocity_covariance += covariance.ravel().tolist()
        stiffness = estimate.cornering_stiffness
        if self._tyres is None:
            self._tyres = tuple(stiffness)
        if self._other_stiffness is None and tuple(stiffness) == self._tyres:
            self._stiffness.append(tuple(stiffness.values()))
        else:  # tyres changed mid-log (never within one estimator): per-tyre lists
            self._per_tyre_fallback()
            for tyre, value in stiffness.items():
                self._other_stiffness.setdefault(tyre, []).append(value)  # type: ignore[union-attr]

    def _per_tyre_fallback(self) -> None:
        if self._other_stiffness is None:
            tyres = self._tyres or ()
            self._other_stiffness = {
                tyre: [row[i] for row in self._stiffness] for i, tyre in enumerate(tyres)
            }

    def __len__(self) -> int:
        return len(self._rows)

    def arrays(self) -> dict[str, FloatArray]:
        """Name -> array (``stiffness/<tyre>`` for each tyre)."""
        columns = list(zip(*self._rows, strict=True)) if self._rows else [()] * 12
        (stamp, sideslip, variance, held, nis, nis_dof, observable, excitation, offset, bias,
         mass, fy_offset) = columns  # fmt: skip
        out: dict[str, FloatArray] = {
            "stamp": np.asarray(stamp),
            "sideslip": np.asarray(sideslip),
            "sideslip_variance": np.asarray(variance),
            "velocity": np.asarray(self._velocity, dtype=float).reshape(-1, 3),
            "velocity_covariance": np.asarray(self._velocity_covariance, dtype=float).reshape(
                -1, 3, 3
            ),
            "held": np.asarray(held, dtype=bool),
            "nis": np.asarray(nis),
            "nis_dof": np.asarray(nis_dof),
            "observable": np.asarray(observable, dtype=bool),
            "excitation": np.asarray(excitation, dtype=float),
            "steering_offset": np.asarray(offset, dtype=float),
            "yaw_rate_bias": np.asarray(bias, dtype=float),
            "mass": np.asarray(mass, dtype=float),
            "lateral_force_offset": np.asarray(fy_offset, dtype=float).reshape(-1, 4),
        }
        if self._other_stiffness is not None:
            for tyre, values in self._other_stiffness.items():
                out[f"stiffness/{tyre}"] = np.asarray(values)
        elif self._tyres is not None:
            for tyre, values in zip(self._tyres, zip(*self._stiffness, strict=True), strict=True):
                out[f"stiffness/{tyre}"] = np.asarray(values)
        return out
