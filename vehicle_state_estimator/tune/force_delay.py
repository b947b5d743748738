"""``vse-tune``'s choice of ``wheel_force_delay``: measured on the logs before the search.

A decoding parameter cannot be searched trial by trial (the steps are assembled with
it), so it is settled first, without ground truth (``replay.delay_choice``): the
median lag measured on the training bags (their first ``--split`` fraction only) is
taken when it is 10 ms or more from the configured delay; when it is 5-10 ms away it
is kept only if it lowers the study's objective of the base configuration on the
training parts (``innovation``: the innovation negative log-likelihood per update;
``truth``: the sideslip error). The bearing forces of the sample bags, whose 4-9 ms
lag is the body's roll coupling, do not pass with ``innovation`` (the NLL rises).

TUNE.json's ``base`` is the base configuration as given (its delay); the trials and
TUNED.yaml run with the chosen one, and so does the base trial (the report's
``base_with_force_delay``). ``--force-delay keep`` or an explicit ``--set
wheel_force_delay=...`` skips this.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from vehicle_state_estimator.log_checks.force_lag import SUGGEST_ABOVE_S, ForceLag
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.replay.arrays import StepArrays, force_lag_of
from vehicle_state_estimator.replay.arrays_cache import load_arrays, warm_cache
from vehicle_state_estimator.replay.delay_choice import PARAMETER, DelayChoice
from vehicle_state_estimator.replay.delay_choice import choose_force_delay as choose
from vehicle_state_estimator.tune.objective import evaluate, make_part

__all__ = ["PARAMETER", "DelayChoice", "choose_force_delay"]


def _training(arrays: StepArrays, split: float | None) -> StepArrays:
    return arrays if split is None else arrays.head(split)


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

    def lag_of(bag: Path, cfg: Configuration) -> ForceLag:
        return force_lag_of(_training(load_arrays(bag, cfg), split), cfg)

    def score(cfg: Configuration) -> float:
        warm_cache(bags, cfg, jobs)
        parts = [make_part(bag.name, _training(load_arrays(bag, cfg), split)) for bag in bags]
        return evaluate(parts, replace(cfg.filter, backend="numba"), objective, stiffness_weight)[0]

    return choose(bags, config, lag_of, score, objective, SUGGEST_ABOVE_S)
