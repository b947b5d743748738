"""Figure of a replay: estimate against truth, in the units of the report.

Panels (time axis from the first estimate):

- sideslip estimate and truth, deg, and its error; titles give the RMS error in deg
  and its ratio to the RMS of the truth (the score of always answering zero);
- the cornering stiffness of every tyre in N/rad (left axis; N/deg on the right axis
  for reading against tyre data sheets) with the plant's secant truth; titles give the
  relative RMS error;
- lateral acceleration in g: the IMU's linear_acceleration.y of any bag (measured,
  gravity included through roll), and the plant truth when the bag has it;
- road-wheel steer angles, deg, one line style per wheel;
- yaw rate, rad/s;
- NIS of every update with its two-sided 95 % chi-square band for the update's number
  of measurements, and its 200-update moving mean per degree of freedom with the band
  of that mean, [chi2.ppf(0.025, D) / D, chi2.ppf(0.975, D) / D], D = the window's dof.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import chi2  # noqa: E402

from vehicle_state_estimator.replay.metrics import accuracy, aligned  # noqa: E402
from vehicle_state_estimator.replay.run import ReplayResult  # noqa: E402
from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC, STIFFNESS_TOPICS  # noqa: E402

G = 9.81
"""Standard gravity for the a_y axis, m/s^2."""

NIS_WINDOW = 200
"""Updates in the NIS moving mean."""

STEER_STYLES = {
    "FL": {"color": "tab:blue", "linestyle": "-", "linewidth": 2.2},
    "FR": {"color": "tab:orange", "linestyle": "--", "linewidth": 1.4},
    "RL": {"color": "tab:green", "linestyle": ":", "linewidth": 2.0},
    "RR": {"color": "tab:red", "linestyle": "-.", "linewidth": 1.2},
}
"""Per wheel: colour and dash differ, so equal FL/FR (or zero rear) lines stay visible."""


def _fmt(value: float, digits: int = 3) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def nis_moving_band(nis: np.ndarray, dof: np.ndarray, window: int = NIS_WINDOW) -> tuple:
    """(mean NIS per dof over the last ``window`` updates, lower, upper) per update.

    sum(NIS) over the window ~ chi2(sum(dof)) for a consistent filter, so the mean per
    dof has the 95 % band [chi2.ppf(0.025, D) / D, chi2.ppf(0.975, D) / D], D = sum(dof).
    """
    ok = np.isfinite(nis) & (dof > 0)
    nis_sum = np.convolve(np.where(ok, nis, 0.0), np.ones(window), mode="full")[: nis.size]
    dof_sum = np.convolve(np.where(ok, dof, 0.0), np.ones(window), mode="full")[: nis.size]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(dof_sum > 0, nis_sum / dof_sum, np.nan)
        low = np.where(dof_sum > 0, chi2.ppf(0.025, dof_sum) / dof_sum, np.nan)
        high = np.where(dof_sum > 0, chi2.ppf(0.975, dof_sum) / dof_sum, np.nan)
    return mean, low, high


def plot_replay(result: ReplayResult, path: Path, title: str = "") -> None:
    """Draw ``result`` into the PNG ``path``."""
    est = result.estimates
    report = accuracy(est, result.truth)
    t0 = est["stamp"][0] if est["stamp"].size else 0.0
    tyres = [key.split("/", 1)[1] for key in est if key.startswith("stiffness/")]
    rows = 3 + (len(tyres) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(13, 2.6 * rows), sharex=True)
    t_est = est["stamp"] - t0

    ax = axes[0, 0]
    ax.plot(t_est, np.degrees(est["sideslip"]), label="estimate")
    has_truth = result.truth.has(SIDESLIP_TOPIC)
    if has_truth:
        t, v = result.truth.get(SIDESLIP_TOPIC)
        ax.plot(t - t0, np.degrees(v), "--", label="truth")
        ax.set_title(
            f"sideslip: RMS error {_fmt(report.get('sideslip_rms_deg'))} deg "
            f"(truth RMS {_fmt(report.get('sideslip_truth_rms_deg'))} deg, "
            f"ratio {_fmt(report.get('sideslip_rms_ratio'), 2)})",
            fontsize=9,
        )
    else:
        ax.set_title("sideslip (no truth in the bag)", fontsize=9)
    ax.set_ylabel("sideslip [deg]")
    ax.legend(loc="best", fontsize=8)
    ax = axes[0, 1]
    if has_truth:
        t, v = result.truth.get(SIDESLIP_TOPIC)
        ax.plot(t - t0, np.degrees(aligned(est["stamp"], est["sideslip"], t) - v))
        ax.set_title(
            f"sideslip error: max |error| {_fmt(report.get('sideslip_max_abs_deg'))} deg",
            fontsize=9,
        )
    else:
        ax.set_title("sideslip error (no truth in the bag)", fontsize=9)
        ax.text(0.5, 0.5, "no ground truth to score against", ha="center", va="center",
                transform=ax.transAxes, fontsize=9)  # fmt: skip
    ax.set_ylabel("sideslip error [deg]")

    stiffness_report = report.get("cornering_stiffness", {})
    for k, tyre in enumerate(tyres):
        ax = axes[1 + k // 2, k % 2]
        ax.plot(t_est, est[f"stiffness/{tyre}"], label="estimate")
        topic = STIFFNESS_TOPICS.get(tyre)
        if topic and result.truth.has(topic):
            t, v = result.truth.get(topic)
            ax.plot(t - t0, v, ".", markersize=2, label="truth (secant)")
        rel = stiffness_report.get(tyre, {}).get("relative_rms")
        suffix = f": relative RMS error {_fmt(rel, 2)}" if rel is not None else ""
        ax.set_title(f"cornering stiffness {tyre}{suffix}", fontsize=9)
        ax.set_ylabel("C [N/rad]")
        right = ax.secondary_yaxis("right", functions=(np.radians, np.degrees))
        right.set_ylabel("[N/deg]")
        ax.legend(loc="best", fontsize=8)

    base = 1 + (len(tyres) + 1) // 2
    ax = axes[base, 0]
    if result.imu_lateral_acceleration.size:
        ax.plot(
            result.imu_time - t0,
            result.imu_lateral_acceleration / G,
            linewidth=0.6,
            alpha=0.7,
            label="IMU linear_acceleration.y",
        )
    if result.lateral_acceleration.size:
        ax.plot(
            result.lateral_acceleration_time - t0,
            result.lateral_acceleration / G,
            "--",
            label="truth (plant)",
        )
    if result.imu_lateral_acceleration.size or result.lateral_acceleration.size:
        ax.legend(loc="best", fontsize=8)
    ax.set_ylabel("a_y [g]")
    ax = axes[base, 1]
    if result.steer.size:
        for i, name in enumerate(STEER_STYLES):
            ax.plot(
                result.steer_time - t0,
                np.degrees(result.steer[:, i]),
                label=name,
                **STEER_STYLES[name],
            )
        ax.legend(loc="best", fontsize=8, ncol=4)
    ax.set_ylabel("road-wheel steer [deg]")

    ax = axes[base + 1, 0]
    ax.plot(t_est, est["velocity"][:, 2], label="r estimate")
    ax.set_ylabel("yaw rate [rad/s]")
    ax = axes[base + 1, 1]
    nis, dof = est["nis"], est["nis_dof"].astype(float)
    ok = np.isfinite(nis) & (dof > 0)
    if ok.any():
        m = int(np.median(dof[ok]))
        ax.plot(t_est[ok], nis[ok] / dof[ok], ",", color="0.6", label="NIS / dof")
        ax.axhspan(
            chi2.ppf(0.025, m) / m,
            chi2.ppf(0.975, m) / m,
            color="0.85",
            alpha=0.5,
            label=f"95 % band, one update ({m} dof)",
        )
        mean, low, high = nis_moving_band(nis, dof)
        ax.plot(t_est, mean, color="tab:blue", label=f"mean of {NIS_WINDOW} updates")
        ax.fill_between(t_est, low, high, color="tab:blue", alpha=0.2, label="its 95 % band")
        inside = float(
            np.mean((nis[ok] >= chi2.ppf(0.025, dof[ok])) & (nis[ok] <= chi2.ppf(0.975, dof[ok])))
        )
        ax.set_title(f"NIS: {100 * inside:.0f} % of updates inside their 95 % band", fontsize=9)
        ax.set_yscale("log")
        ax.legend(loc="best", fontsize=7)
    ax.set_ylabel("NIS per dof")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or result.bag.name)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
