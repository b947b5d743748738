"""Fault suite: every fault kind against both models through EstimationPipeline (the node's path).

Each fault is injected into ``bags/dlc_80kmh.mcap`` at 3.0 s (see ``fault_cases.FAULTS``)
and the run compared with the fault-free one at the same stamps. Asserted for every
fault and model: no exception, nothing non-finite or absurd published (|beta| < 0.5
rad, |Vx|, |Vy| within limits.max_speed, finite variances); the fault shows at once
(a step within ``detect_steps`` of the fault start is not VALID, or the faulty
messages are counted as refused); from 1 s after the fault ends, the sideslip is
within 0.05 deg of the fault-free run.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from fault_cases import (
    BAG,
    FAULTS,
    FL,
    STEERING,
    Fault,
    bag_items,
    compare,
    configuration,
    edit,
    stamp_ns,
)
from fault_cases import run as run_pipeline

from vehicle_state_estimator.pipeline import EstimationPipeline

pytestmark = pytest.mark.skipif(not BAG.exists(), reason="sample bag not present")

RECOVERY_DEG = 0.05

_CACHE: dict[str, tuple] = {}


def _baseline(model: str) -> tuple:
    if model not in _CACHE:
        config = configuration(model)
        items = bag_items(config)
        _CACHE[model] = (config, items, stamp_ns(items[0][1]), run_pipeline(config, items))
    return _CACHE[model]


def _check(fault: Fault, model: str) -> None:
    config, items, t0, clean = _baseline(model)
    faulty = run_pipeline(
        config, fault.inject(items, t0, fault.start, fault.start + fault.duration)
    )
    outcome = compare(fault, model, clean, faulty, t0, config.limits.max_speed)
    assert not outcome.absurd, outcome
    assert faulty.divergences == 0, outcome
    if fault.detect == "status":
        assert outcome.detected_after_steps is not None, outcome
        assert outcome.detected_after_steps <= fault.detect_steps, outcome
    elif fault.detect == "refused":
        assert outcome.rejected > 0, outcome
    else:  # "gap": nothing is published while the trigger is silent
        start = t0 + round(fault.start * 1e9)
        end = t0 + round((fault.start + fault.duration) * 1e9)
        assert not ((faulty.stamps >= start + 2_000_000) & (faulty.stamps < end)).any(), outcome
    assert outcome.published > 0.8 * len(clean.stamps), outcome
    assert outcome.error_1s_after_deg <= RECOVERY_DEG, outcome


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("fault", FAULTS, ids=[f.name for f in FAULTS])
def test_fault(fault: Fault, model: str) -> None:
    _check(fault, model)


def test_at_least_sixteen_fault_kinds() -> None:
    assert len({f.name for f in FAULTS}) >= 16


GATED_FAULTS = (
    # refused by the filter's innovation gate (FilterHealth.gated_rows)
    (Fault("wheel_fy_29kN_within_limits", edit(FL, fy=2.9e4)), None),
    # refused by the steering plausibility check (no road wheel turns 0.5 rad in 1 ms)
    (Fault("steering_step_0.5rad", edit(STEERING, offset=0.5), duration=0.2), "steer_implausible"),
)


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("fault, reason", GATED_FAULTS, ids=[f.name for f, _ in GATED_FAULTS])
def test_fault_inside_the_limits(fault: Fault, reason: str | None, model: str) -> None:
    """Values inside the input limits: the innovation gate or the steering check refuses them."""
    config, items, t0, _ = _baseline(model)
    faulty = fault.inject(items, t0, fault.start, fault.start + fault.duration)
    pipeline = EstimationPipeline(config)
    pipeline.ingest_many(faulty)
    if reason is None:
        assert pipeline.statistics.gated, "the innovation gate refused no row"
    else:
        assert pipeline.statistics.inputs["steering"].rejected[reason] > 0
    _check(fault, model)


def test_clean_run_is_valid_at_every_step() -> None:
    for model in ("four_wheel", "bicycle"):
        _, _, _, clean = _baseline(model)
        assert {level for _, level in clean.levels} == {"valid"}
        assert clean.rejected == 0 and len(clean.stamps) == 7000
        assert math.isfinite(float(clean.sideslip.sum()))


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_a_long_speed_hold_resumes_from_the_measurements(model: str) -> None:
    """Speed at 0 then reversing for 1 s of a lane change: the filter holds through it.

    The state it held is 1 s old when the speed returns. With ``resume_after_hold``
    (0.5 s) the first step re-initialises velocity, yaw rate and forces from the
    measurements and keeps the stiffness and mu: from 0.25 s after the fault the
    sideslip is within 0.05 deg of the fault-free run. Going on from the held state
    (0 = never) refuses the measurements as outliers while mu absorbs the difference:
    0.82 deg off over the same time with the four-wheel filter, 0.07 with the bicycle
    (measured with this bag; 0.37 before the bicycle's yaw-rate random walk followed
    the gyro's rate, a third of the published value for this 1 kHz gyro).
    """
    config, items, t0, clean = _baseline(model)
    (fault,) = [f for f in FAULTS if f.name == "speed_zero_then_reverse"]
    faulty_items = fault.inject(items, t0, fault.start, fault.start + fault.duration)
    never = replace(config, filter=replace(config.filter, resume_after_hold=0.0))
    errors = {}
    for label, cfg in (("resumed", config), ("never", never)):
        reference = clean if cfg is config else run_pipeline(never, items)
        faulty = run_pipeline(cfg, faulty_items)
        index = {s: i for i, s in enumerate(reference.stamps)}
        window = (faulty.stamps >= t0 + 4_250_000_000) & (faulty.stamps < t0 + 5_000_000_000)
        diff = [
            abs(faulty.sideslip[i] - reference.sideslip[index[s]])
            for i, s in enumerate(faulty.stamps)
            if window[i] and s in index
        ]
        assert len(diff) > 600
        errors[label] = math.degrees(max(diff))
    assert errors["resumed"] <= 0.05, errors
    assert errors["never"] > 3.0 * errors["resumed"], errors  # measured 26x / 4.2x
    if model == "four_wheel":
        assert errors["never"] > 0.2, errors
