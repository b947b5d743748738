r"""The "vehicle mass" table of docs/accuracy.md: the plan with a wrong ``vehicle.mass``.

For each car and run of ``simulation.accuracy_suite.SCENARIOS`` (published R, 1 kHz;
bags simulated into ``--work`` on first use, as ``accuracy_table.py`` does), both
generic configurations plus the car's vehicle block are replayed with
``vehicle.mass`` x ``--factor`` (default 1.05) and ``mass_from_loads_time`` 0 and 10 s,
and with the right mass at both. Prints one markdown row per car and run: sideslip RMS
deg, four-wheel / bicycle, right mass at 0 -> 10 s, then wrong mass at 0 -> 10 s, and
the mass in use at the end of the wrong-mass 10 s run (kg).

    PYTHONPATH=.:scripts .venv/bin/python scripts/mass_table.py \
        --cars ford_escort bmw_320i vw_vanagon
"""

from __future__ import annotations

import argparse
from pathlib import Path

from accuracy_table import bag_for, config_values

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.batch import replay_bag_batch
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS
from vehicle_state_estimator.simulation.scoring import score

MODELS = ("four_wheel", "bicycle")
SHIPPED_TIME = 10.0
"""``mass_from_loads_time`` of the shipped configurations, s."""


def run(bag: Path, scenario: str, car: str, model: str, factor: float, time: float) -> tuple:
    """(sideslip RMS deg, mass in use at the end kg) of one replay."""
    values = config_values(model, car, "after")
    values = {
        **values,
        "vehicle.mass": float(values["vehicle.mass"]) * factor,
        "mass_from_loads_time": time,
    }
    result = replay_bag_batch(bag, build_configuration(values))
    return score(result, SCENARIOS[scenario]).rms_deg, result.report()["mass_kg"]


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/mass"))
    ap.add_argument("--cars", nargs="+", default=["ford_escort", "bmw_320i", "vw_vanagon"])
    ap.add_argument("--factor", type=float, default=1.05)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    print(
        "| car | run | right mass, T 0 -> 10 s (4w / bicycle) | "
        f"mass x{args.factor:g}, T 0 -> 10 s | mass in use [kg] |"
    )
    print("|---|---|---|---|---|")
    for car in args.cars:
        for scenario in SCENARIOS:
            bag = bag_for(args.work, scenario, car, "spec")
            cells = []
            mass = float("nan")
            for factor in (1.0, args.factor):
                pairs = []
                for model in MODELS:
                    off, _ = run(bag, scenario, car, model, factor, 0.0)
                    on, mass = run(bag, scenario, car, model, factor, SHIPPED_TIME)
                    pairs.append((off, on))
                cells.append(
                    " / ".join(f"{off:.3f}" for off, _ in pairs)
                    + " -> "
                    + " / ".join(f"{on:.3f}" for _, on in pairs)
                )
            print(f"| {car} | {scenario} | {cells[0]} | {cells[1]} | {mass:.0f} |", flush=True)


if __name__ == "__main__":
    main()
