"""``vse-make-sample-bags``: regenerate the sample bags in ``bags/`` and their README.

Every bag comes from one entry of ``SUITE`` (fixed seeds), so running::

    vse-make-sample-bags --output-dir bags

reproduces the files bit for bit (the MCAP writer embeds no wall-clock time or
random ids; ``test_simulation_suite.py`` checks it on a short run).

``--find-mu05-speed`` re-runs the search that chose the speed of the mu = 0.5
double lane change: the fastest whole km/h at which the same driver as the dry
runs completes the course with the car under control (``CONTROLLABLE`` below).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vehicle_state_estimator import cli_help
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.cli import summary
from vehicle_state_estimator.simulation.plant import SimulationDivergedError
from vehicle_state_estimator.simulation.runner import SimulationConfig, SimulationResult, simulate
from vehicle_state_estimator.simulation.sensors import measure

SIZE_BUDGET = 25 * 1024 * 1024
"""The whole of ``bags/`` must stay below this, bytes."""

DLC_PREVIEW_75 = 0.46
DLC_PREVIEW_80 = 0.49
SINE_AMPLITUDE_DEG = 2.55
MU05_SPEED_KMH = 64.0
"""Result of ``find_mu05_speed()`` (BMW 320i, preview 0.49 s)."""


@dataclass(frozen=True)
class SampleBag:
    """One bag of the suite: file stem and run configuration."""

    name: str
    config: SimulationConfig


BASE = SimulationConfig(vehicle="bmw_320i", rate_hz=1000.0, truth_rate_hz=100.0)

SUITE: tuple[SampleBag, ...] = (
    SampleBag(
        "sine_80kmh",
        replace(BASE, maneuver="sine", speed_kmh=80.0, amplitude_deg=SINE_AMPLITUDE_DEG,
                frequency_hz=0.5, cycles=3.0, duration=8.0, seed=101),
    ),
    SampleBag(
        "dlc_75kmh",
        replace(BASE, maneuver="dlc", speed_kmh=75.0, preview_time=DLC_PREVIEW_75,
                duration=7.5, seed=102),
    ),
    SampleBag(
        "dlc_80kmh",
        replace(BASE, maneuver="dlc", speed_kmh=80.0, preview_time=DLC_PREVIEW_80,
                duration=7.0, seed=103),
    ),
    SampleBag(
        f"dlc_mu05_{MU05_SPEED_KMH:.0f}kmh",
        replace(BASE, maneuver="dlc", speed_kmh=MU05_SPEED_KMH, mu=0.5,
                preview_time=DLC_PREVIEW_80, duration=9.0, seed=104),
    ),
    SampleBag(
        "circle_r100_90kmh",
        replace(BASE, maneuver="circle", speed_kmh=90.0, radius=100.0, duration=10.0, seed=105),
    ),
    SampleBag(
        "circle_r100_95kmh",
        replace(BASE, maneuver="circle", speed_kmh=95.0, radius=100.0, duration=10.0, seed=106),
    ),
)  # fmt: skip


def controllable(result: SimulationResult) -> bool:
    """CONTROLLABLE: peak |beta| <= 5 deg, path error <= 0.5 m, |r| < 0.05 rad/s in the last 1 s."""
    last = result.t >= result.t[-1] - 1.0
    return bool(
        np.max(np.abs(result.sideslip)) <= math.radians(5.0)
        and np.nanmax(np.abs(result.path_error)) <= 0.5
        and np.max(np.abs(result.yaw_rate[last])) < 0.05
    )


def find_mu05_speed(start_kmh: float = 55.0, stop_kmh: float = 80.0) -> float:
    """Return the fastest whole km/h in [start, stop] whose mu=0.5 DLC is controllable.

    Scans upwards and stops at the first failure (divergence or not ``controllable``).
    """
    best = float("nan")
    base = next(b.config for b in SUITE if b.config.mu == 0.5)
    speed = start_kmh
    while speed <= stop_kmh:
        try:
            ok = controllable(simulate(replace(base, speed_kmh=speed)))
        except SimulationDivergedError:
            ok = False
        print(f"mu 0.5 DLC {speed:.0f} km/h: {'controllable' if ok else 'NOT controllable'}")
        if not ok:
            break
        best = speed
        speed += 1.0
    return best


def _readme(rows: list[tuple[SampleBag, dict[str, float], int]], total: int) -> str:
    lines = [
        "# Sample bags",
        "",
        "Simulated with the commonroad multibody model (`vehiclemodels.vehicle_dynamics_mb`,",
        "29 states, Pacejka tyres; BMW 320i = `parameters_vehicle2`) by",
        "`vehicle_state_estimator/simulation/` (full description in its `__init__.py`).",
        "Each run first drives 2 s straight (not recorded: `init_mb` is not an equilibrium).",
        "",
        "Each bag is ONE MCAP file (zstd chunks, `ros2msg` schemas, CDR). Open it with",
        "`rosbags.rosbag2.Reader('bags/sine_80kmh.mcap')` (or `rosbags.highlevel.AnyReader`),",
        "`mcap.reader.make_reader(open(path, 'rb'))`, or `ros2 bag play bags/sine_80kmh.mcap`.",
        "Stamps = log times = sample times, starting at 1700000000 s (Unix epoch).",
        "",
        "Topics (REP-103, SI, wheel order FL FR RL RR):",
        "",
        "- 1 kHz sensors with white noise: `/imu/data` (Imu; gyro sigma sqrt(1e-3) rad/s,",
        "  accelerometer 0.05 m/s^2, specific force incl. gravity in the rolled body frame),",
        "  `/vehicle/twist` (wheel-speed odometer Vx, sigma sqrt(1e-3) m/s),",
        "  `/wheel_forces/<wheel>` (WrenchStamped, wheel-frame Fx Fy Fz, sigma 79.66 N),",
        "  `/steering/joint_states` (`<wheel>_steer`, sigma 1e-4 rad),",
        "  `/vehicle/velocity_sensor` (Vx, Vy at the CoG, sigma 0.02 m/s);",
        "- 100 Hz ground truth: `/ground_truth/sideslip_angle`, `/ground_truth/twist`,",
        "  `/ground_truth/lateral_acceleration`, `/ground_truth/cornering_stiffness/<tyre>`",
        "  (secant Fy/alpha, NaN for |alpha| < 0.25 deg) and",
        "  `/ground_truth/instantaneous_cornering_stiffness/<tyre>` (dFy/dalpha), tyre in",
        "  front_left, front_right, rear_left, rear_right, front, rear.",
        "",
        "Regenerate all of them (bit for bit):",
        "",
        "    vse-make-sample-bags --output-dir bags",
        "",
        "| bag | manoeuvre | speed (km/h) | mu | duration (s) | seed | peak ay (g) "
        "| peak abs beta (deg) | min Fz (N) | size (MB) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for bag, s, size in rows:
        c = bag.config
        if c.maneuver == "sine":
            what = (
                f"sine steer {c.amplitude_deg:g} deg road wheel, {c.frequency_hz:g} Hz, "
                f"{c.cycles:g} periods"
            )
        elif c.maneuver == "dlc":
            what = f"ISO 3888-1 double lane change, pure-pursuit preview {c.preview_time:g} s"
        elif c.maneuver == "circle":
            what = f"steady circle R = {c.radius:g} m (yaw-rate ramp 3 s, then held)"
        else:
            what = f"step steer {c.amplitude_deg:g} deg"
        lines.append(
            f"| `{bag.name}.mcap` | {what} | {c.speed_kmh:g} | {c.mu:g} | {c.duration:g} | "
            f"{c.seed} | {s['peak_ay_g']:.3f} | {s['peak_beta_deg']:.2f} | {s['min_fz_n']:.0f} | "
            f"{size / 1e6:.2f} |"
        )
    lines += [
        "",
        f"Total: {total / 1e6:.2f} MB (budget {SIZE_BUDGET / 1024 / 1024:.0f} MiB).",
        "",
        "Each bag also holds a metadata record `vse_simulation` with its full configuration.",
        "The same runs one by one (`vse-simulate`):",
        "",
    ]
    for bag, _, _ in rows:
        lines.append(f"    {command_line(bag)}")
    lines.append("")
    lines.append(
        "The mu = 0.5 speed is the fastest whole km/h at which the dry-road DLC driver keeps"
        " the car controllable (peak |beta| <= 5 deg, path error <= 0.5 m, |r| < 0.05 rad/s"
        " over the last second); re-run the search with `vse-make-sample-bags --find-mu05-speed`."
    )
    lines.append("")
    return "\n".join(lines)


def command_line(bag: SampleBag) -> str:
    """Return the ``vse-simulate`` command that writes ``bag``."""
    c = bag.config
    parts = [
        "vse-simulate",
        f"--maneuver {c.maneuver}",
        f"--speed-kmh {c.speed_kmh:g}",
        f"--mu {c.mu:g}",
        f"--vehicle {c.vehicle}",
        f"--duration {c.duration:g}",
        f"--rate-hz {c.rate_hz:g}",
        f"--truth-rate-hz {c.truth_rate_hz:g}",
        f"--seed {c.seed}",
    ]
    if c.maneuver in {"sine", "step"}:
        parts.append(f"--amplitude-deg {c.amplitude_deg:g}")
    if c.maneuver == "sine":
        parts += [f"--frequency-hz {c.frequency_hz:g}", f"--cycles {c.cycles:g}"]
    if c.maneuver == "dlc":
        parts.append(f"--preview-time {c.preview_time:g}")
    if c.maneuver == "circle":
        parts.append(f"--radius {c.radius:g}")
    parts.append(f"--output bags/{bag.name}.mcap")
    return " ".join(parts)


def make_suite(output_dir: Path, names: Sequence[str] | None = None) -> int:
    """Write the bags of ``SUITE`` (or only ``names``) and ``README.md``; return total bytes."""
    output_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for bag in SUITE:
        if names and bag.name not in names:
            continue
        result = simulate(bag.config)
        path = write_bag(result, measure(result, bag.config.seed), output_dir / f"{bag.name}.mcap")
        s = summary(result)
        rows.append((bag, s, path.stat().st_size))
        print(
            f"{path}: {path.stat().st_size / 1e6:.2f} MB, peak ay {s['peak_ay_g']:.3f} g, "
            f"peak |beta| {s['peak_beta_deg']:.2f} deg, min Fz {s['min_fz_n']:.0f} N",
            flush=True,
        )
    total = sum(size for _, _, size in rows)
    if not names:
        (output_dir / "README.md").write_text(_readme(rows, total))
    return total


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vse-make-sample-bags``."""
    ap = cli_help.parser("vse-make-sample-bags", __doc__.splitlines()[0])
    ap.add_argument(
        "--output-dir", type=Path, default=Path("bags"), help="directory of the bags and README"
    )
    ap.add_argument("--only", nargs="*", help="bag names to (re)write; README is not touched")
    ap.add_argument("--find-mu05-speed", action="store_true", help="re-run the mu=0.5 speed search")
    args = ap.parse_args(argv)
    if args.find_mu05_speed:
        print(f"fastest controllable mu 0.5 DLC speed: {find_mu05_speed():.0f} km/h")
        return 0
    total = make_suite(args.output_dir, args.only)
    print(f"total {total / 1e6:.2f} MB")
    if total >= SIZE_BUDGET:
        print("error: the suite exceeds its size budget", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
