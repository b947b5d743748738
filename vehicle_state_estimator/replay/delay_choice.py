"""Settling ``wheel_force_delay`` from the logs: the measured lag, trusted or scored.

Shared by ``vse-tune`` (``tune.force_delay``) and ``vse-replay`` (``--force-delay
measure``). Every bag's forces are timed against its yaw rate (``force_lag``; no
truth) and the candidate is the median of the determined delays. Then:

* at least ``TRUST_ABOVE_S`` (10 ms) from the configured delay: it is taken as the
  forces' delay. On every simulated derived-force lane change and sine the measured
  lag was 21-23 ms and the delay improved the sideslip; bearing forces lag the yaw
  balance by at most 9.5 ms there (the body's roll coupling). The innovation
  likelihood agreed on 13 of 16 of those derived-force runs, so it is not asked;
* between ``min_change_s`` and 10 ms: kept only when ``score`` (lower is better) is
  lower with it (``vse-tune``: its objective); without a score (``vse-replay``) not used;
* closer: the configured delay fits.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.log_checks.force_lag import NOTE_ABOVE_S, ForceLag
from vehicle_state_estimator.parameters import Configuration, build_configuration

PARAMETER = "wheel_force_delay"
TRUST_ABOVE_S = NOTE_ABOVE_S
"""A measured delay this far from the configured one is taken without a score, s."""


@dataclass(frozen=True)
class DelayChoice:
    """What ``choose_force_delay`` measured and decided (the reports' ``wheel_force_delay``).

    Attributes:
        configured_s: the configuration's delay, s.
        chosen_s: the delay used, s.
        candidate_s: the measured delay tried, s (None: none worth trying).
        objective: what scored the two.
        score_configured: its value with the configured delay (None: not run).
        score_candidate: the same with the candidate (None: not run).
        measured: per bag, ``ForceLag.report()``.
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

    @property
    def changed(self) -> bool:
        """The delay used is not the configured one."""
        return self.chosen_s != self.configured_s

    def report(self) -> dict[str, Any]:
        """The report entry."""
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


def choose_force_delay(
    bags: Sequence[Path],
    config: Configuration,
    lag_of: Callable[[Path, Configuration], ForceLag],
    score: Callable[[Configuration], float] | None,
    objective: str,
    min_change_s: float,
) -> tuple[Configuration, DelayChoice]:
    """``config`` with its ``wheel_force_delay`` settled (module docstring).

    Args:
        bags: the logs.
        config: the configuration as given.
        lag_of: the forces' lag of a bag decoded with a configuration.
        score: a configuration's score on the logs (lower is better), or None.
        objective: the name of ``score`` (for the report).
        min_change_s: the smallest change of the delay worth considering, s.
    """
    configured = float(config.values[PARAMETER])
    measured = {}
    delays = []
    for bag in bags:
        lag = lag_of(bag, config)
        measured[bag.name] = lag.report()
        if lag.determined:
            delays.append(lag.delay_s)

    def decided(
        chosen: Configuration,
        candidate: float | None,
        reason: str,
        scores: tuple[float | None, float | None] = (None, None),
    ) -> tuple[Configuration, DelayChoice]:
        used = float(chosen.values[PARAMETER])
        choice = DelayChoice(configured, used, candidate, objective, *scores, measured, reason)
        return chosen, choice

    if not delays:
        reason = "no bag determines the forces' lag (not excited, or not a delay)"
        return decided(config, None, reason)
    candidate = round(max(0.0, float(np.median(delays))), 4)
    change = abs(candidate - configured)
    measured_text = f"measured {1e3 * candidate:.1f} ms"
    if change < min_change_s:
        return decided(config, candidate, f"{measured_text}: the configured delay fits")
    trust_text = f"{1e3 * TRUST_ABOVE_S:.0f} ms"
    if change < TRUST_ABOVE_S and score is None:
        reason = f"{measured_text}: under {trust_text}, not used without a score"
        return decided(config, candidate, reason)
    trial = build_configuration({**config.values, PARAMETER: candidate})
    if change >= TRUST_ABOVE_S:
        reason = f"{measured_text}, {trust_text} or more from the configured delay"
        return decided(trial, candidate, f"{reason}: taken as the forces' delay")
    before, after = score(config), score(trial)
    keep = math.isfinite(after) and after < before
    verdict = "lowers" if keep else "does not lower"
    reason = (
        f"{measured_text}, which {verdict} the {objective} objective ({before:.5g} -> {after:.5g})"
    )
    return decided(trial if keep else config, candidate, reason, (before, after))


def replay_force_delay(
    bag: Path, config: Configuration, lag: ForceLag
) -> tuple[Configuration, DelayChoice]:
    """``vse-replay --force-delay measure``: the delay ``lag`` measured on ``bag``.

    Used when it is ``TRUST_ABOVE_S`` or more from the configured one (no score).
    """
    return choose_force_delay([bag], config, lambda _bag, _cfg: lag, None, "none", TRUST_ABOVE_S)
