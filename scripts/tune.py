"""Tune Q/R of a configuration on bags that are NOT the test bags, then report.

The sample bags in ``bags/`` are what the accuracy tests score, so tuning on them
would grade the filter on its own training data. This script simulates a tuning
set with the same manoeuvres at other seeds and slightly other speeds
(``tuning_suite``), replays every candidate of a small grid of process-noise
scalings over it, and ranks the candidates by their worst sideslip RMS ratio
(estimate error RMS / truth RMS) over the bags. The chosen values are copied by
hand into ``scripts/write_configs.py`` (TUNING), and the README records them.

    python scripts/tune.py --params config/bmw_320i.yaml --out out/tuning_four_wheel.json
"""

from __future__ import annotations

import argparse
import itertools
import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.sample_suite import SUITE
from vehicle_state_estimator.simulation.sensors import measure

SPEED_OFFSET_KMH = {"sine_80kmh": -4.0, "dlc_75kmh": 2.0, "dlc_80kmh": -2.0}


def tuning_suite(directory: Path) -> list[Path]:
    """Simulate (once) the tuning bags: SUITE's lane changes and sine at other seeds/speeds."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for bag in SUITE:
        if bag.config.maneuver == "circle":
            continue
        config = replace(
            bag.config,
            seed=bag.config.seed + 1000,
            speed_kmh=bag.config.speed_kmh + SPEED_OFFSET_KMH.get(bag.name, 0.0),
        )
        path = directory / f"tune_{bag.name}.mcap"
        if not path.exists():
            result = simulate(config)
            write_bag(result, measure(result, config.seed), path)
        paths.append(path)
    return paths


def _score(args: tuple[dict[str, Any], list[Path]]) -> dict[str, Any]:
    values, bags = args
    config = build_configuration(values)
    per_bag = {}
    for bag in bags:
        report = replay_bag(bag, config).report()
        per_bag[bag.name] = {
            "ratio": report["sideslip_rms_ratio"],
            "rms_deg": report["sideslip_rms_deg"],
            "stiffness": {t: v["relative_rms"] for t, v in report["cornering_stiffness"].items()},
        }
    worst = max(v["ratio"] for v in per_bag.values())
    return {"worst_ratio": worst, "bags": per_bag}


def main() -> None:
    """Grid over scalings of the Vy/beta, yaw-rate, Fy and stiffness process noise."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--params", type=Path, required=True)
    parser.add_argument("--bags-dir", type=Path, default=Path("out/tuning_bags"))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    base = load_yaml(args.params)
    bags = tuning_suite(args.bags_dir)
    q0 = np.array(base["process_noise"], dtype=float)
    four_wheel = base["model"] == "four_wheel"
    # Scalings of: the sideslip state (Vy / beta), the stiffness states, (four-wheel) Fy states.
    grid_slip = [1.0, 1e4, 1e6, 1e7]
    grid_stiff = [1.0, 10.0, 100.0]
    grid_fy = [1.0, 1e4] if four_wheel else [1.0]
    candidates = []
    for s_slip, s_stiff, s_fy in itertools.product(grid_slip, grid_stiff, grid_fy):
        q = q0.copy()
        if four_wheel:
            q[1] *= s_slip
            q[3:7] *= s_fy
            q[7:11] *= s_stiff
        else:
            q[0] *= s_slip
            q[2:4] *= s_stiff
        candidates.append(({**base, "process_noise": [float(v) for v in q]}, bags))
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        scores = list(pool.map(_score, candidates))
    rows = []
    for (values, _), score in zip(candidates, scores, strict=True):
        rows.append({"process_noise": values["process_noise"], **score})
    rows.sort(key=lambda row: row["worst_ratio"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    for row in rows[:8]:
        ratios = ", ".join(f"{k}: {v['ratio']:.3f}" for k, v in row["bags"].items())
        print(f"worst {row['worst_ratio']:.3f}  q={row['process_noise']}  [{ratios}]")


if __name__ == "__main__":
    main()
