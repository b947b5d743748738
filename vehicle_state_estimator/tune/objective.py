"""Scores of one parameter set on the decoded bags (the trial of ``vse-tune``).

- ``truth``: per bag part, the sideslip RMS error against the ground truth (deg)
  plus ``stiffness_weight`` (deg) times the mean relative RMS error of the tyre
  stiffnesses where the bag has their truth; the score is the mean over parts.
- ``innovation``: the negative log-likelihood of the filter's innovations,
  sum over updates of log det S + v' S^-1 v over the rows present (up to the
  constant m log 2 pi per update, and twice the NLL), divided by the number of
  updates of all parts: nats per update. It needs no ground truth.

A part is a whole bag, or its first / last fraction (``--split``): the filter
starts fresh on each part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vehicle_state_estimator.diagnostics import nis_judgement
from vehicle_state_estimator.replay.arrays import StepArrays
from vehicle_state_estimator.replay.batch import BatchRun, CompiledRunner, run_reference
from vehicle_state_estimator.replay.metrics import accuracy, adaptation_summary
from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC, TruthCollector
from vehicle_state_estimator.settings import FilterSettings

OBJECTIVES = ("truth", "innovation")


@dataclass
class Part:
    """One bag (or a time part of it) to score on.

    Attributes:
        name: label in the report (``bag`` or ``bag[0:0.5]``).
        arrays: its decoded steps.
        truth: its ground truth (empty without truth topics).
    """

    name: str
    arrays: StepArrays
    truth: TruthCollector

    @property
    def has_truth(self) -> bool:
        """True when the part has a sideslip ground truth."""
        return self.truth.has(SIDESLIP_TOPIC)


def make_part(name: str, arrays: StepArrays) -> Part:
    """A part from decoded arrays."""
    return Part(name, arrays, arrays.truth_collector())


def run_part(part: Part, settings: FilterSettings) -> BatchRun:
    """The estimator over one part (compiled loop for the numba backend)."""
    if settings.backend == "numba":
        return CompiledRunner(settings).run(part.arrays)
    return run_reference(part.arrays, settings)


def nis_mean_per_dof(run: BatchRun) -> float:
    """Sum of v' S^-1 v over the published updates / the rows they used (NaN if none).

    The diagnostics' consistency figure (``diagnostics.nis_judgement``): about 1 when R
    and Q match the innovations, below ``NIS_MEAN_BAND`` when they are larger.
    """
    nis = np.asarray(run.estimates.get("nis", np.zeros(0)), dtype=float)
    dof = np.asarray(run.estimates.get("nis_dof", np.zeros(0)), dtype=float)
    used = np.isfinite(nis) & (dof > 0)
    updates = int(np.count_nonzero(used))
    _, mean, _ = nis_judgement(float(np.sum(nis[used])), int(np.sum(dof[used])), updates, 0)
    return mean


def part_metrics(part: Part, run: BatchRun) -> dict[str, Any]:
    """Per-part figures of the report: innovation NLL and NIS, sideslip and stiffness errors."""
    out: dict[str, Any] = {
        "steps": run.steps,
        "updates": run.updates(),
        "innovation_nll": run.innovation_nll(),
        "innovation_nll_per_update": run.innovation_nll_per_update(),
        "nis_mean_per_dof": nis_mean_per_dof(run),
        "mass_kg": adaptation_summary(run.estimates)["mass_kg"],
    }
    if part.has_truth:
        report = accuracy(run.estimates, part.truth)
        out["sideslip_rms_deg"] = report["sideslip_rms_deg"]
        out["sideslip_truth_rms_deg"] = report["sideslip_truth_rms_deg"]
        stiffness = {t: v["relative_rms"] for t, v in report["cornering_stiffness"].items()}
        finite = [v for v in stiffness.values() if math.isfinite(v)]
        out["stiffness_relative_rms"] = stiffness
        out["stiffness_relative_rms_mean"] = float(np.mean(finite)) if finite else math.nan
    return out


def score(objective: str, metrics: list[dict[str, Any]], stiffness_weight: float) -> float:
    """The objective value of the per-part metrics (lower is better; inf if undefined).

    ``truth``: the mean over the parts that have a ground truth.
    """
    if objective == "innovation":
        updates = sum(m["updates"] for m in metrics)
        total = sum(m["innovation_nll"] for m in metrics)
        value = total / updates if updates else math.inf
    else:
        terms = []
        for m in metrics:
            if "sideslip_rms_deg" not in m:
                continue  # a test part without truth (training parts must have it)
            term = m["sideslip_rms_deg"]
            stiffness = m.get("stiffness_relative_rms_mean", math.nan)
            if stiffness_weight > 0.0 and math.isfinite(stiffness):
                term += stiffness_weight * stiffness
            terms.append(term)
        value = float(np.mean(terms)) if terms else math.inf
    return value if math.isfinite(value) else math.inf


def evaluate(
    parts: list[Part], settings: FilterSettings, objective: str, stiffness_weight: float
) -> tuple[float, dict[str, dict[str, Any]]]:
    """(score, metrics per part name) of ``settings`` on ``parts``."""
    metrics = {part.name: part_metrics(part, run_part(part, settings)) for part in parts}
    return score(objective, list(metrics.values()), stiffness_weight), metrics
