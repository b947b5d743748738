r"""The test plan's load split (docs/accuracy.md, The CoG position), two tables.

1. Per noise, car and run (bags simulated into ``--work`` on first use, as
   ``accuracy_table.py`` does): the loads' front share (``log_checks.load_split``)
   against the vehicle block's lr / (lf + lr), and whether ``vse-replay`` would note it.
2. With ``--score``: each run of the plan replayed with the generic configurations and
   the car's vehicle block, the CoG as the block has it (the plant's sprung-mass a, b)
   -> the loads' CoG (the plant's total-mass one, (m_s b / L + m_uf) / m): sideslip RMS
   deg, four-wheel / bicycle.

    PYTHONPATH=.:scripts .venv/bin/python scripts/load_split_plan.py \
        --noises spec force10x_bias derived
    PYTHONPATH=.:scripts .venv/bin/python scripts/load_split_plan.py --cars ford_escort \
        --noises spec --score
"""

from __future__ import annotations

from pathlib import Path

from accuracy_table import bag_for, config_values, plan_parser

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.arrays import decode_bag, load_split_of
from vehicle_state_estimator.replay.batch import replay_bag_batch
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.vehicles import plant_parameters


def loads_share(car: str) -> float:
    """The plant's static front share of the loads, (m_s b / L + m_uf) / m."""
    p = plant_parameters(car)
    return float((p.m_s * p.b / (p.a + p.b) + p.m_uf) / p.m)


def main() -> None:
    """Entry point (module docstring)."""
    ap = plan_parser(__doc__, Path("out/load_split"))
    ap.add_argument("--score", action="store_true", help="the second table (module docstring)")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    if args.score:
        print("| noise | car | run | four-wheel: block CoG -> loads' CoG | bicycle |")
    else:
        print("| noise | car | run | lr / L | loads' front share | kept s | noted |")
    print("|---|---|---|---|---|" + ("" if args.score else "---|---|"))
    for noise in args.noises:
        for car in args.cars:
            values = config_values("four_wheel", car, "after")
            lf = float(values["vehicle.cog_to_front_axle"])
            lr = float(values["vehicle.cog_to_rear_axle"])
            for name in args.scenarios:
                bag = bag_for(args.work, name, car, noise)
                if args.score:
                    cells = []
                    for model in ("four_wheel", "bicycle"):
                        block = config_values(model, car, "after")
                        rear = loads_share(car) * (lf + lr)
                        loads = {
                            **block,
                            "vehicle.cog_to_front_axle": lf + lr - rear,
                            "vehicle.cog_to_rear_axle": rear,
                        }
                        rms = [
                            score(replay_bag_batch(bag, build_configuration(v)), SCENARIOS[name])
                            for v in (block, loads)
                        ]
                        cells.append(f"{rms[0].rms_deg:.3f} -> {rms[1].rms_deg:.3f}")
                    print(f"| {noise} | {car} | {name} | {cells[0]} | {cells[1]} |", flush=True)
                    continue
                split = load_split_of(decode_bag(bag, build_configuration(values)))
                mark = "yes" if split.advice(lf, lr) else "no"
                print(
                    f"| {noise} | {car} | {name} | {lr / (lf + lr):.4f} | "
                    f"{split.front_share:.4f} | {split.steady_s:.1f} | {mark} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
