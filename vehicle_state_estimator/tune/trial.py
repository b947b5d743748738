"""One ``vse-tune`` run's setup: configuration, space, decoded parts, and the trial function."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
from typing import Any

from vehicle_state_estimator.log_checks.force_smoothness import ForceSmoothness
from vehicle_state_estimator.parameters import Configuration, build_configuration
from vehicle_state_estimator.tune import study as st
from vehicle_state_estimator.tune.force_delay import DelayChoice
from vehicle_state_estimator.tune.objective import Part, evaluate
from vehicle_state_estimator.tune.space import SearchSpace


@dataclass
class Setup:
    """Everything a trial and the report need, built from the command line."""

    args: argparse.Namespace
    config: Configuration
    space: SearchSpace
    train: list[Part]
    test: list[Part]
    worker: st.WorkerSettings
    force_delay: DelayChoice | None = None
    """How ``wheel_force_delay`` was settled (None: kept as given, not measured)."""
    base_train: list[Part] | None = None
    """The training parts decoded with the base configuration's own delay (None: ``train``)."""
    base_test: list[Part] | None = None
    """The same of the test parts (None: ``test``)."""
    space_note: str | None = None
    """Why the default search space was narrowed (``space.for_low_passed_forces``), or None."""
    log_notes: list[str] = field(default_factory=list)
    """What the bags' own checks say makes them unfit to tune on (a unit error)."""
    force_smoothness: ForceSmoothness | None = None
    """Whether the training parts' forces are smooth (``log_checks.force_smoothness``)."""

    @property
    def delay_changed(self) -> bool:
        """The trials run with a ``wheel_force_delay`` other than the base's own."""
        return self.base_train is not None and self.base_train is not self.train

    def evaluate(self, point: dict[str, float]) -> tuple[float, dict[str, Any]]:
        """Score of ``point`` on the training parts (``study.Evaluate``)."""
        settings = self.settings_of(point)
        value, metrics = evaluate(
            self.train, settings, self.args.objective, self.args.stiffness_weight
        )
        return value, {name: _compact(m) for name, m in metrics.items()}

    def settings_of(self, point: dict[str, float]) -> Any:
        """Validated filter settings of ``point`` (numba backend for the compiled loop)."""
        try:
            config = build_configuration(self.space.values(point, self.config))
        except ValueError as error:
            raise st.InvalidTrial(str(error)) from error
        return replace(config.filter, backend="numba")


def _compact(metrics: dict[str, Any]) -> dict[str, float]:
    keys = ("innovation_nll_per_update", "sideslip_rms_deg", "stiffness_relative_rms_mean")
    return {k: metrics[k] for k in keys if k in metrics}
