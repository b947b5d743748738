"""Golden outputs of the estimator: every sample bag, both models, with and without velocity.

Runs the replay path of ``vse-replay`` (``replay.run.replay_bag``: bag reader, message
adapters, step assembler, ``Estimator`` with the default numba backend) over every
``bags/*.mcap`` with the FROZEN parameter files ``test/golden/bmw_320i.yaml`` (four-wheel)
and ``test/golden/bmw_320i_bicycle.yaml`` (bicycle), each with ``measure_velocity`` false
and true, and keeps every numeric field of ``Estimate``: every 20th estimate plus the last one of
the stamp, sideslip and variance, velocity, cornering stiffness and variances, state,
covariance diagonal, NIS and its degrees of freedom and the health flags; every 200th
estimate plus the last one of the velocity covariance and the full covariance (its
upper triangle: the estimator's is exactly symmetric; the max |P - P^T| is kept too).
The second stride keeps the archives under 3 MB (the 11x11 covariance is most of it).

The data in ``test/golden/*.npz`` was produced by the code of commit 25a194d
("numba_ukf: one ukf_step with a q_scale argument ...", before the model-interface
refactor); ``test/test_golden.py`` checks today's code against it (<= 1e-12 absolute).

    python scripts/make_golden.py            # rewrite test/golden/*.npz
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "test" / "golden"
BAGS = REPO / "bags"
STRIDE = 20
MATRIX_STRIDE = 200
CONFIGS = {"four_wheel": "bmw_320i.yaml", "bicycle": "bmw_320i_bicycle.yaml"}
VELOCITY_NOISE = {"four_wheel": 4.0e-4, "bicycle": 3.0e-6}
"""Velocity-sensor row variance of the measure_velocity runs (frozen: m^2/s^2, rad^2)."""

SCALARS = (
    "stamp",
    "sideslip",
    "sideslip_variance",
    "nis",
    "nis_dof",
    "held",
    "covariance_repaired",
    "reset",
    "stiffness_observable",
)


def variants() -> list[tuple[str, str, bool]]:
    """(bag stem, model, measure_velocity) of every golden run."""
    return [
        (bag.stem, model, mv)
        for bag in sorted(BAGS.glob("*.mcap"))
        for model in CONFIGS
        for mv in (False, True)
    ]


def key(bag: str, model: str, measure_velocity: bool) -> str:
    """Name of one run inside the archives."""
    return f"{bag}-{model}-{'velocity' if measure_velocity else 'base'}"


def run(bag: str, model: str, measure_velocity: bool) -> dict[str, np.ndarray]:
    """Replay one bag as ``vse-replay`` does and return the kept fields as arrays."""
    sys.path.insert(0, str(REPO))
    from vehicle_state_estimator.parameters import build_configuration, load_yaml
    from vehicle_state_estimator.replay import run as replay_run
    from vehicle_state_estimator.signals import Estimate

    values: dict[str, Any] = load_yaml(GOLDEN / CONFIGS[model])
    values["measure_velocity"] = measure_velocity
    if measure_velocity:
        values["velocity_measurement_noise"] = [VELOCITY_NOISE[model]]
    config = build_configuration(values)
    kept: list[Estimate] = []
    base = replay_run.EstimateLog

    class Recording(base):  # type: ignore[misc, valid-type]
        """The replay's estimate log, also keeping the full estimates."""

        def append(self, estimate: Estimate) -> None:
            kept.append(estimate)
            super().append(estimate)

    replay_run.EstimateLog = Recording  # type: ignore[misc]
    try:
        replay_run.replay_bag(BAGS / f"{bag}.mcap", config)
    finally:
        replay_run.EstimateLog = base  # type: ignore[misc]
    index = list(range(0, len(kept), STRIDE))
    if index[-1] != len(kept) - 1:
        index.append(len(kept) - 1)
    rows = [kept[i] for i in index]
    matrix_index = [k for k, i in enumerate(index) if i % MATRIX_STRIDE == 0 or k == len(index) - 1]
    matrix_rows = [rows[k] for k in matrix_index]
    n = len(rows[0].state)
    upper = np.triu_indices(n)
    tyres = tuple(rows[0].cornering_stiffness)
    out: dict[str, np.ndarray] = {"index": np.asarray(index), "steps": np.asarray(len(kept))}
    for name in SCALARS:
        holder = "health" if name not in ("stamp", "sideslip", "sideslip_variance") else ""
        out[name] = np.asarray(
            [getattr(r.health if holder else r, name) for r in rows],
            dtype=float,
        )
    out["velocity"] = np.asarray([r.velocity for r in rows], dtype=float)
    out["matrix_rows"] = np.asarray(matrix_index)
    out["velocity_covariance"] = np.asarray(
        [r.velocity_covariance for r in matrix_rows], dtype=float
    )
    out["cornering_stiffness"] = np.asarray(
        [[r.cornering_stiffness[t] for t in tyres] for r in rows], dtype=float
    )
    out["cornering_stiffness_variance"] = np.asarray(
        [[r.cornering_stiffness_variance[t] for t in tyres] for r in rows], dtype=float
    )
    out["state"] = np.asarray([r.state for r in rows], dtype=float)
    out["covariance_diagonal"] = np.asarray([np.diag(r.covariance) for r in rows])
    out["covariance_upper"] = np.asarray([np.asarray(r.covariance)[upper] for r in matrix_rows])
    out["covariance_asymmetry"] = np.asarray(
        [np.max(np.abs(np.asarray(r.covariance) - np.asarray(r.covariance).T)) for r in rows]
    )
    out["tyres"] = np.asarray(tyres)
    out["state_names"] = np.asarray(rows[0].state_names)
    return out


def main() -> int:
    """Write one compressed archive per bag into test/golden/."""
    for bag in sorted({b for b, _, _ in variants()}):
        arrays: dict[str, np.ndarray] = {}
        for b, model, mv in variants():
            if b != bag:
                continue
            for name, value in run(b, model, mv).items():
                arrays[f"{key(b, model, mv)}/{name}"] = value
        np.savez_compressed(GOLDEN / f"{bag}.npz", **arrays)
        print(f"{bag}: {(GOLDEN / f'{bag}.npz').stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
