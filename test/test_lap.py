"""The ``lap`` manoeuvre (``simulation.track``) and the filters over a lap.

- the centreline is the course integrated: points ``SPACING`` apart, heading and
  curvature continuous, and the total turn equals the course's (arcs plus clothoids,
  computed here from the segment list);
- the speed profile keeps to its lateral, braking and acceleration limits and
  reaches them;
- the road lap on a test car: the plant follows the course within 1.5 m at the
  planned 0.5 g, and both generic configurations (the car's vehicle block, forces
  derived from the IMU at 100 Hz, the kind of log a team without bearings has,
  replayed with their filter delay) stay within a guard set after seeing the
  figures (docs/accuracy.md, "Laps": BMW 0.064 / 0.099 deg, VW 0.096 / 0.078 deg).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from accuracy_support import config_bag, simulated
from test_accuracy_targets import GENERIC

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import LAPS, TEST_SEED
from vehicle_state_estimator.simulation.runner import SimulationConfig, build_maneuver
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS
from vehicle_state_estimator.simulation.track import (
    COURSE,
    SPACING,
    TRANSITION,
    centreline,
    speed_profile,
)
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

MODELS = ("four_wheel", "bicycle")


def test_centreline_is_the_course_integrated():
    path = centreline(run_out=100.0)
    chords = np.hypot(np.diff(path.x), np.diff(path.y))
    np.testing.assert_allclose(chords, SPACING, rtol=1e-12)
    kappa_max = max(abs(s.curvature) for s in COURSE)
    assert np.max(np.abs(np.diff(path.heading))) <= kappa_max * SPACING + 1e-12
    steps = [abs(b.curvature - a.curvature) for a, b in zip(COURSE, COURSE[1:], strict=False)]
    assert np.max(np.abs(np.diff(path.curvature))) <= max(steps) / TRANSITION * SPACING + 1e-12
    # total turn: each arc k L, each clothoid the mean of its end curvatures times T
    turn = sum(s.curvature * s.length for s in COURSE)
    ends = [s.curvature for s in COURSE] + [0.0]
    turn += sum(0.5 * (a + b) * TRANSITION for a, b in zip(ends, ends[1:], strict=False))
    length = sum(s.length for s in COURSE) + TRANSITION * len(COURSE)
    i = int(round(length / SPACING))
    assert path.heading[i] == pytest.approx(turn, abs=1e-9)
    assert path.curvature[i:].max() == 0.0 and path.curvature[i:].min() == 0.0


def test_speed_profile_keeps_to_and_reaches_its_limits():
    path = centreline(run_out=100.0)
    lateral, braking, accel, top = 5.0, 3.0, 2.5, 33.0
    v = speed_profile(path.curvature, SPACING, top, lateral, braking, accel)
    assert v.max() <= top
    ay = v**2 * np.abs(path.curvature)
    assert ay.max() <= lateral * (1 + 1e-12) and ay.max() > 0.999 * lateral
    dv2 = np.diff(v**2) / (2.0 * SPACING)  # v dv/ds = the acceleration along the path
    assert dv2.min() >= -braking * (1 + 1e-12) and dv2.min() < -0.999 * braking
    assert dv2.max() <= accel * (1 + 1e-12) and dv2.max() > 0.999 * accel


def test_lap_grip_is_range_checked():
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="lap_grip"):
            SimulationConfig(maneuver="lap", lap_grip=bad).validate()


def test_laps_drive_the_course_again_and_are_range_checked():
    config = replace(LAPS["race_lap"].config, laps=3)
    path = build_maneuver(config, 2.5).path
    one = centreline()
    period = int(round((sum(s.length for s in COURSE) + TRANSITION * len(COURSE)) / SPACING))
    # each lap's curvature is the first one's, one lap's length later; the first lap is
    # the one-lap course itself
    np.testing.assert_array_equal(path.curvature[:period], one.curvature[:period])
    for lap in (1, 2):
        np.testing.assert_allclose(
            path.curvature[lap * period : (lap + 1) * period], one.curvature[:period], atol=1e-15
        )
    assert path.curvature[3 * period :].max() == 0.0  # then the run-out straight
    for bad in (0, 51, 1.5, True):
        with pytest.raises(ValueError, match="laps"):
            replace(config, laps=bad).validate()


def road_lap(car: str) -> SimulationConfig:
    return replace(LAPS["road_lap"].config, vehicle=car, seed=TEST_SEED, rate_hz=100.0)


@pytest.mark.parametrize("car", ["bmw_320i"])
def test_the_road_lap_follows_the_course(car):
    result = simulated(road_lap(car))
    assert np.nanmax(np.abs(result.path_error)) < 1.5
    peak = np.max(np.abs(result.ay)) / 9.81
    assert 0.5 <= peak <= 0.6, peak  # planned 0.5 g, the driver's tracking adds a little
    kmh = result.vx * 3.6
    assert kmh.max() > 110.0 and kmh.min() < 55.0  # braking into the corners
    assert result.ax.min() < -2.0 and result.ax.max() > 1.5
    assert math.hypot(result.x[-1] - result.x[0], result.y[-1] - result.y[0]) > 300.0


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("car", ["bmw_320i", "vw_vanagon"])
def test_the_road_lap_with_derived_forces(car, model):
    values = {
        **load_yaml(GENERIC[model]),
        **estimator_parameters(car).parameter_values(),
        "wheel_force_delay": NOISE_PRESETS["derived"].force_delay,
    }
    bag = config_bag(road_lap(car), "derived", f"road_lap_{car}")
    result = replay_bag(bag, build_configuration(values))
    assert not result.report()["diverged"]
    s = score(result, LAPS["road_lap"])
    assert s.rms_deg <= 0.15 and s.ratio <= 0.35, s  # guard (docstring)
    assert 0.2 < s.stiffness_ratio_min and s.stiffness_ratio_max < 3.0, s  # no clamp
