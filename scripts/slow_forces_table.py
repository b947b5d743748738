"""The test plan at 1 kHz with the wheel forces at 100 Hz, beside the same runs at 1 kHz.

Load-sensing bearings often log slower than the IMU. Each run of the test plan
(``simulation.accuracy_suite``: the tuning car at its tuning seed, the test cars at
the test seed) is written twice from one simulation: every sensor at 1 kHz, and the
same with only every tenth wheel-force sample (``SimulationConfig.force_rate_hz``,
``vse-simulate --force-rate-hz 100``). Both are replayed with the generic
configurations plus the car's vehicle block (no velocity sensor) and the sideslip RMS
is printed, four-wheel / bicycle. Nothing is chosen from it: it shows what the step
assembler's measured-once rule for slow forces gives (docs/accuracy.md, "Wheel
forces slower than the IMU").

    PYTHONPATH=.:scripts python scripts/slow_forces_table.py --json out/slow_forces.json
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

from accuracy_table import bag_for, config_values, plan_parser

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS, TUNING_CAR
from vehicle_state_estimator.simulation.scoring import score

FORCE_RATE_HZ = 100.0
MODELS = ("four_wheel", "bicycle")


def _f(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.3f}"


def main() -> None:
    """Entry point (module docstring)."""
    args = plan_parser(__doc__, Path("out/slow_forces")).parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    rows = []
    for noise in args.noises:
        for car in args.cars:
            for name in args.scenarios:
                bags = {
                    "forces_1khz": bag_for(args.work, name, car, noise),
                    "forces_100hz": bag_for(
                        args.work, name, car, noise, force_rate_hz=FORCE_RATE_HZ
                    ),
                }
                entry: dict = {"noise": noise, "car": car, "scenario": name}
                for which, bag in bags.items():
                    for model in MODELS:
                        config = build_configuration(config_values(model, car, "after"))
                        entry[f"{which}/{model}"] = asdict(
                            score(replay_bag(bag, config), SCENARIOS[name])
                        )
                rows.append(entry)
                print(noise, car, name, *(_f(v["rms_deg"]) for v in list(entry.values())[3:]))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))
    print(markdown(rows))


def markdown(rows: list[dict]) -> str:
    """Sideslip RMS deg, four-wheel / bicycle, forces at 1 kHz and at 100 Hz."""
    lines = [
        "| noise | car | manoeuvre | forces 1 kHz | forces 100 Hz |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        car = f"{r['car']} (tuning)" if r["car"] == TUNING_CAR else r["car"]
        cells = [
            " / ".join(_f(r[f"{which}/{model}"]["rms_deg"]) for model in MODELS)
            for which in ("forces_1khz", "forces_100hz")
        ]
        lines.append(f"| {r['noise']} | {car} | {r['scenario']} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
