"""The ``wheel_force_delay`` table of docs/accuracy.md: derived forces, delay 0 vs measured.

For each car, sensor rate and manoeuvre (lane change, sine, step steer, circle of the
test plan, ``simulation.accuracy_suite``) a bag with forces derived from the low-passed
IMU (``vse-simulate --noise derived``) is simulated into ``--work``, the forces' lag is
measured from it (``log_checks.force_lag``, no truth) and both generic configurations
(plus the car's vehicle block) are replayed with ``wheel_force_delay`` 0 and with
``--delay`` (default: the derivation filter's documented group delay, 22.5 ms).
Prints one markdown row per run: sideslip RMS deg (ratio to the truth's RMS),
four-wheel / bicycle.

    PYTHONPATH=.:scripts .venv/bin/python scripts/force_delay_table.py --cars bmw_320i vw_vanagon \
        --rates 100 1000 --seed 907
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from accuracy_table import config_values

from vehicle_state_estimator.parameters import Configuration, build_configuration
from vehicle_state_estimator.replay.arrays import decode_bag, force_lag_of
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS, scenario_config
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure

MODELS = ("four_wheel", "bicycle")
FILTER_DELAY = NOISE_PRESETS["derived"].force_delay


def bag_of(work: Path, scenario: str, car: str, rate: float, seed: int) -> Path:
    """The derived-force bag of one run (simulated on first use)."""
    path = work / f"{scenario}_{car}_{int(rate)}_{seed}_derived.mcap"
    if not path.exists():
        result = simulate(replace(scenario_config(scenario, car, seed), rate_hz=rate))
        write_bag(result, measure(result, seed, NOISE_PRESETS["derived"]), path)
    return path


def configuration(model: str, car: str, delay: float) -> Configuration:
    """The generic configuration of ``model`` with ``car``'s vehicle block and ``delay``."""
    return build_configuration({**config_values(model, car, "after"), "wheel_force_delay": delay})


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/force_delay"))
    ap.add_argument("--cars", nargs="+", default=["bmw_320i", "vw_vanagon"])
    ap.add_argument("--rates", nargs="+", type=float, default=[100.0, 1000.0])
    ap.add_argument("--seed", type=int, default=907)
    ap.add_argument("--scenarios", nargs="+", default=["dlc", "sine", "step", "circle"])
    ap.add_argument("--delay", type=float, default=round(FILTER_DELAY, 4))
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    print("| car | rate Hz | manoeuvre | measured lag ms | delay 0 | delay set |")
    print("|---|---|---|---|---|---|")
    for car in args.cars:
        for rate in args.rates:
            for name in args.scenarios:
                bag = bag_of(args.work, name, car, rate, args.seed)
                base = configuration("bicycle", car, 0.0)
                lag = force_lag_of(decode_bag(bag, base), base)
                measured = f"{1e3 * lag.lag_s:.1f}" if lag.determined else "-"
                cells = []
                for delay in (0.0, args.delay):
                    runs = [
                        score(replay_bag(bag, configuration(m, car, delay)), SCENARIOS[name])
                        for m in MODELS
                    ]
                    cells.append(" / ".join(f"{s.rms_deg:.3f} ({s.ratio:.2f})" for s in runs))
                print(f"| {car} | {rate:g} | {name} | {measured} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
