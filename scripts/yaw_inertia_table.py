r"""The "yaw inertia" tables of docs/accuracy.md: Iz from the forces, and Iz configured off.

1. (default) Each bag of ``bags/`` replayed with the BMW configurations (both models),
   ``vehicle.yaw_inertia`` as configured and scaled by ``--factors``, and once more
   with the Iz ``vse-replay``'s note advises for the first factor
   (``log_checks.yaw_inertia``). One markdown row per bag: sideslip RMS deg, four-wheel
   / bicycle, per Iz; the Iz the forces imply; whether the note fired per factor.
2. ``--plan``: the test plan's runs (bags simulated into ``--work`` on first use, as
   ``accuracy_table.py`` does), the generic configuration with each car's vehicle
   block: the Iz the forces imply over the block's (the plant's I_z), and whether
   ``vse-replay`` would note it. Nothing is scored.

    PYTHONPATH=. .venv/bin/python scripts/yaw_inertia_table.py --factors 0.7 0.85 1.3
    PYTHONPATH=.:scripts .venv/bin/python scripts/yaw_inertia_table.py --plan \
        --noises spec force10x_bias derived
"""

from __future__ import annotations

import sys
from pathlib import Path

from vehicle_state_estimator.log_checks.yaw_inertia import inertia_advice
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.arrays import decode_bag, yaw_inertia_of
from vehicle_state_estimator.replay.batch import replay_bag_batch

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {
    "four_wheel": ROOT / "config/bmw_320i.yaml",
    "bicycle": ROOT / "config/bmw_320i_bicycle.yaml",
}
KEY = "vehicle.yaw_inertia"


def run(bag: Path, model: str, yaw_inertia: float) -> dict:
    """REPORT.json entry of one replay with ``vehicle.yaw_inertia`` set (kg m^2)."""
    values = {**load_yaml(CONFIGS[model]), KEY: yaw_inertia}
    return replay_bag_batch(bag, build_configuration(values)).report()


def sample_bags(factors: list[float]) -> None:
    """Table 1 (module docstring)."""
    iz = float(load_yaml(CONFIGS["four_wheel"])[KEY])
    scales = [1.0, *factors]
    head = " | ".join(f"Iz x{s:g}" for s in scales)
    print(
        f"| bag | {head} | as advised (x{factors[0]:g}) | Iz from the forces (block {iz:.0f}) "
        "| noted |"
    )
    print("|---|" + "---|" * (len(scales) + 3))
    for bag in sorted((ROOT / "bags").glob("*.mcap")):
        cells, noted, advised_iz = [], [], iz
        for s in scales:
            reports = [run(bag, model, s * iz) for model in CONFIGS]
            cells.append(" / ".join(f"{r['sideslip_rms_deg']:.3f}" for r in reports))
            found = reports[0]["yaw_inertia"]
            note = found["determined"] and bool(
                inertia_advice(found["value"], found["correlation"], s * iz)
            )
            noted.append("yes" if note else "no")
            if s == factors[0] and note:
                advised_iz = found["value"]
        if noted[1] == "yes":
            advised = [run(bag, model, advised_iz) for model in CONFIGS]
            cells.append(" / ".join(f"{r['sideslip_rms_deg']:.3f}" for r in advised))
        else:
            cells.append("-")
        value = found["value"] if found["determined"] else float("nan")
        print(
            f"| {bag.name} | {' | '.join(cells)} | {value:.0f} | {' / '.join(noted)} |", flush=True
        )


def plan(argv: list[str]) -> None:
    """Table 2 (module docstring)."""
    from accuracy_table import bag_for, config_values, plan_parser

    ap = plan_parser(__doc__, Path("out/yaw_inertia"))
    ap.add_argument("--plan", action="store_true")
    args = ap.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    print("| noise | car | run | Iz from the forces / block | correlation | noted |")
    print("|---|---|---|---|---|---|")
    for noise in args.noises:
        for car in args.cars:
            values = config_values("four_wheel", car, "after")
            config = build_configuration(values)
            for name in args.scenarios:
                found = yaw_inertia_of(
                    decode_bag(bag_for(args.work, name, car, noise), config), config
                )
                if not found.determined:
                    print(f"| {noise} | {car} | {name} | - | - | - ({found.reason}) |", flush=True)
                    continue
                mark = "yes" if found.advice(float(values[KEY])) else "no"
                print(
                    f"| {noise} | {car} | {name} | {found.value / float(values[KEY]):.3f} | "
                    f"{found.correlation:.4f} | {mark} |",
                    flush=True,
                )


def main() -> None:
    """Entry point (module docstring)."""
    if "--plan" in sys.argv[1:]:
        plan(sys.argv[1:])
        return
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--factors", type=float, nargs="+", default=[0.7, 0.85, 1.3])
    sample_bags(ap.parse_args().factors)


if __name__ == "__main__":
    main()
