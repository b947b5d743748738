r"""The "Tight circles at low speed" table of docs/accuracy.md.

Steady circles of 15-40 m radius at 20-40 km/h (a skidpad, a parking-lot test), bearing
forces at 1 kHz with the published R, each car at its seed (the Ford at the tuning
seed, the others at the test seed), 15 s of which the last 10 s are on the circle.
Replayed with both generic configurations plus the car's vehicle block. Prints one
markdown row per car and run: sideslip RMS deg (ratio to the truth's RMS), the RMS in
the steady phase, and the worst tyre's stiffness relative RMS with [min..max] of
estimate / truth, four-wheel / bicycle.

    PYTHONPATH=.:scripts .venv/bin/python scripts/low_speed_table.py \
        --cars ford_escort bmw_320i vw_vanagon
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from accuracy_table import config_values

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import (
    LOW_SPEED_CIRCLES,
    low_speed_circle,
)
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure

MODELS = ("four_wheel", "bicycle")
RUNS = LOW_SPEED_CIRCLES
scenario = low_speed_circle


def bag_of(work: Path, name: str, car: str) -> Path:
    """The bag of one run (simulated on first use)."""
    run = scenario(name, car)
    path = work / f"{name}_{car}_{run.config.seed}.mcap"
    if not path.exists():
        result = simulate(run.config)
        write_bag(result, measure(result, run.config.seed, NOISE_PRESETS["spec"]), path)
    return path


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/low_speed"))
    ap.add_argument("--cars", nargs="+", default=["ford_escort", "bmw_320i", "vw_vanagon"])
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    print("| car | run | sideslip [deg] (ratio) 4w / bicycle | steady phase [deg] | stiffness |")
    print("|---|---|---|---|---|")
    for car in args.cars:
        for name in RUNS:
            bag = bag_of(args.work, name, car)
            rms, steady, stiff = [], [], []
            for model in MODELS:
                config = build_configuration(config_values(model, car, "after"))
                s = score(replay_bag(bag, config), scenario(name, car))
                rms.append(f"{s.rms_deg:.3f} ({s.ratio:.2f})")
                steady.append(f"{s.steady_rms_deg:.3f}")
                lo, hi = s.stiffness_ratio_min, s.stiffness_ratio_max
                rel = f"{s.stiffness_rel_rms:.2f}" if math.isfinite(s.stiffness_rel_rms) else "-"
                stiff.append(f"{rel} [{lo:.2f}..{hi:.2f}]")
            cells = " | ".join(" / ".join(c) for c in (rms, steady, stiff))
            print(f"| {car} | {name} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
