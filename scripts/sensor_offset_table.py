r"""The "Sensor zero errors" table of docs/accuracy.md: a steering offset and a gyro bias.

For each car, run (``accuracy_suite`` lane change, step steer, circle and road lap),
sensor rate and force source, the same plant run is published three times: clean,
with the front road-wheel angles 0.005 rad (0.29 deg) off (``NoiseModel.steer_offset``)
and with the yaw rate 0.005 rad/s (0.29 deg/s) off (``yaw_rate_offset``). Each bag is
replayed with the generic configurations plus the car's vehicle block: with nothing
learnt (``steering_offset_learning_time`` 0), as shipped (the steering offset learnt)
and with the yaw-rate bias learnt too (``yaw_rate_bias_learning_time`` 30 s, off in
the shipped configurations). Prints one markdown row per run and sensor set: sideslip
RMS deg, four-wheel / bicycle.

    PYTHONPATH=.:scripts .venv/bin/python scripts/sensor_offset_table.py \
        --cars ford_escort bmw_320i vw_vanagon
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from accuracy_table import config_values
from high_friction_table import MODELS

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import (
    LAPS,
    SCENARIOS,
    TEST_SEED,
    TUNING_CAR,
    TUNING_SEED,
)
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure

RUNS = {"dlc": SCENARIOS["dlc"], "step": SCENARIOS["step"], "circle": SCENARIOS["circle"],
        "road_lap": LAPS["road_lap"]}  # fmt: skip
ERRORS = {"clean": {}, "steer": {"steer_offset": 0.005}, "gyro": {"yaw_rate_offset": 0.005}}
"""Published zero errors of each bag (``NoiseModel`` fields, rad and rad/s)."""
SENSORS = (("spec", 100.0), ("derived", 100.0), ("spec", 1000.0))


def bags(work: Path, run: str, car: str, noise: str, rate: float) -> dict[str, Path]:
    """The three bags of one run (simulated on first use)."""
    seed = TUNING_SEED if car == TUNING_CAR else TEST_SEED
    paths = {e: work / f"{car}_{run}_{int(rate)}_{noise}_{e}.mcap" for e in ERRORS}
    if not all(p.exists() for p in paths.values()):
        result = simulate(replace(RUNS[run].config, vehicle=car, seed=seed, rate_hz=rate))
        for error, path in paths.items():
            write_bag(
                result, measure(result, seed, replace(NOISE_PRESETS[noise], **ERRORS[error])), path
            )
    return paths


LEARNT: dict[str, dict[str, float]] = {
    "none": {"steering_offset_learning_time": 0.0, "yaw_rate_bias_learning_time": 0.0},
    "shipped": {},
    "both": {"yaw_rate_bias_learning_time": 30.0},
}
"""What each replay sets on top of the shipped configuration."""


def rms_values(
    bag: Path, run: str, car: str, noise: str, extra: dict[str, float]
) -> tuple[float, ...]:
    """Sideslip RMS per model (``MODELS`` order), deg, generic configuration + ``extra``."""
    out = []
    for model in MODELS:
        values = {**config_values(model, car, "after"),
                  "wheel_force_delay": NOISE_PRESETS[noise].force_delay,
                  **extra}  # fmt: skip
        out.append(score(replay_bag(bag, build_configuration(values)), RUNS[run]).rms_deg)
    return tuple(out)


def rms(bag: Path, run: str, car: str, noise: str, learnt: str) -> str:
    """'4w / bicycle' sideslip RMS, deg, with the settings of ``LEARNT[learnt]``."""
    return " / ".join(f"{v:.3f}" for v in rms_values(bag, run, car, noise, LEARNT[learnt]))


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/sensor_offsets"))
    ap.add_argument("--cars", nargs="+", default=["ford_escort", "bmw_320i", "vw_vanagon"])
    ap.add_argument("--runs", nargs="+", default=list(RUNS), choices=RUNS)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    print("| car | run | forces | clean: none / shipped / both learnt | steering offset: "
          "none -> both learnt | gyro bias: shipped -> both learnt |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    columns = (
        ("clean", ("none", "shipped", "both"), " / "),
        ("steer", ("none", "both"), " -> "),
        ("gyro", ("shipped", "both"), " -> "),
    )
    for car in args.cars:
        for run in args.runs:
            for noise, rate in SENSORS:
                paths = bags(args.work, run, car, noise, rate)
                cells = [
                    sep.join(f"{rms(paths[e], run, car, noise, learnt)}" for learnt in kinds)
                    for e, kinds, sep in columns
                ]
                label = f"{'derived' if noise == 'derived' else 'bearings'} {int(rate)} Hz"
                print(f"| {car} | {run} | {label} | {' | '.join(cells)} |", flush=True)


if __name__ == "__main__":
    main()
