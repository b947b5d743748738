r"""The "Laps" table of docs/accuracy.md: a minute or more of corners, brakes and straights.

For each car and run of ``simulation.accuracy_suite.LAPS`` three bags are simulated
into ``--work``: forces derived from the IMU at 100 Hz (replayed with
``wheel_force_delay`` = the derivation filter's group delay, as ``vse-replay``
measures it), and bearing forces (the published R) at 100 Hz and at 1 kHz. Each is
replayed with both generic configurations plus the car's vehicle block (prior
``vehicle.tyre_friction`` 1.0, the default). Prints one markdown row per run and bag:
sideslip RMS deg (ratio to the truth's RMS), four-wheel / bicycle, and the worst
tyre's published stiffness against the plant's secant where |alpha| >= 0.25 deg.

    PYTHONPATH=.:scripts .venv/bin/python scripts/lap_table.py \
        --cars ford_escort bmw_320i vw_vanagon
"""

from __future__ import annotations

import argparse
from pathlib import Path

from accuracy_table import config_values
from high_friction_table import MODELS, SENSORS, run_bag

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import LAPS
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS


def lap_bag(work: Path, name: str, car: str, noise: str, rate: float) -> Path:
    """The bag of one lap (simulated on first use)."""
    return run_bag(work, name, LAPS[name].config, car, noise, rate)


def cell(bag: Path, name: str, car: str, noise: str) -> str:
    """'4w / bicycle' sideslip RMS (ratio), then the stiffness errors."""
    rms, stiff = [], []
    delay = NOISE_PRESETS[noise].force_delay
    for model in MODELS:
        values = {**config_values(model, car, "after"), "wheel_force_delay": delay}
        s = score(replay_bag(bag, build_configuration(values)), LAPS[name])
        rms.append(f"{s.rms_deg:.3f} ({s.ratio:.2f})")
        lo, hi = s.stiffness_ratio_min, s.stiffness_ratio_max
        stiff.append(f"{s.stiffness_rel_rms:.2f} [{lo:.2f}..{hi:.2f}]")
    return f"{' / '.join(rms)} | {' / '.join(stiff)}"


def main() -> None:
    """Entry point (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("out/laps"))
    ap.add_argument("--cars", nargs="+", default=["ford_escort", "bmw_320i", "vw_vanagon"])
    ap.add_argument("--runs", nargs="+", default=list(LAPS), choices=LAPS)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    print("| car | run | forces | sideslip [deg] (ratio) 4w / bicycle | stiffness rel. RMS |")
    print("|---|---|---|---|---|")
    for name in args.runs:
        for car in args.cars:
            for noise, rate in SENSORS:
                bag = lap_bag(args.work, name, car, noise, rate)
                label = f"{'derived' if noise == 'derived' else 'bearings'} {int(rate)} Hz"
                row = cell(bag, name, car, noise)
                print(f"| {car} | {name} | {label} | {row} |", flush=True)


if __name__ == "__main__":
    main()
