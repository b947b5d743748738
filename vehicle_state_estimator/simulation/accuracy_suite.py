"""The accuracy test plan: cars, manoeuvres, plant variants and noise presets.

One definition used by the accuracy tests, ``scripts/accuracy_table.py`` and the
choice of defaults, so that the runs scored are exactly the runs documented.

Cars: the three commonroad parameter sets. Defaults are chosen on ``TUNING_CAR``
(Ford Escort) at ``TUNING_SEED``; the tests score ``TEST_CARS`` (BMW 320i, VW
Vanagon) at ``TEST_SEED`` (other seeds, so other noise draws), plus ``bags/``.

Manoeuvres (``SCENARIOS``; ``kind`` decides the targets, ``steady_from`` is where the
steady phase starts, s):

- ``sine``: 80 km/h, 2 deg road wheel, 0.5 Hz, 3 periods (transient);
- ``dlc``: ISO 3888-1 double lane change at 80 km/h (transient);
- ``step``: step steer 1 deg at 100 km/h at t = 1 s, held 8.85 s (steady from 3 s);
- ``brake_turn``: 70 km/h on R = 100 m, steer held and -3 m/s^2 from 7 s to 40 km/h
  (steady from 4 s: on the circle, then braking with a fixed wheel);
- ``circle``: R = 100 m at 80 km/h, yaw-rate ramp over 3 s, 10.5 s on the circle
  (steady from 4 s);
- ``low_mu_dlc``: double lane change at 55 km/h on mu = 0.4 (transient);
- ``limit``: mu = 0.5, R = 40 m, speed swept 40 -> 55 km/h at 0.5 m/s^2 from 4 s: peak
  lateral acceleration >= 0.9 mu g (limit);
- ``step_degressive``, ``dlc_degressive``: ``step`` and ``dlc`` on a plant whose tyre
  stiffness is load-degressive (``load_degression`` 0.3: per newton of load it falls
  30 % per nominal wheel load added), so the plant does not share a load-proportional
  estimator's assumption.

Outside the plan, ``HIGH_FRICTION``: a car above the prior friction of the generic
configurations (mu 1.0), as on racing tyres: the road's mu 1.4 (peak Fy/Fz 1.47) and the
sprung-mass CoG lowered to ``HIGH_FRICTION_COG_HEIGHT`` so that the commonroad cars corner
at 1.2 g without lifting a wheel (the real log of the accuracy issue reaches 1.25 g):

- ``sweep``: R = 40 m, speed swept 50 -> 78 km/h at 1 m/s^2 from 4 s, 1.2 g (limit,
  steady from 4 s);
- ``brake_turn``: 85 km/h on R = 60 m (1.0 g), steer held and -4 m/s^2 from 7 s to 45
  km/h (steady from 4 s);
- ``sine``: 100 km/h, 2.5 deg road wheel, 0.5 Hz, 4 periods, 1.0 g (transient).

Laps, ``LAPS`` (``track.COURSE``: 1.4 km of straights and corners of radius 35-120 m in
both directions, braking before each corner and accelerating out; a minute or more of
driving, like a log, where every other run lasts 7-16 s):

- ``road_lap``: mu 1.0, the car's own CoG, corners planned at 0.5 g (0.55 g reached),
  top speed 120 km/h, 80 s;
- ``race_lap``: a ``HIGH_FRICTION`` car (mu 1.4) with the CoG at 0.3 m, corners
  planned at 0.75 x 1.4 g (1.25 g reached), top speed 140 km/h, 60 s: a stand-in for
  the accuracy issue's race-car log.

Noise presets: ``sensors.NOISE_PRESETS`` (``spec``, ``force10x_bias``, ``derived``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from vehicle_state_estimator.simulation.runner import SimulationConfig

CARS: tuple[str, ...] = ("ford_escort", "bmw_320i", "vw_vanagon")
TUNING_CAR = "ford_escort"
"""The car the defaults were chosen on (never scored by the tests)."""
TEST_CARS: tuple[str, ...] = ("bmw_320i", "vw_vanagon")
TUNING_SEED = 11
TEST_SEED = 907


@dataclass(frozen=True)
class Scenario:
    """One manoeuvre of the plan.

    Attributes:
        name: key of ``SCENARIOS``.
        kind: ``"transient"``, ``"steady"`` or ``"limit"`` (which targets apply).
        config: the run (vehicle and seed are set by ``scenario_config``).
        steady_from: start of the steady phase, s (None for transients).
    """

    name: str
    kind: str
    config: SimulationConfig
    steady_from: float | None = None


_BASE = SimulationConfig(rate_hz=1000.0, truth_rate_hz=100.0)

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("sine", "transient", replace(_BASE, maneuver="sine", speed_kmh=80.0,
                 amplitude_deg=2.0, frequency_hz=0.5, cycles=3.0, duration=8.0)),
        Scenario("dlc", "transient", replace(_BASE, maneuver="dlc", speed_kmh=80.0,
                 preview_time=0.49, duration=7.0)),
        Scenario("step", "steady", replace(_BASE, maneuver="step", speed_kmh=100.0,
                 amplitude_deg=1.0, duration=10.0), 3.0),
        Scenario("brake_turn", "steady", replace(_BASE, maneuver="brake_turn", speed_kmh=70.0,
                 radius=100.0, duration=12.0, ramp_start=7.0, ramp_rate=-3.0,
                 ramp_final_kmh=40.0), 4.0),
        Scenario("circle", "steady", replace(_BASE, maneuver="circle", speed_kmh=80.0,
                 radius=100.0, duration=14.0), 4.0),
        Scenario("low_mu_dlc", "transient", replace(_BASE, maneuver="dlc", speed_kmh=55.0,
                 mu=0.4, preview_time=0.49, duration=9.0)),
        Scenario("limit", "limit", replace(_BASE, maneuver="circle", speed_kmh=40.0, radius=40.0,
                 mu=0.5, duration=14.0, ramp_start=4.0, ramp_rate=0.5, ramp_final_kmh=55.0),
                 4.0),
        Scenario("step_degressive", "steady", replace(_BASE, maneuver="step", speed_kmh=100.0,
                 amplitude_deg=1.0, duration=10.0, load_degression=0.3), 3.0),
        Scenario("dlc_degressive", "transient", replace(_BASE, maneuver="dlc", speed_kmh=80.0,
                 preview_time=0.49, duration=7.0, load_degression=0.3)),
    )
}  # fmt: skip


HIGH_FRICTION_COG_HEIGHT = 0.35
"""Sprung-mass CoG height of the ``HIGH_FRICTION`` runs, m (the cars' own: 0.5-0.6 m)."""
_HIGH = replace(_BASE, mu=1.4, cog_height=HIGH_FRICTION_COG_HEIGHT)
HIGH_FRICTION: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("sweep", "limit", replace(_HIGH, maneuver="circle", speed_kmh=50.0,
                 radius=40.0, duration=16.0, ramp_start=4.0, ramp_rate=1.0,
                 ramp_final_kmh=78.0), 4.0),
        Scenario("brake_turn", "steady", replace(_HIGH, maneuver="brake_turn", speed_kmh=85.0,
                 radius=60.0, duration=12.0, ramp_start=7.0, ramp_rate=-4.0,
                 ramp_final_kmh=45.0), 4.0),
        Scenario("sine", "transient", replace(_HIGH, maneuver="sine", speed_kmh=100.0,
                 amplitude_deg=2.5, frequency_hz=0.5, cycles=4.0, duration=10.0)),
    )
}  # fmt: skip
"""Runs of a car above the prior friction (module docstring), 1 kHz unless replaced."""


