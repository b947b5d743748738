"""``vse-simulate``: run one manoeuvre on the multibody plant and write a bag.

Example::

    vse-simulate --maneuver dlc --speed-kmh 80 --mu 1.0 --vehicle bmw_320i
        --duration 8 --rate-hz 1000 --seed 1 --output dlc_80kmh.mcap

(one line).

Exit codes: 0 written, 2 bad arguments, 3 the plant diverged (wheel lift / spin;
the message says which, and no bag is written).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from vehicle_state_estimator import cli_help
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.plant import SimulationDivergedError
from vehicle_state_estimator.simulation.runner import (
    MANEUVERS,
    SimulationConfig,
    SimulationResult,
    simulate,
)
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import VEHICLE_LOADERS

EXIT_DIVERGED = 3


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``vse-simulate``."""
    d = SimulationConfig()
    ap = cli_help.parser(
        "vse-simulate",
        "Simulate a manoeuvre on the commonroad multibody model and write a rosbag2 bag "
        "(sensors with noise + ground truth, REP-103).",
    )
    ap.add_argument(
        "--maneuver",
        choices=MANEUVERS,
        default=d.maneuver,
        help="sine: sine steer; dlc: ISO 3888-1 double lane change (path-following driver); "
        "circle: steady circle of --radius; step: steer step; brake_turn: the circle, then "
        "from --ramp-start the steer held and --ramp-rate (< 0) braking to --ramp-final-kmh; "
        "lap: a road course of corners and straights (--laps times) at --lap-grip of mu g",
    )
    ap.add_argument("--speed-kmh", type=float, default=d.speed_kmh, help="target speed, km/h")
    ap.add_argument("--mu", type=float, default=d.mu, help="tyre friction scale (1 = dry)")
    ap.add_argument(
        "--vehicle",
        choices=sorted(VEHICLE_LOADERS),
        default=d.vehicle,
        help="commonroad parameter set (BMW 320i, Ford Escort, VW Vanagon)",
    )
    ap.add_argument("--duration", type=float, default=d.duration, help="recorded time, s")
    ap.add_argument("--rate-hz", type=float, default=d.rate_hz, help="sensor rate, Hz")
    ap.add_argument(
        "--truth-rate-hz", type=float, default=d.truth_rate_hz, help="ground-truth rate, Hz"
    )
    ap.add_argument(
        "--force-rate-hz",
        type=float,
        default=d.force_rate_hz,
        help="wheel-force topic rate, Hz (0: --rate-hz; must divide it), e.g. 100 for "
        "bearings logged at 100 Hz beside a 1 kHz IMU",
    )
    ap.add_argument("--seed", type=int, default=d.seed, help="noise seed")
    ap.add_argument("--output", required=True, help="FILE.mcap (mcap) or bag directory (sqlite3)")
    ap.add_argument(
        "--storage", choices=("mcap", "sqlite3"), default="mcap", help="rosbag2 storage format"
    )
    ap.add_argument(
        "--amplitude-deg",
        type=float,
        default=d.amplitude_deg,
        help="sine/step road-wheel steer amplitude, deg",
    )
    ap.add_argument("--frequency-hz", type=float, default=d.frequency_hz, help="sine frequency")
    ap.add_argument("--cycles", type=float, default=d.cycles, help="sine periods")
    ap.add_argument("--radius", type=float, default=d.radius, help="circle radius, m")
    ap.add_argument(
        "--preview-time", type=float, default=d.preview_time, help="DLC driver preview, s"
    )
    ap.add_argument(
        "--steer-rate-max", type=float, default=d.steer_rate_max, help="steer-rate limit, rad/s"
    )
    ap.add_argument("--settle-time", type=float, default=d.settle_time, help="unrecorded settle, s")
    ap.add_argument(
        "--ramp-start",
        type=float,
        default=d.ramp_start,
        help="speed ramp start, s (brake_turn: the steer is held from here)",
    )
    ap.add_argument(
        "--ramp-rate",
        type=float,
        default=d.ramp_rate,
        help="speed ramp, m/s^2 (negative brakes; brake_turn needs one; 0 = none)",
    )
    ap.add_argument(
        "--ramp-final-kmh", type=float, default=d.ramp_final_kmh, help="speed at ramp end, km/h"
    )
    ap.add_argument(
        "--load-degression",
        type=float,
        default=d.load_degression,
        help="plant tyre stiffness per load falls by this per nominal load (0 = proportional)",
    )
    ap.add_argument(
        "--cog-height",
        type=float,
        default=d.cog_height,
        help="sprung-mass CoG height, m (0 = the parameter set's; lower it, with --mu above "
        "1, for a car that corners at 1.2 g without lifting a wheel)",
    )
    ap.add_argument(
        "--lap-grip",
        type=float,
        default=d.lap_grip,
        help="lap: the lateral acceleration planned in the corners, as a share of mu g "
        "(speed-kmh is the top speed on the straights)",
    )
    ap.add_argument(
        "--laps",
        type=int,
        default=d.laps,
        help="lap: drive the course this many times in a row (a lap takes 60-80 s: set "
        "--duration to match, e.g. --laps 4 --duration 240 for a four-minute log)",
    )
    ap.add_argument(
        "--no-camber-thrust",
        dest="camber_thrust",
        action="store_false",
        help="diagnostic plant: tyres without camber terms (no lateral force from camber)",
    )
    ap.add_argument(
        "--noise",
        choices=sorted(NOISE_PRESETS),
        default="spec",
        help="sensor noise preset: spec (the SPEC R), force10x_bias (force noise x10, "
        "+300 N on the front-left Fy), fy_bias (the spec noise and that +300 N), derived "
        "(no bearings: wheel forces and loads computed from the noisy IMU, accelerometer "
        "0.5 m/s^2 + 0.1 m/s^2 offset on y; simulation.sensors)",
    )
    ap.add_argument(
        "--steer-offset-deg",
        type=float,
        default=0.0,
        help="zero error added to the published front road-wheel angles, deg "
        "(a steering sensor's; the estimator's steering_offset)",
    )
    ap.add_argument(
        "--yaw-rate-offset-deg-s",
        type=float,
        default=0.0,
        help="bias added to the published yaw rate, deg/s (the estimator's yaw_rate_bias)",
    )
    return ap


