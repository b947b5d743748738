"""The accuracy tables of docs/accuracy.md: every car, manoeuvre, noise and filter.

Simulates the test plan (``vehicle_state_estimator.simulation.accuracy_suite``) for
the three cars at the test seed (the tuning car at its own tuning seed), writes the
bags under ``--work`` (reused when present), replays each with

- "before": the previous BMW configuration (the study's model, stiffness random walk x10,
  yaw-rate noise x0.1, no adaptation), and
- "after": the generic configuration (config/four_wheel.yaml, config/bicycle.yaml),

each with the car's vehicle block, no velocity sensor, and prints the markdown
tables; ``--json`` keeps every figure, ``--plot`` draws a steady phase before/after.

    python scripts/accuracy_table.py --work out/accuracy --json out/accuracy.json \
        --plot docs/accuracy_step_vw_vanagon.png
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, fields, replace
from pathlib import Path

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import (
    CARS,
    SCENARIOS,
    TEST_SEED,
    TUNING_CAR,
    TUNING_SEED,
    scenario_config,
)
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.scoring import Score, score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

ROOT = Path(__file__).resolve().parents[1]
GENERIC = {"four_wheel": ROOT / "config/four_wheel.yaml", "bicycle": ROOT / "config/bicycle.yaml"}
BEFORE = {
    "four_wheel": {
        "model": "four_wheel",
        "process_noise": [5.55e-5, 1e-13, 1.53e-6, *[1e-4] * 4, *[8.53e5] * 4],
    },
    "bicycle": {"model": "bicycle", "process_noise": [1e-12, 1.53e-7, 1.5e6, 1.1e6]},
}
"""The shipped BMW configurations before the accuracy work (model + tuned Q)."""


def vehicle_block(car: str) -> dict[str, float]:
    """The ``vehicle.*`` values of ``car`` (commonroad rigid-body parameters)."""
    return estimator_parameters(car).parameter_values()


def config_values(model: str, car: str, which: str) -> dict[str, object]:
    """Parameter values of ``which`` ("before"/"after") for ``model`` on ``car``."""
    if which == "after":
        return {**load_yaml(GENERIC[model]), **vehicle_block(car)}
    return {**BEFORE[model], **vehicle_block(car)}


def bag_for(
    work: Path,
    scenario: str,
    car: str,
    noise: str,
    camber_thrust: bool = True,
    force_rate_hz: float = 0.0,
) -> Path:
    """The bag of one run (simulated and written on first use).

    ``camber_thrust`` False: the diagnostic plant without camber terms
    (``SimulationConfig.camber_thrust``; its bags are named ``*_no_camber.mcap``).
    ``force_rate_hz``: the wheel forces at this rate (``SimulationConfig.force_rate_hz``,
    0 = the sensors'; named ``*_forces<rate>hz.mcap``).
    """
    seed = TUNING_SEED if car == TUNING_CAR else TEST_SEED
    tag = "" if camber_thrust else "_no_camber"
    tag += f"_forces{force_rate_hz:.0f}hz" if force_rate_hz else ""
    path = work / f"{scenario}_{car}_{seed}_{noise}{tag}.mcap"
    if not path.exists():
        config = replace(
            scenario_config(scenario, car, seed),
            camber_thrust=camber_thrust,
            force_rate_hz=force_rate_hz,
        )
        result = simulate(config)
        write_bag(result, measure(result, seed, NOISE_PRESETS[noise]), path)
    return path


def plan_parser(doc: str | None, work: Path) -> argparse.ArgumentParser:
    """The options of a script over the test plan.

    --work (default ``work``), --json, --cars, --noises, --scenarios.
    """
    ap = argparse.ArgumentParser(description=(doc or "").splitlines()[0])
    ap.add_argument("--work", type=Path, default=work)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--cars", nargs="*", default=list(CARS))
    # the documented plan: the derived-force preset is scored on request (--noises derived)
    ap.add_argument("--noises", nargs="*", default=["spec", "force10x_bias"], choices=NOISE_PRESETS)
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    return ap


_SCORE_FIELDS = tuple(f.name for f in fields(Score))


def _f(v: float, digits: int = 3) -> str:
    return "-" if not math.isfinite(v) else f"{v:.{digits}f}"


def main() -> None:
    """Entry point (module docstring)."""
    ap = plan_parser(__doc__, Path("out/accuracy"))
    ap.add_argument("--plot", type=Path)
    ap.add_argument(
        "--which",
        nargs="*",
        default=["before", "after"],
        choices=["before", "after"],
        help="configurations to replay (a skipped one scores NaN)",
    )
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    rows = []
    for noise in args.noises:
        for car in args.cars:
            for name in args.scenarios:
                scenario = SCENARIOS[name]
                bag = bag_for(args.work, name, car, noise)
                for model in ("four_wheel", "bicycle"):
                    entry = {"noise": noise, "car": car, "scenario": name, "model": model}
                    for which in ("before", "after"):
                        if which not in args.which:
                            entry[which] = dict.fromkeys(_SCORE_FIELDS, math.nan)
                            continue
                        config = build_configuration(config_values(model, car, which))
                        entry[which] = asdict(score(replay_bag(bag, config), scenario))
                    rows.append(entry)
                    b, a = entry["before"], entry["after"]
                    print(
                        f"{noise} {car} {name} {model}: {_f(b['rms_deg'])} -> {_f(a['rms_deg'])}",
                        flush=True,
                    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))
    print(markdown(rows))
    if args.plot:
        plot_steady(args.work, args.plot)


def markdown(rows: list[dict]) -> str:
    """The per car / manoeuvre / noise table: sideslip RMS (ratio), steady RMS, stiffness."""
    lines = [
        "| noise | car | manoeuvre | filter | RMS deg (ratio) before -> after "
        "| steady RMS deg (ratio) before -> after | stiffness rel. RMS before -> after "
        "| stiffness drift after | stiffness est/truth min..max after |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        b, a = r["before"], r["after"]
        car = f"{r['car']} (tuning)" if r["car"] == TUNING_CAR else r["car"]
        lines.append(
            f"| {r['noise']} | {car} | {r['scenario']} | {r['model']} "
            f"| {_f(b['rms_deg'])} ({_f(b['ratio'], 2)}) -> "
            f"{_f(a['rms_deg'])} ({_f(a['ratio'], 2)}) "
            f"| {_f(b['steady_rms_deg'])} ({_f(b['steady_ratio'], 2)}) -> "
            f"{_f(a['steady_rms_deg'])} ({_f(a['steady_ratio'], 2)}) "
            f"| {_f(b['stiffness_rel_rms'], 2)} -> {_f(a['stiffness_rel_rms'], 2)} "
            f"| {_f(a['stiffness_drift'], 2)} "
            f"| {_f(a['stiffness_ratio_min'], 2)}..{_f(a['stiffness_ratio_max'], 2)} |"
        )
    return "\n".join(lines)


def plot_steady(work: Path, output: Path, car: str = "vw_vanagon", scenario: str = "step") -> None:
    """Sideslip truth and both configurations' estimates over a step steer (four-wheel)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC

    bag = bag_for(work, scenario, car, "spec")
    fig, ax = plt.subplots(figsize=(8, 4))
    truth_drawn = False
    for which, style in (("before", "r-"), ("after", "b-")):
        result = replay_bag(bag, build_configuration(config_values("four_wheel", car, which)))
        est = result.estimates
        t0 = est["stamp"][0]
        if not truth_drawn:
            t, beta = result.truth.get(SIDESLIP_TOPIC)
            ax.plot(t - t0, np.degrees(beta), "k-", lw=2, label="truth")
            truth_drawn = True
        ax.plot(est["stamp"] - t0, np.degrees(est["sideslip"]), style, lw=1, label=which)
    steady = SCENARIOS[scenario].steady_from
    ax.axvspan(steady, float(est["stamp"][-1] - t0), color="0.9", label="steady phase")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("sideslip [deg]")
    ax.set_title(f"{car}, step steer 1 deg at 100 km/h, four-wheel filter, published-R noise")
    ax.legend()
    fig.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=80)


if __name__ == "__main__":
    main()