def scenario_config(name: str, car: str, seed: int) -> SimulationConfig:
    """Return the run of scenario ``name`` for ``car`` with noise seed ``seed``.

    Raises:
        KeyError: unknown scenario.
    """
    return replace(SCENARIOS[name].config, vehicle=car, seed=seed)


RACE_LAP_COG_HEIGHT = 0.3
"""Sprung-mass CoG height of ``race_lap``, m (at 0.35 m the Ford lifts a wheel in it)."""
LAPS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("road_lap", "transient", replace(_BASE, maneuver="lap", speed_kmh=120.0,
                 lap_grip=0.5, duration=80.0)),
        Scenario("race_lap", "transient", replace(_HIGH, maneuver="lap", speed_kmh=140.0,
                 lap_grip=0.75, duration=60.0, cog_height=RACE_LAP_COG_HEIGHT)),
    )
}  # fmt: skip


LOW_SPEED_CIRCLES: dict[str, tuple[float, float]] = {
    "r15_20kmh": (15.0, 20.0),
    "r20_30kmh": (20.0, 30.0),
    "r40_40kmh": (40.0, 40.0),
}
"""Tight circles at low speed: run name -> (radius m, speed km/h)."""


def low_speed_circle(name: str, car: str) -> Scenario:
    """The tight circle ``name`` of ``LOW_SPEED_CIRCLES`` on ``car``.

    15 s at 1 kHz, steady from 5 s; the tuning seed on the tuning car, the test seed on
    the others.

    Raises:
        KeyError: unknown run.
    """
    radius, speed = LOW_SPEED_CIRCLES[name]
    seed = TUNING_SEED if car == TUNING_CAR else TEST_SEED
    config = SimulationConfig(
        maneuver="circle", speed_kmh=speed, radius=radius, vehicle=car, seed=seed, duration=15.0
    )
    return Scenario(name, "steady", config, steady_from=5.0)
