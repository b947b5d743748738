"""The chi-square innovation gate of the UKF update and the steering plausibility check.

Reference for the gate: the same filter with the refused row marked missing (NaN), a
path tested on its own against filterpy (test_estimator); so a gated row must give
exactly the estimate of that row dropped.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from msg_adapters.samples import SteeringSample
from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.settings import default_settings
from vehicle_state_estimator.signals import VehicleSignals
from vehicle_state_estimator.step_assembler import (
    STEERING,
    StampRejected,
    StepAssembler,
    StreamSettings,
    TimingSettings,
)

MS = 1_000_000
T0 = 1_700_000_000_000_000_000


def _sig(k: int, fy0: float = 600.0) -> VehicleSignals:
    return VehicleSignals(
        stamp=k * 1e-3,
        dt=1e-3,
        speed=20.0,
        yaw_rate=0.05,
        steer=np.array([0.02, 0.02, 0.0, 0.0]),
        fx=np.zeros(4),
        fy=np.array([fy0, 550.0, 500.0, 450.0]),
    )


def _estimators(model: str, gate: float, max_time: float = 0.1) -> tuple[Estimator, Estimator]:
    s = dataclasses.replace(
        default_settings(model), innovation_gate=gate, innovation_gate_max_time=max_time
    )
    return Estimator(s), Estimator(dataclasses.replace(s, innovation_gate=0.0))


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_an_outlier_row_is_refused_exactly_as_if_it_were_missing(model: str) -> None:
    gated, reference = _estimators(model, gate=5.0)
    for k in range(50):
        a, b = gated.step(_sig(k)), reference.step(_sig(k))
        assert a.health.gated_rows == ()
        np.testing.assert_array_equal(a.state, b.state)  # gate open: the same filter
    wild = gated.step(_sig(50, fy0=2.9e4))
    dropped = reference.step(_sig(50, fy0=float("nan")))
    assert wild.health.gated_rows == (gated.measurement_names[-4 if model == "four_wheel" else -2],)
    assert wild.health.measurements_used == dropped.health.measurements_used
    np.testing.assert_allclose(wild.state, dropped.state, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(wild.covariance, dropped.covariance, rtol=1e-12, atol=1e-300)
    assert wild.health.nis_dof == dropped.health.nis_dof


def test_a_row_refused_longer_than_max_time_is_taken_again() -> None:
    """A lasting change of a measurement (a wheel's force 2 kN off) is not refused for good."""
    gated, _ = _estimators("four_wheel", gate=5.0, max_time=0.05)
    for k in range(50):
        gated.step(_sig(k))
    steps = [gated.step(_sig(k, fy0=2600.0)) for k in range(50, 300)]
    refused = [bool(e.health.gated_rows) for e in steps]
    assert all(refused[:49])  # refused for max_time (50 steps of 1 ms) ...
    assert refused.index(False) == 50  # ... then taken again
    assert not any(refused[100:])  # and the filter follows the new level
    assert abs(steps[-1].state[3] - 2600.0) < 100.0


def test_gate_needs_the_numba_backend() -> None:
    """One message names every numba-only setting in use and how to run without them
    (before: one at a time, so the shipped configurations took two tries)."""
    with pytest.raises(ValueError, match="innovation_gate = 5 turn on") as error:
        dataclasses.replace(default_settings("four_wheel"), innovation_gate=5.0, backend="numpy")
    assert "with innovation_gate = 0 the 'numpy' backend runs" in str(error.value)
    both = dataclasses.replace(
        default_settings("four_wheel"), innovation_gate=5.0, adaptive_noise_time_constant=1.0
    )
    with pytest.raises(ValueError) as error:
        dataclasses.replace(both, backend="filterpy")
    assert "adaptive_noise_time_constant = 1, innovation_gate = 5 turn on" in str(error.value)
    assert "adaptive_noise_time_constant = 0 and innovation_gate = 0" in str(error.value)


def _steering(assembler: StepAssembler, k: int, angle: float) -> None:
    assembler.add(STEERING, SteeringSample(T0 + k * MS, (angle, angle, 0.0, 0.0)))


def test_a_steering_jump_no_wheel_can_make_is_refused_then_resynchronised() -> None:
    timing = TimingSettings()  # max_step_dt 0.5 s: the re-synchronisation time
    streams = StreamSettings(max_steer_rate=2.0, steer_step_tolerance=0.02)
    assembler = StepAssembler(timing, (STEERING,), streams)
    for k in range(100):  # 1.9 rad/s, near the simulator's servo limit: plausible
        _steering(assembler, k, 0.0019 * k)
    level = 0.0019 * 99
    with pytest.raises(StampRejected, match="steer_implausible"):
        _steering(assembler, 100, level + 0.5)
    refused = 0
    for k in range(101, 101 + 600):
        try:
            _steering(assembler, k, level + 0.5)
        except StampRejected:
            refused += 1
    # refused while 2 rad/s could not have made 0.5 rad (0.24 s), then accepted
    assert 230 <= refused <= 250
    _steering(assembler, 701, level + 0.5)  # the new level stands


def test_steering_plausibility_off_by_default_and_validated() -> None:
    assembler = StepAssembler(TimingSettings(), (STEERING,), StreamSettings())
    _steering(assembler, 0, 0.0)
    _steering(assembler, 1, 0.5)  # no check unless max_steer_rate > 0
    with pytest.raises(ValueError, match="max_steer_rate"):
        StreamSettings(max_steer_rate=float("nan"))
