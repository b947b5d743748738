"""Run one manoeuvre on the multibody plant and collect the truth at every sample.

Timeline: ``settle_time`` s of straight driving at the target speed (``init_mb``
is not an equilibrium; this part is simulated but not returned), then
``duration`` s of manoeuvre sampled at ``rate_hz``. Sample k is at
``t_k = k / rate_hz`` (k = 0 .. N-1, ``N = round(duration*rate_hz)``). The inputs
are computed from the state at t_k and held until t_{k+1}; the plant is stepped
with RK4 at ``h = 1/(rate_hz*substeps)`` with ``substeps`` so that h <= 1 ms.

Every sample is checked (``MultibodyPlant.check``): wheel lift, spin or a
non-finite state raise ``SimulationDivergedError`` and nothing is returned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vehicle_state_estimator.settings import check_choice
from vehicle_state_estimator.simulation.maneuvers import (
    DoubleLaneChange,
    DriverView,
    Maneuver,
    SineSteer,
    SpeedController,
    SteadyCircle,
    SteerHold,
    SteeringServo,
    StepSteer,
)
from vehicle_state_estimator.simulation.plant import GRAVITY, MultibodyPlant, sae_steer_rate
from vehicle_state_estimator.simulation.track import COURSE, LapDriver, centreline
from vehicle_state_estimator.simulation.tyres import smoothed_tyre_model
from vehicle_state_estimator.simulation.vehicles import plant_parameters

MANEUVERS: tuple[str, ...] = ("sine", "dlc", "circle", "step", "brake_turn", "lap")
LAP_ACCELERATION_MAX = 10.0
"""The speed controller's limit on a ``lap``, m/s^2 (it brakes harder than 5 m/s^2)."""
MAX_STEP = 1.0e-3
"""Largest RK4 step, s."""


