"""Write config/*.yaml from the parameter table plus each vehicle's values.

Run ``python scripts/write_configs.py`` after adding a parameter; tuned noise
values live here (TUNING) so that a regenerated file keeps them. The tuning is
explained in README "Tuning".
"""

from __future__ import annotations

from pathlib import Path

from vehicle_state_estimator.config_file import model_defaults, render
from vehicle_state_estimator.models import state_names
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

CONFIG = Path(__file__).resolve().parents[1] / "config"

# Generic starting configurations (config/four_wheel.yaml, config/bicycle.yaml): the
# load-aware models with the force-peak tyre and the road friction mu as a state
# (models.friction_state: mu and its noise, the stiffness random walk 2e-2 chosen on
# the Ford tuning runs), excitation-aware stiffness adaptation,
# adaptive R and filtered loads; only the vehicle block is car-specific. Chosen on the
# Ford Escort runs of vehicle_state_estimator.simulation.accuracy_suite (tuning seed)
# and scored on the BMW 320i and VW Vanagon (docs/accuracy.md): the stiffness random
# walk is scaled by the excitation (frozen in steady cornering and straight running),
# yaw-rate process noise as published (bicycle) / x0.01 (four-wheel), R scaled up
# online to the innovation variance (force noise 10x the configured R then raises it
# instead of driving the stiffness to its clamp, and slows the stiffness random walk by
# the mean R scale). The limits apply to C/Fz at 3 kN:
# 6000 .. 240000 N/rad = 2 .. 80 1/rad.
GENERIC: dict[str, object] = {
    "excitation_window": 1.0,
    "excitation_reference": 0.002,
    "excitation_filter_time": 0.1,
    "excitation_freeze_below": 0.5,
    "adaptive_noise_time_constant": 1.0,
    "adaptive_noise_max_scale": 1000.0,
    # Colour factor of the adaptive R, Tc = 10 ms (band 10-30 ms): forces derived from
    # low-passed accelerations (a car without load-sensing bearings) carry noise
    # correlated over ~20 ms that the filter otherwise follows. On the Ford runs (dlc,
    # sine, step, circle; 2 seeds; bearing and derived forces) Tc 0 / 5 / 10 / 20 ms
    # gave sideslip RMS sums, both models, of 10.97 / 4.24 / 3.70 / 3.75 deg; on the
    # bearing runs alone 1.01 / 1.01 / 1.04 / 1.22 (docs/accuracy.md).
    "adaptive_noise_colour_time": 0.01,
    "load_filter_time": 0.05,
    "stiffness_min": 6000.0,
    "stiffness_max": 240000.0,
    # Innovation gate 5 sigma: on the Ford tuning runs (both noise presets) 4 and 5 change
    # no sideslip RMS by more than 0.003 deg, 3 costs up to 0.024 deg (bicycle); a wild
    # 29 kN force sample is then refused instead of moving the sideslip by a degree.
    "innovation_gate": 5.0,
    # Road friction mu pulled back to its prior 1.0 with T = 15 s (the parameter's default):
    # on the Ford dry circles (R 100 m, 80-100 km/h, 0.5-0.8 g) mu drifted to 0.70-0.81
    # and cost up to 0.22 deg; T 10 / 15 / 20 / 30 s: the limit and low-mu runs level,
    # 15 s the smallest worst case over the Ford runs (docs/accuracy.md).
    "friction_reversion_time": 15.0,
    # An axle's stiffness frozen once its slip angle has stayed below 0.15 deg for 0.2 s:
    # where a corner's exit runs onto a straight the excitation window still counts as
    # excited while the slips are near zero, and the four-wheel stiffnesses wandered
    # (Ford road lap, 100 Hz bearings: one tyre to 0.1 of its truth, 0.205 deg). On the
    # Ford's 84 runs (the plan at 1 kHz with both noise presets and at 100 Hz with bearing
    # and derived forces, and its six laps), threshold 0.15 / 0.2 deg with dwell 0 /
    # 0.2 / 0.4 s: without the dwell every lane change and sine lost 0.003-0.012 deg;
    # 0.15 deg, 0.2 s leaves no run more than 0.009 deg worse and the laps up to 0.094
    # better (0.2 deg costs the bicycle's x10 limit 0.031; docs/accuracy.md, Laps).
    "freeze_unobservable_stiffness": True,
    "observability_slip_threshold": 0.0026,
    "observability_dwell_time": 0.2,
    # The front steering offset learnt where both axles carry almost no lateral force
    # (a mean, exponential with T = 30 s once 30 s have been seen): a steering sensor's
    # zero 0.29 deg off took the Ford's 100 Hz road lap (bearings, four-wheel) from 0.111
    # to 0.330 deg and its 1 kHz lane change from 0.083 to 0.181; learnt, 0.109 and
    # 0.091. On the Ford's clean runs it moved no run of the plan (1 kHz, both noise
    # presets, 36 runs) by more than 0.006 deg, and no lane change, step, circle or road
    # lap at 100 Hz / 1 kHz with bearing or derived forces by more than 0.008 (T 5 and
    # 30 s alike there; docs/accuracy.md, Sensor zero errors).
    "steering_offset_learning_time": 30.0,
    # Each wheel's Fy zero error (a load-sensing bearing's) learnt while the car drives
    # straight (judged from the yaw rate and the steering alone) and taken off once 2 s
    # of straight driving have been seen, above a knee of 150 N (a healthy car's
    # straight-line forces stay). A front-left Fy 300 N off took the Ford's 1 kHz road lap
    # from 0.132 / 0.086 deg (four-wheel / bicycle) to 2.33 / 4.57, learnt 0.17 / 0.20;
    # none of the plan's runs holds 2 s of straight driving, so it moves none of them
    # (docs/accuracy.md, Wheel-force zero errors).
    "lateral_force_offset_learning_time": 30.0,
    # The gyro's bias learnt while the car stands still (measured |Vx| <= 0.05 m/s for
    # 1 s): the true yaw rate is 0 there, so nothing else can pass for a bias; what a
    # logger's start and stops give (docs/accuracy.md, Sensor zero errors). No run of
    # the accuracy suites stands still, so it moves none of their figures.
    "yaw_rate_bias_standstill_time": 30.0,
    # The mass of the process model's balances from the measured wheel loads (sum Fz / g
    # averaged over 10 s) instead of vehicle.mass: on the sample 90 km/h circle a
    # vehicle.mass 3 / 5 % high took the sideslip RMS from 0.214 / 0.159 deg (four-wheel /
    # bicycle) to 1.40 / 1.43 and 2.44 / 2.58 deg, every step valid; with the loads'
    # mass 0.212 / 0.157 whatever vehicle.mass says. With the right vehicle.mass the
    # loads' mean is within 0.01 % of it on the simulated runs; 10 s averages a real
    # road's heave and wheel hop (1-15 Hz) to well under 1 %, a value chosen by that
    # reasoning, not by a score (docs/accuracy.md, The vehicle mass). Not for a car with
    # aerodynamic downforce or lift (set 0 and vehicle.mass).
    "mass_from_loads_time": 10.0,
    # a stuck IMU or wheel-force sensor (every field repeated for 0.1 s) is refused: on
    # the sample lane change a front-left wheel frozen for 2 s took the four-wheel /
    # bicycle sideslip 2.2 / 4.6 deg off, every step valid (bicycle still 3.6 deg off
    # 1 s after); refused, 0.30 / 0.73 deg with the wheel left out, 0.05 / 0.04 after.
    # 0.02-0.05 s scored the same within 0.03 deg; 0.1 s leaves room for loggers that
    # repeat a slower signal (docs/faults.md)
    "frozen_input_time": 0.1,
    # A wheel's wrong Fy calibration (a mirrored, mis-scaled or dead channel): an axle
    # whose left and right Fy/Fz vary with a gain outside [1/1.8, 1.8] or a negative
    # correlation has its Fy rows dropped and the filter restarted (wheel_force_check). On
    # the Ford's runs of the plan (tuning seed; 1 kHz and 100 Hz, bearing forces at the
    # sensor noise and at 10x it with a 300 N bias, derived forces) healthy axles reached
    # a gain of 1.59 at most (the load-degressive plant under 10x noise) and never a
    # suspicion; 1.8 finds a doubled channel. On the sample lane change a mirrored / doubled
    # / dead front-left Fy took the sideslip up to 2.3 / 15.4 / 1.0 deg (four-wheel) and
    # 3.0 / 0.5 / 3.4 deg (bicycle; 8.5 / 0.6 / 8.0 before its yaw-rate random walk
    # followed the gyro's rate) off, every step valid; found after 0.6-1.0 s, 0.5 / 0.2 /
    # 0.7 and 1.0 / 0.2 / 0.9 deg at most (docs/faults.md).
    "max_wheel_force_gain": 1.8,
    # A mirrored input (steering positive right, an IMU upside down, forces in a mirrored
    # frame): the one of steering, yaw rate and the lateral forces' sum that varies against
    # the other two over 2 s of cornering stops the estimates (invalid, named). On the
    # sample lane change a mirrored steering took the sideslip 1.3 / 4.6 deg off
    # (four-wheel / bicycle), every step valid. On the Ford's 70 runs of the plan (tuning
    # seed; 1 kHz and 100 Hz, both noise presets and derived forces) nothing was named,
    # and each of the three mirrored was named, and only it, once 2 s were seen
    # (docs/faults.md).
    "mirrored_input_check": True,
    # yaw_rate_bias_learning_time stays 0 (off): learning the gyro's bias while driving
    # straight (the yaw rate less ay / Vx where both axles have rolled free for 0.3 s)
    # scored best on the Ford (32 runs, clean 3.831 -> 3.527 deg, with a 0.29 deg/s bias
    # 6.547 -> 4.038), but on the test cars it cost clean short runs with bearing forces
    # at 100 Hz up to 0.13 deg (their run-in too short to average the force noise in the
    # sample), while it took a biased gyro's 1 kHz laps back to their clean figures:
    # turn it on for logs with straights (docs/accuracy.md, Sensor zero errors).
}
GENERIC_MODEL = {"four_wheel": "four_wheel_friction", "bicycle": "bicycle_friction"}

