r"""The yaw-rate bias learner on the tuning car's short runs over several seeds.

The "Sensor zero errors" figures of docs/accuracy.md ("Why a short run-in costs"): the
Ford's lane change, step steer and circle (``accuracy_suite``) at 100 Hz and 1 kHz with
bearing forces (the published noise), for each seed published clean and with the yaw
rate +0.005 / -0.005 rad/s (0.29 deg/s) off (``NoiseModel.yaw_rate_offset``), replayed
with the generic configurations (``steering offset learnt``) with
``yaw_rate_bias_learning_time`` 0 (as shipped) and 30 s. Prints one line per bag
(sideslip RMS deg, four-wheel / bicycle) and the sums per published error.

    PYTHONPATH=.:scripts .venv/bin/python scripts/bias_learning_seeds.py
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from sensor_offset_table import rms_values

from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS, TEST_SEED, TUNING_CAR
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure

RUNS = ("dlc", "step", "circle")
RATES = (100.0, 1000.0)
SEEDS = (21, 31, 41, 51, 61, 71)
"""Seeds of the tuning car's runs, none of them the test seed."""
ERRORS = {"clean": 0.0, "gyro+": 0.005, "gyro-": -0.005}
"""Published yaw-rate bias of each bag, rad/s."""
LEARNING_TIMES = (0.0, 30.0)
"""``yaw_rate_bias_learning_time`` of the two replays of each bag, s."""


def bags(work: Path, run: str, rate: float, seed: int) -> dict[str, Path]:
    """The three bags of one run and seed (simulated on first use)."""
    paths = {e: work / f"{run}_{int(rate)}_{seed}_{e}.mcap" for e in ERRORS}
    if not all(p.exists() for p in paths.values()):
        config = replace(SCENARIOS[run].config, vehicle=TUNING_CAR, seed=seed, rate_hz=rate)
        result = simulate(config)
        for error, path in paths.items():
            noise = replace(NOISE_PRESETS["spec"], yaw_rate_offset=ERRORS[error])
            write_bag(result, measure(result, seed, noise), path)
    return paths


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/bias_learning_seeds"))
    ap.add_argument("--seeds", nargs="+", type=int, default=list(SEEDS))
    args = ap.parse_args()
    if TEST_SEED in args.seeds:
        ap.error(f"seed {TEST_SEED} is the test seed")
    args.work.mkdir(parents=True, exist_ok=True)
    sums = {(e, t): 0.0 for e in ERRORS for t in LEARNING_TIMES}
    for run in RUNS:
        for rate in RATES:
            for seed in args.seeds:
                for error, path in bags(args.work, run, rate, seed).items():
                    cells = []
                    for learning_time in LEARNING_TIMES:
                        extra = {"yaw_rate_bias_learning_time": learning_time}
                        values = rms_values(path, run, TUNING_CAR, "spec", extra)
                        sums[error, learning_time] += sum(values)
                        cells.append(" / ".join(f"{v:.3f}" for v in values))
                    print(f"{run} {int(rate)} Hz seed {seed} {error}: "
                          f"{' -> '.join(cells)}", flush=True)  # fmt: skip
    for error in ERRORS:
        off, on = (sums[error, t] for t in LEARNING_TIMES)
        print(f"sum {error}: not learnt {off:.3f} deg, learnt {on:.3f} deg")


if __name__ == "__main__":
    main()
