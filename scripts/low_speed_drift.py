r"""Why the bicycle filter loses its stiffness on a tight circle: a diagnosis.

The tuning car (Ford Escort, tuning seed) on the 40 m circle at 40 km/h of
``low_speed_table.py`` (bearing forces at 1 kHz), replayed with the generic bicycle
configuration plus the Ford's vehicle block, no velocity sensor. Each row changes one
thing and prints the sideslip RMS error, deg:

- the plant: as simulated (camber thrust on), without its camber terms, and without
  camber and with noise-free sensors ("quiet": every sensor sigma ~0, same seed);
- the filter: as shipped; then, from the previous release (the published yaw-rate
  random walk Q_r 1.53e-6 per 1 ms at any gyro rate, where the shipped bicycle scales
  a third of it by the gyro's rate), as it was; with the stiffness gain open in the
  steady phase (``excitation_freeze_below`` 0); with the stiffness coefficients
  started at the plant's secant values and held (Q 0, P0 ~0), or started there and
  left to adapt; with Q_r from 1.53e-8 to 1.53e-5.

    PYTHONPATH=.:scripts .venv/bin/python scripts/low_speed_drift.py   # about 3 minutes
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from accuracy_table import config_values
from low_speed_table import scenario

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, NoiseModel, measure

CAR = "ford_escort"
RUN = "r40_40kmh"
QUIET = {"force": 1e-3, "gyro": 1e-6, "odometer_vx": 1e-6, "steer": 1e-9}
"""Sensor sigmas of the noise-free plant (N, rad/s, m/s, rad): zero in effect."""
PLANT_SECANT = {"camber": (25.4, 26.4), "no_camber": (21.56, 21.16)}
"""The plant's steady Fy / (Fz alpha) per axle on this circle, 1/rad (front, rear)."""


def bag_of(work: Path, plant: str) -> Path:
    """The run's bag for ``plant`` ("camber", "no_camber", "quiet"), simulated on first use."""
    path = work / f"{RUN}_{CAR}_{plant}.mcap"
    if not path.exists():
        config = scenario(RUN, CAR).config
        if plant != "camber":
            config = replace(config, camber_thrust=False)
        noise: NoiseModel = NOISE_PRESETS["spec"]
        if plant == "quiet":
            noise = replace(noise, **QUIET)
        result = simulate(config)
        write_bag(result, measure(result, config.seed, noise), path)
    return path


def sideslip_rms(bag: Path, overrides: dict[str, Any]) -> float:
    """Sideslip RMS error, deg, of the generic bicycle configuration with ``overrides``."""
    values = {**config_values("bicycle", CAR, "after"), **overrides}
    return score(replay_bag(bag, build_configuration(values)), scenario(RUN, CAR)).rms_deg


def variants(plant: str) -> dict[str, dict[str, Any]]:
    """Row label -> parameter overrides for the bicycle_friction state (beta, r, cf, cr, mu)."""
    q = [1.0e-12, 1.53e-6, 0.02, 0.02, 1.0e-7]
    cf, cr = PLANT_SECANT["camber" if plant == "camber" else "no_camber"]
    p0 = [float(np.deg2rad(1.0) ** 2), 0.01, 25.0, 25.0, 0.0025]
    # the diagnosis ran on the release before the yaw-rate Q followed the gyro's rate:
    # every row but "shipped" starts from it (published yaw-rate Q at any rate)
    before = {"process_noise": q, "yaw_rate_noise_interval_exponent": 0.0}
    rows: dict[str, dict[str, Any]] = {
        "previous release (yaw-rate Q 1.53e-6)": {},
        "gain open in the steady phase": {"excitation_freeze_below": 0.0},
        "c at the plant's, held": {
            "initial_state": [0.0, 0.0, cf, cr, 1.0],
            "initial_covariance": [p0[0], p0[1], 1e-2, 1e-2, p0[4]],
            "process_noise": [q[0], q[1], 0.0, 0.0, q[4]],
        },
        "c at the plant's, adapting": {"initial_state": [0.0, 0.0, cf, cr, 1.0]},
    }
    for q_r in (1.53e-8, 1.53e-7, 5e-7, 1.53e-5):
        rows[f"Q_r {q_r:g}"] = {"process_noise": [q[0], q_r, q[2], q[3], q[4]]}
    return {"shipped": {}, **{label: {**before, **v} for label, v in rows.items()}}


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/low_speed_drift"))
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    plants = ("camber", "no_camber", "quiet")
    print("| filter | " + " | ".join(plants) + " |")
    print("|---" * (len(plants) + 1) + "|")
    bags = {plant: bag_of(args.work, plant) for plant in plants}
    for label in variants("camber"):
        cells = [f"{sideslip_rms(bags[p], variants(p)[label]):.3f}" for p in plants]
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
