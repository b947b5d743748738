"""How much of the transient sideslip error comes from the plant's camber thrust.

The estimators' tyre models (linear or ``load_tyre``) give the lateral force from
the slip angle and the load only. The commonroad plant's tyre also makes a lateral
force from camber (``simulation.vehicles.CAMBER_THRUST_TERMS``), and camber follows
the body roll, so this force grows with the lateral acceleration and lags it. This
script simulates each car's transient manoeuvres twice, with the package's tyre and
with its camber terms zeroed (``SimulationConfig.camber_thrust`` False, everything
else equal, same seed and noise), replays both with the generic configurations plus
the car's vehicle block (no velocity sensor, SPEC noise) and prints the sideslip
RMS error, its ratio to the truth's RMS and the largest tyre's relative RMS
stiffness error where excited. It is a diagnosis of the plant/model
mismatch, not a tuning: nothing is chosen from it.

    python scripts/camber_diagnosis.py --work out/camber   # about 3 minutes
"""

from __future__ import annotations

import argparse
from pathlib import Path

from accuracy_table import bag_for, config_values

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import CARS, SCENARIOS
from vehicle_state_estimator.simulation.scoring import score

TRANSIENTS = ("sine", "dlc")
MODELS = ("four_wheel", "bicycle")


def main() -> None:
    """Print the table of docs/accuracy.md (camber thrust section)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/camber"), help="bag directory")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    print(
        "| car | run | plant tyre | four-wheel RMS [deg] (ratio) | bicycle RMS [deg] (ratio) "
        "| stiffness rel. RMS four-wheel / bicycle |"
    )
    print("|---|---|---|---|---|---|")
    for car in CARS:
        for scenario in TRANSIENTS:
            for camber_thrust in (True, False):
                bag = bag_for(args.work, scenario, car, "spec", camber_thrust)
                cells, stiffness = [], []
                for model in MODELS:
                    config = build_configuration(config_values(model, car, "after"))
                    s = score(replay_bag(bag, config), SCENARIOS[scenario])
                    cells.append(f"{s.rms_deg:.3f} ({s.ratio:.2f})")
                    stiffness.append(f"{s.stiffness_rel_rms:.3f}")
                tyre = "package" if camber_thrust else "no camber terms"
                print(
                    f"| {car} | {scenario} | {tyre} | {cells[0]} | {cells[1]} "
                    f"| {' / '.join(stiffness)} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
