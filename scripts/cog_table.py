r"""The "CoG position" table of docs/accuracy.md: the sample bags with the CoG configured off.

Each bag of ``bags/`` is replayed with the BMW configurations (both models), the CoG
as configured and moved forward by ``--shifts`` (fractions of the wheelbase, the
wheelbase kept), and once more with the CoG ``vse-replay``'s load-split note advises
for the largest shift (``log_checks.load_split``). Prints one markdown row per bag:
sideslip RMS deg, four-wheel / bicycle, per CoG; the loads' front share; and whether
the note fired per shift.

    PYTHONPATH=. .venv/bin/python scripts/cog_table.py --shifts 0.02 0.05
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vehicle_state_estimator.log_checks.load_split import split_advice
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.batch import replay_bag_batch

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {
    "four_wheel": ROOT / "config/bmw_320i.yaml",
    "bicycle": ROOT / "config/bmw_320i_bicycle.yaml",
}


def run(bag: Path, model: str, lf: float | None = None, lr: float | None = None) -> dict:
    """REPORT.json entry of one replay with the CoG at (lf, lr) (None: as configured)."""
    values = load_yaml(CONFIGS[model])
    if lf is not None:
        values = {**values, "vehicle.cog_to_front_axle": lf, "vehicle.cog_to_rear_axle": lr}
    return replay_bag_batch(bag, build_configuration(values)).report()


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shifts", type=float, nargs="+", default=[0.02, 0.05])
    args = ap.parse_args()
    values = load_yaml(CONFIGS["four_wheel"])
    lf0, lr0 = float(values["vehicle.cog_to_front_axle"]), float(values["vehicle.cog_to_rear_axle"])
    base = lf0 + lr0
    shifts = [0.0, *args.shifts]
    head = " | ".join(f"CoG {100 * s:g} % fwd" for s in shifts)
    print(f"| bag | {head} | as advised | loads' front share (lr/L {lr0 / base:.4f}) | noted |")
    print("|---|" + "---|" * (len(shifts) + 3))
    for bag in sorted((ROOT / "bags").glob("*.mcap")):
        cells, share, noted = [], float("nan"), []
        for s in shifts:
            lf, lr = lf0 + s * base, lr0 - s * base
            reports = [run(bag, model, lf, lr) for model in CONFIGS]
            cells.append(" / ".join(f"{r['sideslip_rms_deg']:.3f}" for r in reports))
            split = reports[0]["load_split"]
            share = split["front_share"]
            noted.append("yes" if split_advice(share, split["steady_s"], lf, lr) else "no")
        rear = share * base
        advised = [run(bag, model, base - rear, rear) for model in CONFIGS]
        cells.append(" / ".join(f"{r['sideslip_rms_deg']:.3f}" for r in advised))
        print(
            f"| {bag.name} | {' | '.join(cells)} | {share:.4f} | {' / '.join(noted)} |", flush=True
        )


if __name__ == "__main__":
    main()