def config_from_args(args: argparse.Namespace) -> SimulationConfig:
    """Return the ``SimulationConfig`` of parsed arguments."""
    return SimulationConfig(
        maneuver=args.maneuver,
        speed_kmh=args.speed_kmh,
        mu=args.mu,
        vehicle=args.vehicle,
        duration=args.duration,
        rate_hz=args.rate_hz,
        seed=args.seed,
        truth_rate_hz=args.truth_rate_hz,
        settle_time=args.settle_time,
        amplitude_deg=args.amplitude_deg,
        frequency_hz=args.frequency_hz,
        cycles=args.cycles,
        radius=args.radius,
        preview_time=args.preview_time,
        steer_rate_max=args.steer_rate_max,
        ramp_start=args.ramp_start,
        ramp_rate=args.ramp_rate,
        ramp_final_kmh=args.ramp_final_kmh,
        load_degression=args.load_degression,
        camber_thrust=args.camber_thrust,
        cog_height=args.cog_height,
        lap_grip=args.lap_grip,
        force_rate_hz=args.force_rate_hz,
        laps=args.laps,
    )


def summary(result: SimulationResult) -> dict[str, float]:
    """Return peak |ay| (g), peak |beta| (deg), min Fz (N) and the speed range (km/h)."""
    return {
        "peak_ay_g": float(np.max(np.abs(result.ay)) / 9.81),
        "peak_beta_deg": float(math.degrees(np.max(np.abs(result.sideslip)))),
        "min_fz_n": float(np.min(result.fz)),
        "min_speed_kmh": float(np.min(result.vx) * 3.6),
        "max_speed_kmh": float(np.max(result.vx) * 3.6),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    config = config_from_args(args)
    try:
        config.validate()
    except ValueError as err:
        print(f"vse-simulate: error: {err}", file=sys.stderr)
        return 2
    suffix = Path(args.output).suffix.lower()
    if args.storage == "mcap" and suffix != ".mcap":
        # vse-replay and vse-play read an MCAP file by its suffix
        print(
            f"vse-simulate: error: --output {args.output}: an MCAP bag is named *.mcap "
            "(or give --storage sqlite3 and a directory)",
            file=sys.stderr,
        )
        return 2
    for flag, value in (
        ("--steer-offset-deg", args.steer_offset_deg),
        ("--yaw-rate-offset-deg-s", args.yaw_rate_offset_deg_s),
    ):
        if not (math.isfinite(value) and abs(value) <= 10.0):
            print(
                f"vse-simulate: error: {flag} must be in [-10, 10], got {value!r}", file=sys.stderr
            )
            return 2
    try:
        result = simulate(config)
    except SimulationDivergedError as err:
        print(f"vse-simulate: error: simulation diverged, no bag written: {err}", file=sys.stderr)
        return EXIT_DIVERGED
    noise = replace(
        NOISE_PRESETS[args.noise],
        steer_offset=math.radians(args.steer_offset_deg),
        yaw_rate_offset=math.radians(args.yaw_rate_offset_deg_s),
    )
    sensors = measure(result, config.seed, noise)
    try:
        path = write_bag(result, sensors, args.output, args.storage)
    except ValueError as err:
        print(f"vse-simulate: error: {err}", file=sys.stderr)
        return 2
    s = summary(result)
    print(
        f"wrote {path}: {config.maneuver} "
        f"{config.speed_kmh:g} km/h mu {config.mu:g}, {config.duration:g} s, "
        f"peak ay {s['peak_ay_g']:.3f} g, peak |beta| {s['peak_beta_deg']:.2f} deg, "
        f"min Fz {s['min_fz_n']:.0f} N"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
