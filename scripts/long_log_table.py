r"""A four-minute race log: whether the estimate holds over minutes (docs/accuracy.md, Laps).

The accuracy issue's real log lasts 550 s; the laps of ``simulation.accuracy_suite.LAPS``
last 60-80 s. Here ``race_lap`` is driven ``--laps`` times in a row (``laps``,
``duration`` 60 s a lap) with every sensor at 100 Hz, once with forces derived from
the IMU (``derived``, replayed with their delay) and once with bearing forces
(``spec``), and replayed with both generic configurations plus the car's vehicle
block (the tuning car at the tuning seed, the others at the test seed). Prints one
markdown row per car, forces and model: sideslip RMS deg over the whole log and per
minute, and the worst tyre's stiffness relative RMS with [min..max] of estimate /
truth (a clamp would show as ~0.09 or ~3.6).

    PYTHONPATH=.:scripts .venv/bin/python scripts/long_log_table.py \
        --cars ford_escort bmw_320i vw_vanagon
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from accuracy_table import config_values
from high_friction_table import MODELS

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.metrics import aligned
from vehicle_state_estimator.replay.run import ReplayResult, replay_bag
from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC
from vehicle_state_estimator.simulation.accuracy_suite import (
    LAPS,
    TEST_SEED,
    TUNING_CAR,
    TUNING_SEED,
)
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure

RUN = "race_lap"
LAP_TIME = 60.0
"""Seconds of log per lap (``race_lap``'s duration)."""
FORCES = ("derived", "spec")


def minute_rms(result: ReplayResult, minutes: int) -> list[float]:
    """Sideslip RMS deg of each minute of ``result`` against its truth."""
    t, beta = result.truth.get(SIDESLIP_TOPIC)
    err = np.degrees(aligned(result.estimates["stamp"], result.estimates["sideslip"], t) - beta)
    rms = []
    for k in range(minutes):
        sel = (t - t[0] >= 60.0 * k) & (t - t[0] < 60.0 * (k + 1)) & np.isfinite(err)
        rms.append(float(np.sqrt(np.mean(err[sel] ** 2))))
    return rms


def bag_of(work: Path, car: str, laps: int, noise: str) -> Path:
    """The bag of ``car``'s ``laps``-lap log with ``noise`` (simulated on first use)."""
    seed = TUNING_SEED if car == TUNING_CAR else TEST_SEED
    path = work / f"{RUN}_{car}_{seed}_x{laps}_{noise}_100.mcap"
    if not path.exists():
        config = replace(
            LAPS[RUN].config, vehicle=car, seed=seed, rate_hz=100.0, laps=laps,
            duration=LAP_TIME * laps,
        )  # fmt: skip
        result = simulate(config)
        for name in FORCES:
            other = work / f"{RUN}_{car}_{seed}_x{laps}_{name}_100.mcap"
            write_bag(result, measure(result, seed, NOISE_PRESETS[name]), other)
    return path


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/long_log"))
    ap.add_argument("--cars", nargs="+", default=["ford_escort", "bmw_320i", "vw_vanagon"])
    ap.add_argument("--laps", type=int, default=4)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    header = " | ".join(f"min {k + 1}" for k in range(args.laps))
    print(f"| car | forces | model | whole log | {header} | stiffness rel. RMS |")
    print("|---|---|---|---|" + "---|" * args.laps + "---|")
    for car in args.cars:
        for noise in FORCES:
            bag = bag_of(args.work, car, args.laps, noise)
            for model in MODELS:
                values = {
                    **config_values(model, car, "after"),
                    "wheel_force_delay": NOISE_PRESETS[noise].force_delay,
                }
                result = replay_bag(bag, build_configuration(values))
                s = score(result, LAPS[RUN])
                minutes = " | ".join(f"{v:.3f}" for v in minute_rms(result, args.laps))
                print(
                    f"| {car} | {noise} 100 Hz | {model} | {s.rms_deg:.3f} | {minutes} | "
                    f"{s.stiffness_rel_rms:.2f} [{s.stiffness_ratio_min:.2f}.."
                    f"{s.stiffness_ratio_max:.2f}] |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
