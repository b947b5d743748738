r"""The "Wheel-force zero errors" table of docs/accuracy.md: a bearing's Fy offset on laps.

For each car and run of ``simulation.accuracy_suite.LAPS`` the bags of
``SENSORS`` are simulated into ``--work`` (the published R; the same with +300 N on
the front-left Fy, ``fy_bias``; force noise x10 with that offset, ``force10x_bias``;
forces derived from the IMU, replayed with their delay) and replayed with both
generic configurations plus the car's vehicle block, with
``lateral_force_offset_learning_time`` 0 (off) and as shipped. Prints one markdown row
per run and bag: sideslip RMS deg four-wheel / bicycle, off -> as shipped, and the
offsets learnt by the end of the run (four-wheel, N, FL FR RL RR).

    PYTHONPATH=.:scripts .venv/bin/python scripts/force_offset_table.py \
        --cars ford_escort bmw_320i vw_vanagon

``--plan`` instead: the short runs of the accuracy plan (``SCENARIOS``) with
``fy_bias`` at 1 kHz, too short to learn the offset in (at most a second of straight
driving), replayed as shipped with ``lateral_force_offsets`` unset, set to the bags'
own +300 N, and set to what a lap learnt (``--lap-offset``, the front-left value of
the lap table: what ``vse-replay``'s note on a team's longer log would tell it to set).
Sideslip RMS deg four-wheel / bicycle per column, the clean bag's last.

    PYTHONPATH=.:scripts .venv/bin/python scripts/force_offset_table.py --plan \
        --cars ford_escort --lap-offset 325
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from accuracy_table import bag_for, config_values
from high_friction_table import MODELS, run_bag

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import LAPS, SCENARIOS
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS

SENSORS = (
    ("spec", 1000.0),
    ("fy_bias", 1000.0),
    ("force10x_bias", 1000.0),
    ("spec", 100.0),
    ("fy_bias", 100.0),
    ("derived", 100.0),
)
"""(noise preset, sensor rate Hz) of the bags of a run."""


def cell(bag: Path, name: str, car: str, noise: str, learning_time: float | None) -> tuple:
    """(four-wheel, bicycle) sideslip RMS deg and the four-wheel's last offsets (N).

    ``learning_time`` None: as the generic configuration ships it.
    """
    rms, offsets = [], np.full(4, np.nan)
    for model in MODELS:
        values = {
            **config_values(model, car, "after"),
            "wheel_force_delay": NOISE_PRESETS[noise].force_delay,
        }
        if learning_time is not None:
            values["lateral_force_offset_learning_time"] = learning_time
        result = replay_bag(bag, build_configuration(values))
        rms.append(score(result, LAPS[name]).rms_deg)
        if model == "four_wheel":
            learnt = result.estimates["lateral_force_offset"]
            offsets = learnt[np.isfinite(learnt[:, 0])][-1]
    return rms, offsets


def plan_cell(bag: Path, name: str, car: str, offsets: list[float] | None) -> list[float]:
    """(four-wheel, bicycle) sideslip RMS deg of one plan run, ``lateral_force_offsets`` set."""
    rms = []
    for model in MODELS:
        values = config_values(model, car, "after")
        if offsets is not None:
            values["lateral_force_offsets"] = offsets
        rms.append(score(replay_bag(bag, build_configuration(values)), SCENARIOS[name]).rms_deg)
    return rms


def plan_table(work: Path, cars: list[str], lap_offset: float) -> None:
    """Print the ``--plan`` table (module docstring)."""
    known = [float(v) for v in NOISE_PRESETS["fy_bias"].fy_bias]
    learnt = [lap_offset, 0.0, 0.0, 0.0]
    print(
        "| car | run | fy_bias, none set | set: the bag's own [N] | set: a lap's "
        f"{lap_offset:.0f} N | clean |"
    )
    print("|---|---|---|---|---|---|")
    for car in cars:
        for name in SCENARIOS:
            bag = bag_for(work, name, car, "fy_bias")
            cells = [
                plan_cell(bag, name, car, None),
                plan_cell(bag, name, car, known),
                plan_cell(bag, name, car, learnt),
                plan_cell(bag_for(work, name, car, "spec"), name, car, None),
            ]
            row = " | ".join(f"{a:.3f} / {b:.3f}" for a, b in cells)
            print(f"| {car} | {name} | {row} |", flush=True)


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, help="where the bags go (out/laps; --plan: out/plan)")
    ap.add_argument("--cars", nargs="+", default=["ford_escort", "bmw_320i", "vw_vanagon"])
    ap.add_argument("--runs", nargs="+", default=list(LAPS), choices=LAPS)
    ap.add_argument(
        "--learning-time", type=float, help="lateral_force_offset_learning_time of the 'on' column"
    )
    ap.add_argument(
        "--noises", nargs="+", default=sorted({n for n, _ in SENSORS}), help="bags of these presets"
    )
    ap.add_argument("--plan", action="store_true", help="the plan's short runs instead")
    ap.add_argument(
        "--lap-offset", type=float, default=325.0, help="--plan: the front-left Fy offset set, N"
    )
    args = ap.parse_args()
    args.work = args.work or Path("out/plan" if args.plan else "out/laps")
    args.work.mkdir(parents=True, exist_ok=True)
    if args.plan:
        plan_table(args.work, args.cars, args.lap_offset)
        return
    print(
        "| car | run | forces | off: 4w / bicycle | learnt: 4w / bicycle | offsets taken off [N] |"
    )
    print("|---|---|---|---|---|---|")
    for name in args.runs:
        for car in args.cars:
            for noise, rate in (s for s in SENSORS if s[0] in args.noises):
                bag = run_bag(args.work, name, LAPS[name].config, car, noise, rate)
                off, _ = cell(bag, name, car, noise, 0.0)
                on, learnt = cell(bag, name, car, noise, args.learning_time)
                print(
                    f"| {car} | {name} | {noise} {rate:.0f} Hz | {off[0]:.3f} / {off[1]:.3f} "
                    f"| {on[0]:.3f} / {on[1]:.3f} | {' '.join(str(round(v)) for v in learnt)} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
