"""``vse-tune``'s choice of ``wheel_force_delay``: measured on the logs, kept if it is likelier.

A decoding parameter cannot be searched trial by trial (the steps are assembled with
it), so it is settled before the search, without ground truth:

1. the forces' lag behind the yaw rate is measured on every training bag
   (``replay.force_lag``; the first ``--split`` fraction only); the candidate is the
   median of the determined ones, when it is at least ``SUGGEST_ABOVE_S`` away from
   the configured delay;
2. the base configuration runs over the training parts with the configured delay and
   with the candidate; the candidate is kept when it lowers the study's objective
   (``innovation``: the innovation negative log-likelihood per update, no truth
   needed; ``truth``: the sideslip error). With ``innovation``, forces derived from
   filtered accelerations pass (docs/accuracy.md: 0.2-0.9 nats per update lower) and
   the bearing forces of the sample bags, whose 5-10 ms lag is the body's roll
   coupling, do not (with the shipped noise settings).

TUNE.json's ``base`` is the base configuration as given (its delay); the trials and
TUNED.yaml run with the chosen one.

``--force-delay keep`` or an explicit ``--set wheel_force_delay=...`` skips this.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.parameters import Configuration, build_configuration
from vehicle_state_estimator.replay.arrays import StepArrays, force_lag_of
from vehicle_state_estimator.replay.arrays_cache import load_arrays, warm_cache
from vehicle_state_estimator.replay.force_lag import SUGGEST_ABOVE_S
from vehicle_state_estimator.tune.objective import evaluate, make_part

PARAMETER = "wheel_force_delay"


@dataclass(frozen=True)
class DelayChoice:
    """What ``choose_force_delay`` measured and decided (TUNE.json ``wheel_force_delay``).

    Attributes:
        configured_s: the base configuration's delay, s.
        chosen_s: the delay of the tuned configuration, s.
        candidate_s: the measured delay tried, s (None: none worth trying).
        objective: the objective that decided.
        score_configured: its value with the configured delay (None: not run).
        score_candidate: the same with the candidate (None: not run).
        measured: per training bag, ``ForceLag.report()``.
        reason: why the chosen delay was chosen.
    """

    configured_s: float
    chosen_s: float
    candidate_s: float | None
    objective: str
    score_configured: float | None
    score_candidate: float | None
    measured: dict[str, dict[str, Any]] = field(default_factory=dict)
    reason: str = ""

    def report(self) -> dict[str, Any]:
        """The TUNE.json entry."""
        return {
            "configured_s": self.configured_s,
            "chosen_s": self.chosen_s,
            "candidate_s": self.candidate_s,
            "objective": self.objective,
            "score_configured": self.score_configured,
            "score_candidate": self.score_candidate,
            "measured": self.measured,
            "reason": self.reason,
        }


def _training(arrays: StepArrays, split: float | None) -> StepArrays:
    return arrays if split is None else arrays.head(split)


def _score(
    bags: Sequence[Path],
    config: Configuration,
    split: float | None,
    objective: str,
    stiffness_weight: float,
) -> float:
    parts = [make_part(bag.name, _training(load_arrays(bag, config), split)) for bag in bags]
    settings = replace(config.filter, backend="numba")
    return evaluate(parts, settings, objective, stiffness_weight)[0]


def choose_force_delay(
    bags: Sequence[Path],
    config: Configuration,
    split: float | None,
    jobs: int,
    objective: str = "innovation",
    stiffness_weight: float = 0.0,
) -> tuple[Configuration, DelayChoice]:
    """The configuration to tune from, with its ``wheel_force_delay`` settled (module docstring).

    Raises:
        BagError: a bag cannot be decoded (as ``load_arrays``).
    """
    configured = float(config.values[PARAMETER])
    measured = {}
    delays = []
    for bag in bags:
        lag = force_lag_of(_training(load_arrays(bag, config), split), config)
        measured[bag.name] = lag.report()
        if lag.determined:
            delays.append(lag.delay_s)
    if not delays:
        reason = "no training bag determines the forces' lag (not excited, or not a delay)"
        return config, DelayChoice(
            configured, configured, None, objective, None, None, measured, reason
        )
    candidate = round(max(0.0, float(np.median(delays))), 4)
    if abs(candidate - configured) < SUGGEST_ABOVE_S:
        reason = f"measured {1e3 * candidate:.1f} ms: the configured delay fits"
        return config, DelayChoice(
            configured, configured, candidate, objective, None, None, measured, reason
        )
    trial = build_configuration({**config.values, PARAMETER: candidate})
    warm_cache(bags, trial, jobs)
    before = _score(bags, config, split, objective, stiffness_weight)
    after = _score(bags, trial, split, objective, stiffness_weight)
    keep = math.isfinite(after) and after < before
    verdict = "lowers" if keep else "does not lower"
    reason = (
        f"measured {1e3 * candidate:.1f} ms, which {verdict} the {objective} objective of "
        f"the base configuration ({before:.5g} -> {after:.5g})"
    )
    chosen = trial if keep else config
    choice = DelayChoice(
        configured,
        candidate if keep else configured,
        candidate,
        objective,
        before,
        after,
        measured,
        reason,
    )
    return chosen, choice
