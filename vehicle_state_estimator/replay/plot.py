"""Figure of a replay: estimate against truth, like the study's figures.

Panels: sideslip (deg), the cornering stiffness of every tyre (N/deg on the plot
only; the package is N/rad everywhere else), lateral acceleration (g) and steer
angles (deg).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vehicle_state_estimator.replay.run import ReplayResult  # noqa: E402
from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC, STIFFNESS_TOPICS  # noqa: E402

G = 9.81


def plot_replay(result: ReplayResult, path: Path, title: str = "") -> None:
    """Draw ``result`` into the PNG ``path``."""
    est = result.estimates
    t0 = est["stamp"][0] if est["stamp"].size else 0.0
    tyres = [key.split("/", 1)[1] for key in est if key.startswith("stiffness/")]
    rows = 3 + (len(tyres) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(12, 2.4 * rows), sharex=True)
    ax = axes[0, 0]
    ax.plot(est["stamp"] - t0, np.degrees(est["sideslip"]), label="estimate")
    if result.truth.has(SIDESLIP_TOPIC):
        t, v = result.truth.get(SIDESLIP_TOPIC)
        ax.plot(t - t0, np.degrees(v), "--", label="truth")
    ax.set_ylabel("sideslip [deg]")
    ax.legend(loc="best", fontsize=8)
    ax = axes[0, 1]
    if result.truth.has(SIDESLIP_TOPIC):
        t, v = result.truth.get(SIDESLIP_TOPIC)
        from vehicle_state_estimator.replay.metrics import aligned

        ax.plot(t - t0, np.degrees(aligned(est["stamp"], est["sideslip"], t) - v))
    ax.set_ylabel("sideslip error [deg]")
    for k, tyre in enumerate(tyres):
        ax = axes[1 + k // 2, k % 2]
        ax.plot(est["stamp"] - t0, np.radians(est[f"stiffness/{tyre}"]), label="estimate")
        topic = STIFFNESS_TOPICS.get(tyre)
        if topic and result.truth.has(topic):
            t, v = result.truth.get(topic)
            ax.plot(t - t0, np.radians(v), ".", markersize=2, label="truth (secant)")
        ax.set_ylabel(f"C {tyre} [N/deg]")
        ax.legend(loc="best", fontsize=8)
    base = 1 + (len(tyres) + 1) // 2
    ax = axes[base, 0]
    if result.lateral_acceleration.size:
        ax.plot(result.lateral_acceleration_time - t0, result.lateral_acceleration / G)
    ax.set_ylabel("a_y [g]")
    ax = axes[base, 1]
    if result.steer.size:
        for i, name in enumerate(("FL", "FR", "RL", "RR")):
            ax.plot(result.steer_time - t0, np.degrees(result.steer[:, i]), label=name)
        ax.legend(loc="best", fontsize=8, ncol=4)
    ax.set_ylabel("steer [deg]")
    ax = axes[base + 1, 0]
    ax.plot(est["stamp"] - t0, est["velocity"][:, 2], label="r estimate")
    ax.set_ylabel("yaw rate [rad/s]")
    ax = axes[base + 1, 1]
    ax.plot(est["stamp"] - t0, est["nis"], ",")
    ax.set_ylabel("NIS")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or result.bag.name)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
