"""The "Above the prior friction" table of docs/accuracy.md: a car cornering at 1.2 g.

For each car and run of ``simulation.accuracy_suite.HIGH_FRICTION`` (mu 1.4, CoG
lowered so that the car corners at 1.2 g) three bags are simulated into ``--work``:
forces derived from the IMU at 100 Hz (the accuracy issue's real log; replayed with
``wheel_force_delay`` = the derivation filter's group delay, as ``vse-replay`` measures
it), and bearing forces (the published R) at 100 Hz and at 1 kHz. Each is replayed
with both generic configurations plus the car's vehicle block, with the prior
``vehicle.tyre_friction`` 1.0 (the default) and, for the bearing bags at 1 kHz, with
the road's peak Fy/Fz as the prior too. Prints one markdown row per run: sideslip RMS
deg (ratio to the truth's RMS), four-wheel / bicycle.

    PYTHONPATH=.:scripts .venv/bin/python scripts/high_friction_table.py \
        --cars ford_escort bmw_320i vw_vanagon
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from accuracy_table import config_values

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import (
    HIGH_FRICTION,
    TEST_SEED,
    TUNING_CAR,
    TUNING_SEED,
)
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import SimulationConfig, simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import plant_parameters

MODELS = ("four_wheel", "bicycle")
SENSORS = (("derived", 100.0), ("spec", 100.0), ("spec", 1000.0))
"""(noise preset, sensor rate Hz) of the three bags of a run."""


def run_bag(
    work: Path, label: str, config: SimulationConfig, car: str, noise: str, rate: float
) -> Path:
    """The bag of ``config`` on ``car`` at ``rate`` Hz with ``noise`` (simulated on first use).

    The tuning car runs at the tuning seed, the others at the test seed.
    """
    seed = TUNING_SEED if car == TUNING_CAR else TEST_SEED
    path = work / f"{label}_{car}_{seed}_{noise}_{int(rate)}.mcap"
    if not path.exists():
        result = simulate(replace(config, vehicle=car, seed=seed, rate_hz=rate))
        write_bag(result, measure(result, seed, NOISE_PRESETS[noise]), path)
    return path


def bag_of(work: Path, name: str, car: str, noise: str, rate: float) -> Path:
    """The bag of one ``HIGH_FRICTION`` run."""
    return run_bag(work, f"high_friction_{name}", HIGH_FRICTION[name].config, car, noise, rate)


def cell(bag: Path, name: str, car: str, extra: dict[str, float]) -> tuple[str, float]:
    """'4w / bicycle' sideslip RMS (ratio) and the run's peak |ay| (g, truth)."""
    out, peak = [], float("nan")
    for model in MODELS:
        config = build_configuration({**config_values(model, car, "after"), **extra})
        result = replay_bag(bag, config)
        s = score(result, HIGH_FRICTION[name])
        out.append(f"{s.rms_deg:.3f} ({s.ratio:.2f})")
        peak = float(np.max(np.abs(result.lateral_acceleration))) / 9.81
    return " / ".join(out), peak


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/high_friction"))
    ap.add_argument("--cars", nargs="+", default=["ford_escort", "bmw_320i", "vw_vanagon"])
    ap.add_argument("--runs", nargs="+", default=list(HIGH_FRICTION), choices=HIGH_FRICTION)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    print(
        "| car | run | peak g | derived 100 Hz | bearings 100 Hz | bearings 1 kHz "
        "| bearings 1 kHz, prior = road |"
    )
    print("|---|---|---|---|---|---|---|")
    for car in args.cars:
        road = plant_parameters(car, HIGH_FRICTION["sweep"].config.mu).tire.p_dy1
        for name in args.runs:
            cells = []
            for noise, rate in SENSORS:
                delay = round(NOISE_PRESETS[noise].force_delay, 4)
                text, peak = cell(
                    bag_of(args.work, name, car, noise, rate),
                    name,
                    car,
                    {"wheel_force_delay": delay},
                )
                cells.append(text)
            text, _ = cell(
                bag_of(args.work, name, car, "spec", 1000.0),
                name,
                car,
                {"vehicle.tyre_friction": round(road, 3)},
            )
            cells.append(text)
            print(f"| {car} | {name} | {peak:.2f} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