# Per model on top of GENERIC. The bicycle's yaw-rate random walk scaled by the gyro's
# sample interval, (T / 1 ms)^0.5, from a third of the published value at 1 ms (1.53e-6 /
# sqrt(10) = 4.84e-7): a 100 Hz gyro gets the published 1.53e-6 as before, a 1 kHz one a
# third of it. Gyro noise that the yaw-rate state passes into the slip angles biases the
# stiffness low through a circle's entry (docs/accuracy.md, Tight circles at low speed);
# at 100 Hz less random walk costs more in lag than it gains. On the Ford's 43 runs (the
# plan at 1 kHz with the three kinds of force, three 100 Hz laps, four runs above the
# prior friction, the three tight circles, six runs of the plan at 100 Hz) the sum went
# 9.878 -> 8.774 deg with no run more than 0.01 deg worse (docs/accuracy.md, "The
# bicycle's yaw-rate random walk follows the gyro's rate"). The four-wheel keeps its Q
# as it is (exponent 0): a third of its yaw-rate Q at 1 kHz cost its limit run 0.038
# deg and its x10-noise steps 0.018.
GENERIC_PER_MODEL: dict[str, dict[str, object]] = {
    "bicycle": {"yaw_rate_noise_interval_exponent": 0.5},
    "four_wheel": {},
}
YAW_RATE_PROCESS_NOISE: dict[str, float] = {"bicycle": 4.84e-7}
"""Per model: the yaw-rate entry of process_noise, where it differs from the model's."""