@dataclass(frozen=True)
class SimulationConfig:
    """Everything that defines a run (and, with the seed, its bag).

    Attributes:
        maneuver: one of ``MANEUVERS``.
        speed_kmh: target speed, km/h.
        mu: tyre friction scale.
        vehicle: a key of ``vehicles.VEHICLE_LOADERS``.
        duration: recorded duration, s.
        rate_hz: sensor sample rate, Hz.
        seed: noise seed.
        truth_rate_hz: ground-truth topic rate, Hz (must divide ``rate_hz``).
        settle_time: unrecorded straight driving before the manoeuvre, s.
        amplitude_deg: sine / step road-wheel steer amplitude, deg.
        frequency_hz: sine frequency, Hz.
        cycles: sine periods.
        radius: circle radius, m.
        preview_time: DLC driver preview, s.
        dlc_offset: DLC side-lane offset, m.
        steer_rate_max: steering servo and plant steer-rate limit, rad/s.
        epoch_ns: bag time of sample 0, ns since the Unix epoch.
        ramp_start: start of the speed ramp, s (``brake_turn``: also where the steer
            is frozen).
        ramp_rate: speed ramp, m/s^2 (negative = braking; 0 = constant speed).
        ramp_final_kmh: speed where the ramp ends, km/h.
        load_degression: plant tyre load degression d (0 = stiffness proportional to
            Fz; see ``tyres``).
        camber_thrust: False zeroes the plant tyres' camber terms (a diagnostic
            variant, ``vehicles.plant_parameters``).
        cog_height: sprung-mass CoG height h_s, m (0 = the parameter set's; a low
            one with ``mu`` > 1 stands in for a car on racing tyres).
        lap_grip: ``lap``: the lateral acceleration the driver plans in the corners,
            as a share of mu g (``track.LapDriver``).
        laps: ``lap``: how many times the course is driven, one after the other (its
            end joined to its start by the course's own transition: a log of several
            minutes needs ``duration`` to match).
        force_rate_hz: rate of the wheel-force topics in the bag, Hz (0 = ``rate_hz``;
            must divide it): load-sensing bearings that log at 100 Hz beside a 1 kHz
            IMU. Only the bag is thinned; the run is the same.

    ``brake_turn`` = the steady-circle driver until ``ramp_start``, then the steer
    held and the speed ramped at ``ramp_rate`` (< 0) down to ``ramp_final_kmh``.
    A speed sweep on a circle towards the friction limit is ``circle`` with
    ``ramp_rate`` > 0. ``lap`` drives ``track.COURSE`` (1.4 km of corners and
    straights; ``laps`` times) with ``speed_kmh`` the top speed, braking before each corner and
    accelerating out of it.
    """

    maneuver: str = "sine"
    speed_kmh: float = 80.0
    mu: float = 1.0
    vehicle: str = "bmw_320i"
    duration: float = 10.0
    rate_hz: float = 1000.0
    seed: int = 0
    truth_rate_hz: float = 100.0
    settle_time: float = 2.0
    amplitude_deg: float = 2.5
    frequency_hz: float = 0.5
    cycles: float = 3.0
    radius: float = 100.0
    preview_time: float = 0.8
    dlc_offset: float = 3.5
    steer_rate_max: float = 2.0
    epoch_ns: int = 1_700_000_000_000_000_000
    ramp_start: float = 6.0
    ramp_rate: float = 0.0
    ramp_final_kmh: float = 0.0
    load_degression: float = 0.0
    camber_thrust: bool = True
    cog_height: float = 0.0
    lap_grip: float = 0.5
    force_rate_hz: float = 0.0
    laps: int = 1

    def validate(self) -> None:
        """Raise ``ValueError`` on an inconsistent configuration."""
        check_choice("maneuver", self.maneuver, tuple(MANEUVERS))
        if self.speed_kmh < 10.0:
            raise ValueError("speed must be at least 10 km/h")
        if self.duration <= 0.0 or self.rate_hz <= 0.0 or self.settle_time < 0.0:
            raise ValueError("duration and rate must be positive, settle_time >= 0")
        if not (math.isfinite(self.truth_rate_hz) and self.truth_rate_hz > 0.0):
            raise ValueError(f"truth_rate_hz must be > 0, got {self.truth_rate_hz!r}")
        ratio = self.rate_hz / self.truth_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError("truth_rate_hz must divide rate_hz")
        if not (math.isfinite(self.mu) and 0.05 <= self.mu <= 3.0):
            raise ValueError(f"mu must be in [0.05, 3] (1 = dry), got {self.mu!r}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        for name in ("radius", "frequency_hz", "cycles", "steer_rate_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if self.maneuver == "brake_turn" and not self.ramp_rate < 0.0:
            raise ValueError(
                "brake_turn needs a negative ramp_rate, the deceleration in m/s^2, and "
                "ramp_final_kmh >= 10 (e.g. --ramp-rate -3 --ramp-final-kmh 40)"
            )
        if self.ramp_rate != 0.0 and not 10.0 <= self.ramp_final_kmh:
            raise ValueError("a speed ramp needs ramp_final_kmh >= 10 (e.g. --ramp-final-kmh 40)")
        if self.ramp_rate != 0.0 and self.ramp_start >= self.duration:
            raise ValueError(
                f"the speed ramp starts at ramp_start {self.ramp_start:g} s, after the "
                f"{self.duration:g} s recorded: lengthen duration or start it earlier"
            )
        if not 0.0 <= self.load_degression < 1.0:
            raise ValueError("load_degression must be in [0, 1)")
        if not (self.cog_height == 0.0 or 0.1 <= self.cog_height <= 2.0):
            raise ValueError("cog_height must be 0 (the parameter set's) or in [0.1, 2] m")
        if not 0.1 <= self.lap_grip <= 1.0:
            raise ValueError("lap_grip must be in [0.1, 1] (a share of mu g)")
        if (
            isinstance(self.laps, bool)
            or not isinstance(self.laps, int)
            or not 1 <= self.laps <= 50
        ):
            raise ValueError(f"laps must be an integer in [1, 50], got {self.laps!r}")
        if self.force_rate_hz != 0.0:
            forces = self.rate_hz / self.force_rate_hz if self.force_rate_hz > 0.0 else 0.0
            if not (math.isfinite(forces) and forces >= 1.0 and abs(forces - round(forces)) < 1e-9):
                raise ValueError(
                    f"force_rate_hz must divide rate_hz ({self.rate_hz:g} Hz) or be 0 (the "
                    f"sensor rate), got {self.force_rate_hz!r}"
                )


@dataclass
class SimulationResult:
    """Truth at every sample of the recorded part, REP-103, SI.

    Per-wheel arrays are (N, 4) in FL FR RL RR order, the rest (N,).
    Names as in ``plant.WheelTruth`` / ``plant.BodyTruth``; ``t`` in s from sample 0.
    """

    config: SimulationConfig
    t: np.ndarray
    steer: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    alpha: np.ndarray
    slope: np.ndarray
    fbx: np.ndarray
    fby: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    yaw_rate: np.ndarray
    sideslip: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    roll_rate: np.ndarray
    pitch_rate: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    odometer_vx: np.ndarray
    states: np.ndarray = field(repr=False)
    path_error: np.ndarray = field(repr=False)


def build_maneuver(config: SimulationConfig, wheelbase: float) -> Maneuver:
    """Return the manoeuvre object of ``config``."""
    amplitude = math.radians(config.amplitude_deg)
    if config.maneuver == "sine":
        return SineSteer(amplitude, config.frequency_hz, cycles=config.cycles)
    if config.maneuver == "step":
        return StepSteer(amplitude)
    if config.maneuver == "dlc":
        return DoubleLaneChange(wheelbase, config.preview_time, config.dlc_offset)
    if config.maneuver == "brake_turn":
        return SteerHold(SteadyCircle(config.radius, wheelbase), config.ramp_start)
    if config.maneuver == "lap":
        lateral = config.lap_grip * config.mu * GRAVITY
        path = centreline(COURSE * config.laps)
        return LapDriver(wheelbase, config.speed_kmh / 3.6, lateral, config.preview_time, path)
    return SteadyCircle(config.radius, wheelbase)


_BODY_FIELDS = (
    "vx", "vy", "yaw_rate", "sideslip", "ax", "ay", "roll", "pitch",
    "roll_rate", "pitch_rate", "x", "y", "yaw", "odometer_vx",
)  # fmt: skip
_WHEEL_FIELDS = ("steer", "fx", "fy", "fz", "alpha", "slope", "fbx", "fby")


def simulate(config: SimulationConfig) -> SimulationResult:
    """Run ``config`` and return its truth.

    Raises:
        SimulationDivergedError: the plant lifted a wheel, spun or blew up.
        ValueError: invalid configuration.
    """
    config.validate()
    p = plant_parameters(
        config.vehicle,
        config.mu,
        config.steer_rate_max,
        config.load_degression,
        config.camber_thrust,
        config.cog_height,
    )
    plant = MultibodyPlant(p)
    speed = config.speed_kmh / 3.6
    maneuver = build_maneuver(config, p.a + p.b)
    servo = SteeringServo(rate_max=config.steer_rate_max)
    cruise = SpeedController(
        speed,
        a_max=LAP_ACCELERATION_MAX if isinstance(maneuver, LapDriver) else SpeedController.a_max,
        ramp_start=config.ramp_start,
        ramp_rate=config.ramp_rate,
        ramp_final=config.ramp_final_kmh / 3.6,
    )
    dt = 1.0 / config.rate_hz
    substeps = max(1, math.ceil(dt / MAX_STEP - 1e-9))
    h = dt / substeps
    n_settle = round(config.settle_time * config.rate_hz)
    n_rec = round(config.duration * config.rate_hz)

    wheel_rows: dict[str, list[np.ndarray]] = {k: [] for k in _WHEEL_FIELDS}
    body_rows: dict[str, list[float]] = {k: [] for k in _BODY_FIELDS}
    states: list[np.ndarray] = []
    path_error: list[float] = []
    x = plant.initial_state(speed)
    with smoothed_tyre_model():
        for k in range(-n_settle, n_rec):
            t = k * dt
            wheels = plant.wheels(x)
            body = plant.body(x, wheels)
            plant.check(x, wheels, body, t)
            if k >= 0:
                for name in _WHEEL_FIELDS:
                    wheel_rows[name].append(getattr(wheels, name))
                for name in _BODY_FIELDS:
                    body_rows[name].append(getattr(body, name))
                states.append(x.copy())
                path_error.append(
                    maneuver.path_error(body.x, body.y)
                    if isinstance(maneuver, (DoubleLaneChange, LapDriver))
                    else float("nan")
                )
            view = DriverView(
                t, dt, body.x, body.y, body.yaw, body.vx, body.yaw_rate, float(wheels.steer[0])
            )
            command = maneuver.steer_command(view) if k >= 0 else 0.0
            steer_rate = servo.rate(command, view.steer)
            reference = maneuver.speed_reference(view) if isinstance(maneuver, LapDriver) else None
            accel = cruise.acceleration(body.vx, dt, t, reference)
            u = (sae_steer_rate(steer_rate), accel)
            for _ in range(substeps):
                x = plant.step(x, u, h)

    arrays = {name: np.array(rows) for name, rows in wheel_rows.items()}
    arrays.update({name: np.array(rows) for name, rows in body_rows.items()})
    return SimulationResult(
        config=config,
        t=np.arange(n_rec) * dt,
        states=np.array(states),
        path_error=np.array(path_error),
        **arrays,
    )
