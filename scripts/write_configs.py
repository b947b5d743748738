"""Write config/*.yaml from the parameter table plus each vehicle's values.

Run ``python scripts/write_configs.py`` after adding a parameter; tuned noise
values live here (TUNING) so that a regenerated file keeps them. The tuning is
explained in README "Tuning".
"""

from __future__ import annotations

from pathlib import Path

from vehicle_state_estimator.config_file import model_defaults, render
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

CONFIG = Path(__file__).resolve().parents[1] / "config"

# Tuned values per (vehicle, model) on top of the published defaults (docs/models.md);
# see README "Tuning".
# Found by scripts/tune.py on the tuning set (other seeds and speeds than bags/):
# stiffness random walk x10 (the tyres' stiffness follows the load transfer within
# a few tenths of a second), yaw-rate process noise x0.1 (the measured forces drive
# the yaw equation well enough).
TUNING: dict[tuple[str, str], dict[str, object]] = {
    ("bmw_320i", "four_wheel"): {
        "process_noise": [5.55e-5, 1e-13, 1.53e-6, *[1e-4] * 4, *[8.53e5] * 4],
    },
    ("bmw_320i", "bicycle"): {
        "process_noise": [1e-12, 1.53e-7, 1.5e6, 1.1e6],
    },
}

HELP = "Every parameter: meaning, units, range, default; see README 'Parameters'."


def bmw_values(model: str) -> dict[str, object]:
    """The BMW 320i of the sample bags, for ``model``."""
    b = estimator_parameters("bmw_320i")
    return {
        "model": model,
        "measure_velocity": False,
        **model_defaults(model, False),
        "vehicle.mass": round(b.mass, 3),
        "vehicle.yaw_inertia": round(b.yaw_inertia, 3),
        "vehicle.cog_to_front_axle": round(b.lf, 4),
        "vehicle.cog_to_rear_axle": round(b.lr, 4),
        "vehicle.track_front": round(b.track_front, 4),
        "vehicle.track_rear": round(b.track_rear, 4),
        **TUNING.get(("bmw_320i", model), {}),
    }


def main() -> None:
    """Write every supplied configuration."""
    sedan = {
        "model": "four_wheel",
        "measure_velocity": False,
        **model_defaults("four_wheel", False),
    }
    (CONFIG / "d_class_sedan.yaml").write_text(
        render(
            sedan,
            [
                "The study's D-class sedan (docs/models.md): m = 1530 kg, Iz = 2315.3 kg m^2,",
                "lf = 1.110 m, lr = 1.670 m, E = 1.550 m, 1 kHz, with the published Q and R",
                "of the four-wheel UKF. Load with --ros-args --params-file <this file>.",
                HELP,
            ],
        )
    )
    for model, name in (("four_wheel", "bmw_320i.yaml"), ("bicycle", "bmw_320i_bicycle.yaml")):
        (CONFIG / name).write_text(
            render(
                bmw_values(model),
                [
                    "BMW 320i of commonroad-vehicle-models (parameters_vehicle2), the car of the",
                    f"sample bags, {model.replace('_', '-')} UKF. Vehicle values from",
                    "vehicle_state_estimator.simulation.vehicles.estimator_parameters.",
                    HELP,
                ],
            )
        )


if __name__ == "__main__":
    main()
