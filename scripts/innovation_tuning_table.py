"""The innovation-tuning table of docs/tuning.md: derived forces, every family vs the default.

For each car a lane change, a sine (training), a step steer and a circle (test) of the
test plan are simulated with forces derived from the low-passed IMU at 100 Hz
(``vse-simulate --noise derived``; the bags of ``force_delay_table.py``), and
``vse-tune --objective innovation`` (30 trials, the measured delay) runs from the
generic configuration with the car's vehicle block, once with every Q and R family
searched over 1e-3 .. 1e3 (``--space`` naming each: the search before it was narrowed
for low-passed forces) and once with the default space (``space.for_low_passed_forces``:
R only, the force R from its base up). Prints one markdown row per car, model, space and
sampler seed: the sideslip RMS deg of each bag, base -> tuned (truth is read only to
score).

    PYTHONPATH=.:scripts .venv/bin/python scripts/innovation_tuning_table.py --cars ford_escort \
        --seeds 1 2 3 4
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
from pathlib import Path

from accuracy_table import vehicle_block
from force_delay_table import bag_of

from vehicle_state_estimator.simulation.accuracy_suite import TEST_SEED, TUNING_CAR, TUNING_SEED
from vehicle_state_estimator.tune.cli import main as vse_tune
from vehicle_state_estimator.tune.space import FAMILIES

TRAIN = ("dlc", "sine")
TEST = ("step", "circle")
FAMILY_NAMES = {
    "four_wheel": ("q.lateral", "q.yaw_rate", "q.force", "q.stiffness", "r.speed", "r.yaw_rate",
                   "r.force"),
    "bicycle": ("q.lateral", "q.yaw_rate", "q.stiffness", "r.yaw_rate", "r.force"),
}  # fmt: skip
assert all(n in {f.name for f in FAMILIES} for names in FAMILY_NAMES.values() for n in names)


def tune(car: str, model: str, bags: dict[str, Path], every_family: bool, seed: int) -> dict:
    """The TUNE.json of one study (in a temporary directory)."""
    sets = [f"--set={k}={v}" for k, v in vehicle_block(car).items()]
    space = [f"--space={n}=0.001:1000" for n in FAMILY_NAMES[model]] if every_family else []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        argv = [
            *(str(bags[s]) for s in TRAIN), "--params", f"config/{model}.yaml", *sets, *space,
            "--objective", "innovation", "--trials", "30", "--seed", str(seed),
            "--test", *(str(bags[s]) for s in TEST), "--output", str(out / "t.yaml"),
            "--report", str(out / "t.json"), "--quiet",
        ]  # fmt: skip
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            assert vse_tune(argv) == 0
        return json.loads((out / "t.json").read_text())


def rms_by_scenario(report: dict, which: str) -> dict[str, float]:
    """Sideslip RMS deg of every train and test part of ``which`` (base / tuned)."""
    out = {}
    for part in ("train", "test"):
        for name, values in report[which][part]["parts"].items():
            out[name.split("_")[0]] = values["sideslip_rms_deg"]
    return out


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/force_delay"))
    ap.add_argument("--cars", nargs="+", default=[TUNING_CAR])
    ap.add_argument("--models", nargs="+", default=["four_wheel", "bicycle"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3, 4])
    args = ap.parse_args()
    print("| car | model | space | seed | " + " | ".join(TRAIN + TEST) + " |")
    print("|---|---|---|---|" + "---|" * len(TRAIN + TEST))
    for car in args.cars:
        sim_seed = TUNING_SEED if car == TUNING_CAR else TEST_SEED
        bags = {s: bag_of(args.work, s, car, 100.0, sim_seed) for s in TRAIN + TEST}
        for model in args.models:
            for every_family in (True, False):
                for seed in args.seeds:
                    report = tune(car, model, bags, every_family, seed)
                    base = rms_by_scenario(report, "base_with_force_delay")
                    tuned = rms_by_scenario(report, "tuned")
                    cells = [f"{base[s]:.3f} -> {tuned[s]:.3f}" for s in TRAIN + TEST]
                    label = "every family" if every_family else "default"
                    print(f"| {car} | {model} | {label} | {seed} | " + " | ".join(cells) + " |",
                          flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