# Tuned values per (vehicle, model) on top of the generic configuration: none (the BMW
# configs are the generic ones plus the BMW's vehicle block).
TUNING: dict[tuple[str, str], dict[str, object]] = {}

HELP = "Every parameter: meaning, units, range, default; see README 'Parameters'."


def generic_values(model: str) -> dict[str, object]:
    """The generic starting configuration of ``model`` ("four_wheel" or "bicycle")."""
    name = GENERIC_MODEL[model]
    values: dict[str, object] = {
        "model": name, "measure_velocity": False, **model_defaults(name, False), **GENERIC,
    }  # fmt: skip
    values.update(GENERIC_PER_MODEL[model])
    if model in YAW_RATE_PROCESS_NOISE:
        q = list(values["process_noise"])  # type: ignore[call-overload]
        q[state_names(name).index("r")] = YAW_RATE_PROCESS_NOISE[model]
        values["process_noise"] = q
    return values


def bmw_values(model: str) -> dict[str, object]:
    """The BMW 320i of the sample bags: the generic ``model`` config + its vehicle block."""
    b = estimator_parameters("bmw_320i")
    return {
        **generic_values(model),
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
    for model in ("four_wheel", "bicycle"):
        (CONFIG / f"{model}.yaml").write_text(
            render(
                generic_values(model),
                [
                    f"Generic starting configuration, {model.replace('_', '-')} UKF "
                    f"(model {GENERIC_MODEL[model]}):",
                    "fill in the vehicle block (mass, yaw inertia, axle distances, tracks) of",
                    "your car; the noise levels and adaptation settings were chosen on one",
                    "simulated car and checked on two others (docs/accuracy.md).",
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
                    f"sample bags, {model.replace('_', '-')} UKF: config/{model}.yaml plus the",
                    "BMW's vehicle block, from",
                    "vehicle_state_estimator.simulation.vehicles.estimator_parameters.",
                    HELP,
                ],
            )
        )


if __name__ == "__main__":
    main()
