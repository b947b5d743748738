"""The one description of every parameter: name, type, units, range, default, live or not.

From this table the node declares its ROS parameters (with ParameterDescriptor
ranges), the offline replay reads its YAML, ``build_configuration`` turns a set of
values into validated typed settings, and ``markdown_table`` writes the README's
parameter table. A value that fails is refused with a reason naming the parameter.

Matrix parameters (``process_noise``, ``measurement_noise``, ``initial_covariance``)
take either the diagonal (n values) or the full matrix row-major (n*n values); an
empty list selects the model's default from SPEC.md.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from msg_adapters.inputs import InputLimits
from vehicle_state_estimator import settings as core
from vehicle_state_estimator.models import PACKAGE_MODELS, model_names
from vehicle_state_estimator.signals import WHEELS
from vehicle_state_estimator.step_assembler import TRIGGER_CHOICES, TimingSettings

Kind = Literal["double", "integer", "bool", "string", "double_array", "string_array"]


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter.

    Attributes:
        name: dotted ROS parameter name.
        kind: ROS parameter type.
        default: default value (a list for array kinds).
        description: meaning, shown in the descriptor, the YAML and the README.
        units: SI units, or "" when dimensionless.
        minimum: smallest allowed value (element-wise for double_array), or None.
        maximum: largest allowed value, or None.
        choices: allowed strings for a string parameter, or () (what the descriptor,
            the YAML comments and the README list).
        choices_now: when set, the strings allowed at the time of a check, instead of
            ``choices`` (the model: ``choices`` lists the package's models, and a
            model a team registers from its own module, after this table was
            built, is allowed too).
        read_only: True when it cannot change after start-up (layout, wiring).
    """

    name: str
    kind: Kind
    default: Any
    description: str
    units: str = ""
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    choices_now: Callable[[], tuple[str, ...]] | None = None

    def allowed(self) -> tuple[str, ...]:
        """The strings a check accepts now (``choices_now()`` or ``choices``)."""
        return self.choices_now() if self.choices_now is not None else self.choices


_VEHICLE = core.VehicleParameters()
_UKF = core.UkfScaling()
_FILTER = {f.name: f.default for f in fields(core.FilterSettings) if f.default is not MISSING}
"""Defaults of the FilterSettings scalars (the table takes them from there)."""
_TIMING = TimingSettings()
_LIMITS = InputLimits()
_STEER_JOINTS = [f"{w}_steer" for w in WHEELS]

PARAMETERS: tuple[ParameterSpec, ...] = (
    # Model and layout (read-only: they fix the state and measurement vectors).
    ParameterSpec(
        "model",
        "string",
        "four_wheel",
        "Vehicle model of the UKF: 'bicycle' (single-track, state [beta, r, Caf, "
        "Car]) or 'four_wheel' (two-track, 11 states).",
        choices=PACKAGE_MODELS,
        read_only=True,
        choices_now=model_names,
    ),
    ParameterSpec(
        "measure_velocity",
        "bool",
        False,
        "Measurement variant that also uses the velocity sensor: bicycle measures "
        "beta = atan2(vy, vx), four-wheel measures Vy. Needed on steady circles.",
        read_only=True,
    ),
    ParameterSpec(
        "ukf_backend",
        "string",
        _FILTER["backend"],
        "UKF implementation: 'numba' (compiled, for 1 kHz), 'numpy' (vectorised, "
        "readable), 'filterpy' (reference, ~40x slower).",
        choices=core.BACKEND_NAMES,
        read_only=True,
    ),
    # Vehicle.
    ParameterSpec(
        "vehicle.mass",
        "double",
        _VEHICLE.mass,
        "Total vehicle mass m.",
        "kg",
        minimum=1.0,
        maximum=1e5,
    ),
    ParameterSpec(
        "vehicle.yaw_inertia",
        "double",
        _VEHICLE.yaw_inertia,
        "Yaw moment of inertia Iz about the CoG.",
        "kg m^2",
        minimum=1.0,
        maximum=1e6,
    ),
    ParameterSpec(
        "vehicle.cog_to_front_axle",
        "double",
        _VEHICLE.cog_to_front_axle,
        "Distance lf from the CoG to the front axle.",
        "m",
        minimum=0.01,
        maximum=10.0,
    ),
    ParameterSpec(
        "vehicle.cog_to_rear_axle",
        "double",
        _VEHICLE.cog_to_rear_axle,
        "Distance lr from the CoG to the rear axle.",
        "m",
        minimum=0.01,
        maximum=10.0,
    ),
    ParameterSpec(
        "vehicle.track_front",
        "double",
        _VEHICLE.track_front,
        "Front track width Ef (four-wheel model).",
        "m",
        minimum=0.1,
        maximum=5.0,
    ),
    ParameterSpec(
        "vehicle.track_rear",
        "double",
        _VEHICLE.track_rear,
        "Rear track width Er (four-wheel model).",
        "m",
        minimum=0.1,
        maximum=5.0,
    ),
    ParameterSpec(
        "vehicle.relaxation_length",
        "double",
        _VEHICLE.relaxation_length,
        "Tyre relaxation length sigma of the four-wheel Fy states, tau = sigma/Vx; "
        "0 = the study's instantaneous tyre.",
        "m",
        minimum=0.0,
        maximum=5.0,
    ),
    # (accuracy options, issue 9: the load-aware models' tyre; kept in the vehicle group
    # so that the YAML has one vehicle block)
    ParameterSpec(
        "vehicle.tyre_friction",
        "double",
        _VEHICLE.tyre_friction,
        "Friction coefficient mu of the force-peak tyre of the load-aware models; for "
        "the *_friction models the prior of the estimated mu (its initial value and "
        "what friction_reversion_time pulls it back to): about 1.0 for passenger-car "
        "tyres on a dry road, more for racing tyres.",
        minimum=0.05,
        maximum=3.0,
    ),
    ParameterSpec(
        "vehicle.tyre_shape",
        "double",
        _VEHICLE.tyre_shape,
        "Shape factor Cs of the load-aware models' tyre Fy = mu Fz sin(Cs atan(C a/(Cs mu Fz))).",
        minimum=1.0,
        maximum=1.99,
    ),
    # UKF.
    ParameterSpec(
        "ukf.alpha",
        "double",
        _UKF.alpha,
        "Merwe sigma-point spread alpha.",
        minimum=1e-6,
        maximum=1.0,
    ),
    ParameterSpec(
        "ukf.beta",
        "double",
        _UKF.beta,
        "Merwe prior-distribution parameter beta (2 is optimal for Gaussians).",
        minimum=0.0,
        maximum=10.0,
    ),
    ParameterSpec(
        "ukf.kappa",
        "double",
        _UKF.kappa,
        "Merwe secondary scaling kappa.",
        minimum=-10.0,
        maximum=10.0,
    ),
    ParameterSpec(
        "process_noise",
        "double_array",
        [],
        "Process noise Q per nominal sample time, in state order: diagonal (n) or "
        "full row-major (n*n); scaled by dt/nominal_sample_time. [] = the study's "
        "published default (docs/models.md).",
        "state units^2",
        minimum=0.0,
    ),
    ParameterSpec(
        "measurement_noise",
        "double_array",
        [],
        "Measurement noise R of the base measurements (bicycle [r, Fyf, Fyr]; four-wheel "
        "[Vx, r, FyFL, FyFR, FyRL, FyRR]): diagonal (m) or full row-major (m*m). "
        "[] = the study's published default (docs/models.md).",
        "measurement units^2",
        minimum=0.0,
    ),
    ParameterSpec(
        "velocity_measurement_noise",
        "double_array",
        [],
        "Variance of the velocity-sensor row of measure_velocity: bicycle beta (rad^2), "
        "four-wheel Vy ((m/s)^2); one value, [] = model default. Kept apart from "
        "measurement_noise so that switching the variant needs no other change.",
        "rad^2 or (m/s)^2",
        minimum=0.0,
    ),
    ParameterSpec(
        "initial_state",
        "double_array",
        [],
        "Initial state in state order; speed-like states are re-initialised from "
        "the first measurements; the *_friction models' mu entry is "
        "vehicle.tyre_friction. [] = model default.",
        "state units",
    ),
    ParameterSpec(
        "initial_covariance",
        "double_array",
        [],
        "Initial covariance P0: diagonal (n) or full row-major (n*n). [] = default.",
        "state units^2",
        minimum=0.0,
    ),
    ParameterSpec(
        "nominal_sample_time",
        "double",
        _TIMING.nominal_sample_time,
        "Sample time the Q values refer to, and dt of the first step.",
        "s",
        minimum=1e-5,
        maximum=1.0,
    ),
    ParameterSpec(
        "min_speed",
        "double",
        _FILTER["min_speed"],
        "Below this longitudinal speed (or reversing) the filter holds.",
        "m/s",
        minimum=0.1,
        maximum=50.0,
    ),
    ParameterSpec(
        "resume_after_hold",
        "double",
        _FILTER["resume_after_hold"],
        "After the filter held (speed below min_speed, no speed, a non-finite input) for "
        "longer than this, its next step re-initialises velocity, yaw rate and tyre forces "
        "from the measurements with the initial covariance, as a first step does; the "
        "stiffness, mu and the noise adaptation keep what they learnt. 0 = never (go on "
        "from the held state). 0.5 s: the max_step_dt after which an input outage restarts.",
        "s",
        minimum=0.0,
        maximum=60.0,
    ),
    ParameterSpec(
        "stiffness_min",
        "double",
        _FILTER["stiffness_min"],
        "Lower clamp of a tyre's cornering stiffness (an axle: twice).",
        "N/rad",
        minimum=1.0,
        maximum=1e7,
    ),
    ParameterSpec(
        "stiffness_max",
        "double",
        _FILTER["stiffness_max"],
        "Upper clamp of a tyre's cornering stiffness (an axle: twice).",
        "N/rad",
        minimum=1.0,
        maximum=1e8,
    ),
    ParameterSpec(
        "observability_slip_threshold",
        "double",
        _FILTER["observability_slip_threshold"],
        "Slip angle every axle must exceed for the stiffness to count as observable.",
        "rad",
        minimum=0.0,
        maximum=0.2,
    ),
    ParameterSpec(
        "freeze_unobservable_stiffness",
        "bool",
        _FILTER["freeze_unobservable_stiffness"],
        "While an axle's slip angle is below observability_slip_threshold, zero the "
        "Kalman gain of its stiffness states (they keep their value), once it has "
        "stayed below it for observability_dwell_time.",
    ),
    ParameterSpec(
        "observability_dwell_time",
        "double",
        _FILTER["observability_dwell_time"],
        "With freeze_unobservable_stiffness: how long an axle's slip angle must stay "
        "below observability_slip_threshold before its stiffness is frozen; a lane "
        "change's zero crossings are shorter, a corner's exit onto a straight is not.",
        "s",
        minimum=0.0,
        maximum=10.0,
    ),
    ParameterSpec(
        "steering_offset",
        "double",
        _FILTER["steering_offset"],
        "Zero error of the measured front road-wheel angles (measured = true + offset), "
        "taken off them before the filter; a steering sensor's zero a few tenths of a "
        "degree off biases the sideslip by about as much.",
        "rad",
        minimum=-0.05,
        maximum=0.05,
    ),
    ParameterSpec(
        "yaw_rate_bias",
        "double",
        _FILTER["yaw_rate_bias"],
        "Bias of the gyro's yaw rate (measured = true + bias), taken off it before the "
        "filter (read it at standstill).",
        "rad/s",
        minimum=-0.1,
        maximum=0.1,
    ),
    ParameterSpec(
        "steering_offset_learning_time",
        "double",
        _FILTER["steering_offset_learning_time"],
        "Learn what remains of the front steering offset online, where both axles carry "
        "almost no lateral force (abs(sum Fy) < 2 % of the axle load above 5 m/s: the slip "
        "angles are ~0, so the front wheels point along atan(L r / Vx)): the mean of those "
        "samples, an exponential one of this time constant once this much time has been "
        "seen; kept through holds, started again by a filter reset. 0 = off "
        "(steering_offset only). The offset in use is in the diagnostics "
        "(steering_offset_deg).",
        "s",
        minimum=0.0,
        maximum=3600.0,
    ),
    ParameterSpec(
        "yaw_rate_bias_learning_time",
        "double",
        _FILTER["yaw_rate_bias_learning_time"],
        "Learn what remains of the gyro's yaw-rate bias online, where both axles have "
        "carried almost no lateral force for 0.3 s (abs(sum Fy) < 2 % of the axle load "
        "above 5 m/s: driving straight or nearly, so the true yaw rate is ay / Vx with ay "
        "from the forces): the mean of the yaw rate less ay / Vx there, shrunk towards 0 "
        "while it is noisier than a typical bias, an exponential one of this time constant "
        "once this much time has been seen; kept through holds, started again by a filter "
        "reset. 0 = off "
        "(yaw_rate_bias only), the default: it pays on logs with straights (a biased "
        "gyro's laps back to their clean figures) but costs short clean runs at 100 Hz "
        "up to 0.13 deg. The bias in use is in the diagnostics (yaw_rate_bias_deg_s).",
        "s",
        minimum=0.0,
        maximum=3600.0,
    ),
    ParameterSpec(
        "yaw_rate_bias_standstill_time",
        "double",
        _FILTER["yaw_rate_bias_standstill_time"],
        "Learn the gyro's yaw-rate bias while the car stands still (measured abs(Vx) <= "
        "0.05 m/s for 1 s, in the held steps below min_speed, no axle carrying more than 5 "
        "% of its load laterally where loads are measured): the true yaw rate is 0 there, "
        "so the bias is the mean yaw rate, shrunk towards 0 while it is noisier than a "
        "typical bias; an exponential mean of this time constant once this much time has "
        "been seen. Taken off the yaw rate when driving on; kept through filter resets. "
        "0 = off (yaw_rate_bias only). The bias in use is in the diagnostics "
        "(yaw_rate_bias_deg_s).",
        "s",
        minimum=0.0,
        maximum=3600.0,
    ),
    ParameterSpec(
        "lateral_force_offset_learning_time",
        "double",
        _FILTER["lateral_force_offset_learning_time"],
        "Learn each wheel's lateral-force zero error (a load-sensing bearing's Fy offset) "
        "while the car drives straight, and take it off the measured Fy: the mean Fy "
        "beyond the steady balance of the yaw rate, over straight driving judged from the "
        "yaw rate and steering alone (abs(low-passed r) Vx below 0.05 g and the front "
        "wheels steady within 0.06 deg for 0.3 s, above 5 m/s); an exponential mean of "
        "this time constant once this much time has been seen. Taken off once 2 s of "
        "straight driving have been learnt from, and only above a knee of 150 N (a "
        "healthy car's straight-line forces of some tens of N stay). A front-left Fy "
        "300 N off otherwise takes a road lap's sideslip degrees off. Forgotten at a "
        "filter reset. 0 = off. A crossfall or crosswind on a long straight counts as an "
        "offset too, for this time constant. The offsets in use are in the diagnostics "
        "(fy_offset_fl_n ... fy_offset_rr_n) and REPORT.json (lateral_force_offsets_n).",
        "s",
        minimum=0.0,
        maximum=3600.0,
    ),
    ParameterSpec(
        "lateral_force_offsets",
        "double_array",
        list(_FILTER["lateral_force_offsets"]),
        "Each wheel's lateral-force zero error, FL FR RL RR (measured Fy = true + "
        "offset), taken off the measured Fy in the filter step (the input checks read the "
        "forces as measured); with lateral_force_offset_learning_time the learner learns "
        "what remains. A bearing's zero read at a standstill on a level floor, or what "
        "vse-replay's note reports was learnt on a log (the start of every log is then "
        "corrected too). [] = none, as the zeros.",
        "N",
        minimum=-core.MAX_LATERAL_FORCE_OFFSET,
        maximum=core.MAX_LATERAL_FORCE_OFFSET,
    ),
    ParameterSpec(
        "mass_from_loads_time",
        "double",
        _FILTER["mass_from_loads_time"],
        "Take the vehicle mass of the process model's lateral and longitudinal balances "
        "from the measured wheel loads, sum Fz / g, averaged over this time (a running "
        "mean at first), instead of vehicle.mass: a car 3 % heavier than vehicle.mass "
        "(a passenger, fuel) otherwise shifts a steady-state sideslip by about 1.2 deg. "
        "Steps without four loads, or whose sum is outside 0.5-2 times vehicle.mass g, "
        "keep the average; kept through filter resets. 0 = off (vehicle.mass). Leave it 0 "
        "for a car with aerodynamic downforce or lift above ~1 % of its weight, and "
        "where the loads are not measured (derived from accelerations with vehicle.mass, "
        "they only give it back). The mass in use is in the diagnostics (mass_kg).",
        "s",
        minimum=0.0,
        maximum=3600.0,
    ),
    ParameterSpec(
        "yaw_rate_noise_interval_exponent",
        "double",
        _FILTER["yaw_rate_noise_interval_exponent"],
        "k: the yaw-rate entry of process_noise holds for a gyro sampled every "
        "nominal_sample_time; for a gyro sampled every T (measured between its samples, "
        "at most 0.1 s) it is scaled by (T / nominal_sample_time)^k. Less yaw-rate random "
        "walk passes less gyro noise into the slip angles, which biases the stiffness low "
        "in steady cornering; a slower gyro needs more to follow the yaw rate. 0 = the "
        "value as configured at any gyro rate.",
        minimum=0.0,
        maximum=1.0,
    ),
    # --- accuracy options (issue 9): load-aware models, excitation-aware stiffness
    # adaptation, adaptive measurement noise (ukf.adaptation, models/*_load.py).
    ParameterSpec(
        "excitation_window",
        "double",
        _FILTER["excitation_window"],
        "Excitation-aware stiffness adaptation: window over which the variation of the "
        "kinematic axle slips is measured; the stiffness process noise is scaled by the "
        "excitation and its gain frozen below excitation_freeze_below. 0 = off.",
        "s",
        minimum=0.0,
        maximum=5.0,
    ),
    ParameterSpec(
        "excitation_reference",
        "double",
        _FILTER["excitation_reference"],
        "Range of the low-passed kinematic axle slip within the window, beyond what its "
        "measurement noise alone spans (9 noise standard deviations, estimated online), "
        "that counts as full excitation.",
        "rad",
        minimum=1e-6,
        maximum=0.2,
    ),
    ParameterSpec(
        "excitation_filter_time",
        "double",
        _FILTER["excitation_filter_time"],
        "Low-pass time constant of the kinematic axle slips of the excitation monitor.",
        "s",
        minimum=0.0,
        maximum=5.0,
    ),
    ParameterSpec(
        "excitation_freeze_below",
        "double",
        _FILTER["excitation_freeze_below"],
        "Below this excitation the Kalman gain of the stiffness states is zeroed and the "
        "stiffness counts as unobservable.",
        minimum=0.0,
        maximum=1.0,
    ),
    ParameterSpec(
        "adaptive_noise_time_constant",
        "double",
        _FILTER["adaptive_noise_time_constant"],
        "Adaptive measurement noise: time constant of the per-row R scale that follows the "
        "innovation variance (numba backend). 0 = off.",
        "s",
        minimum=0.0,
        maximum=100.0,
    ),
    ParameterSpec(
        "adaptive_noise_max_scale",
        "double",
        _FILTER["adaptive_noise_max_scale"],
        "Largest factor the adaptive measurement noise may put on R.",
        minimum=1.0,
        maximum=1e6,
    ),
    ParameterSpec(
        "adaptive_noise_colour_time",
        "double",
        _FILTER["adaptive_noise_colour_time"],
        "Coloured measurement noise (forces derived from filtered accelerations): "
        "low-pass time constant of the adaptive R's colour factor, which raises a row's "
        "R by how much its innovations are correlated over this time. 0 = off (white "
        "noise); no effect while adaptive_noise_time_constant is 0.",
        "s",
        minimum=0.0,
        maximum=10.0,
    ),
    ParameterSpec(
        "load_filter_time",
        "double",
        _FILTER["load_filter_time"],
        "Low-pass time constant of the measured wheel loads read by the load-aware models.",
        "s",
        minimum=0.0,
        maximum=1.0,
    ),
    ParameterSpec(
        "innovation_gate",
        "double",
        _FILTER["innovation_gate"],
        "Chi-square gate per measurement row: a row whose innovation exceeds this many "
        "standard deviations of its predicted innovation (y^2 > gate^2 S_rr) is left out of "
        "that update, counted in the diagnostics (numba backend). 0 = off.",
        minimum=0.0,
        maximum=100.0,
    ),
    ParameterSpec(
        "innovation_gate_max_time",
        "double",
        _FILTER["innovation_gate_max_time"],
        "A row refused by the innovation gate for longer than this is taken again, so a "
        "filter that drifted away re-converges instead of refusing its measurements for good.",
        "s",
        minimum=0.0,
        maximum=10.0,
    ),
    ParameterSpec(
        "friction_adapt_saturation",
        "double",
        _FILTER["friction_adapt_saturation"],
        "Models with the road friction mu as a state (*_friction): mu's Kalman gain is "
        "zeroed, and friction_reversion_time pulls it back, while the most saturated "
        "tyre's estimated saturation (0 linear .. 1 at the force peak) is below this. "
        "0 = off (the default: on the Ford limit run, mu 0.5, thresholds 0.2-0.5 kept mu "
        "near 1 and cost up to 0.27 deg; docs/accuracy.md).",
        minimum=0.0,
        maximum=1.0,
    ),
    ParameterSpec(
        "friction_reversion_time",
        "double",
        _FILTER["friction_reversion_time"],
        "Models with mu as a state: time constant of mu's pull back to its initial value "
        "(initial_state), every step unless friction_adapt_saturation lets mu adapt. Near "
        "the limit the measurements hold mu at the road's against it; in the moderately "
        "nonlinear range it stops mu drifting below the road's (docs/accuracy.md). 0 = off.",
        "s",
        minimum=0.0,
        maximum=1000.0,
    ),
    # --- end of the accuracy options
    # Timing of the step assembler.
    ParameterSpec(
        "trigger",
        "string",
        _TIMING.trigger,
        "Input whose header stamps define the filter steps.",
        choices=TRIGGER_CHOICES,
    ),
    ParameterSpec(
        "sensor_timeout",
        "double",
        _TIMING.sensor_timeout,
        "A sample older than this at a step is stale (its rows are dropped).",
        "s",
        minimum=1e-4,
        maximum=10.0,
    ),
    ParameterSpec(
        "sync_window",
        "double",
        _TIMING.sync_window,
        "Longest wait, in message time, for the other inputs of a step. Raise it (e.g. "
        "to 2 s) when a player publishes faster than real time and the topics arrive "
        "out of step by more than the live default.",
        "s",
        minimum=0.0001,
        maximum=10.0,
    ),
    ParameterSpec(
        "max_step_dt",
        "double",
        _TIMING.max_step_dt,
        "A stamp gap or backward jump longer than this re-initialises the filter.",
        "s",
        minimum=0.001,
        maximum=60.0,
    ),
    ParameterSpec(
        "wheel_force_delay",
        "double",
        _TIMING.wheel_force_delay,
        "How long before its header stamp a wheel-force message describes the tyres: 0 "
        "for load-sensing bearings; for forces derived from low-passed accelerations the "
        "filter's group delay (a 2nd-order Butterworth of cutoff fc: sqrt(2)/(2 pi fc), "
        "22 ms at 10 Hz). The estimate of a step is released this much later.",
        "s",
        minimum=0.0,
        maximum=0.5,
        read_only=True,
    ),
    # Input validation.
    ParameterSpec(
        "limits.max_yaw_rate",
        "double",
        _LIMITS.max_yaw_rate,
        "Yaw-rate magnitude beyond which an IMU message is refused.",
        "rad/s",
        minimum=0.01,
    ),
    ParameterSpec(
        "limits.max_speed",
        "double",
        _LIMITS.max_speed,
        "Speed magnitude beyond which a twist message is refused.",
        "m/s",
        minimum=0.1,
    ),
    ParameterSpec(
        "limits.max_force",
        "double",
        _LIMITS.max_force,
        "Fx/Fy magnitude beyond which a wheel-force message is refused.",
        "N",
        minimum=1.0,
    ),
    ParameterSpec(
        "limits.max_vertical_force",
        "double",
        _LIMITS.max_vertical_force,
        "Fz beyond which a wheel-force message is refused.",
        "N",
        minimum=1.0,
    ),
    ParameterSpec(
        "limits.max_steer_angle",
        "double",
        _LIMITS.max_steer_angle,
        "Road-wheel angle magnitude beyond which a steering message is refused.",
        "rad",
        minimum=0.01,
        maximum=1.5,
    ),
    # Inputs (read-only: they are the node's wiring). Relative names resolve in the node's
    # namespace (``__ns:=/car1`` -> /car1/imu/data); the offline replay reads them in the
    # root namespace (``root_topic``), as a bag recorded there names them.
    ParameterSpec("topics.imu", "string", "imu/data", "sensor_msgs/Imu: yaw rate.", read_only=True),
    ParameterSpec(
        "topics.twist",
        "string",
        "vehicle/twist",
        "geometry_msgs/TwistStamped: longitudinal speed.",
        read_only=True,
    ),
    *(
        ParameterSpec(
            f"topics.wheel_forces.{w}",
            "string",
            f"wheel_forces/{w}",
            f"geometry_msgs/WrenchStamped: {w.replace('_', ' ')} tyre forces, wheel frame.",
            read_only=True,
        )
        for w in WHEELS
    ),
    ParameterSpec(
        "topics.steering",
        "string",
        "steering/joint_states",
        "sensor_msgs/JointState: road-wheel angles.",
        read_only=True,
    ),
    ParameterSpec(
        "topics.velocity_sensor",
        "string",
        "vehicle/velocity_sensor",
        "geometry_msgs/TwistStamped: CoG velocity (used by measure_velocity only).",
        read_only=True,
    ),
    ParameterSpec(
        "input_qos",
        "string",
        "sensor_data",
        "QoS of the input subscriptions: 'sensor_data' (best effort, matches "
        "reliable publishers too) or 'reliable'.",
        choices=("sensor_data", "reliable"),
        read_only=True,
    ),
    ParameterSpec(
        "steering.mode",
        "string",
        "per_wheel",
        "'per_wheel': one joint per road wheel; 'ackermann': one mean front angle "
        "spread over the front wheels with Ackermann geometry.",
        choices=("per_wheel", "ackermann"),
        read_only=True,
    ),
    ParameterSpec(
        "steering.joint_names",
        "string_array",
        _STEER_JOINTS,
        "Joint of each road wheel (FL, FR, RL, RR); an absent rear joint means 0.",
        read_only=True,
    ),
    ParameterSpec(
        "steering.ackermann_joint",
        "string",
        "front_steer",
        "Joint with the mean front road-wheel angle (steering.mode 'ackermann').",
        read_only=True,
    ),
    # Outputs.
    ParameterSpec("frame_id", "string", "base_link", "frame_id of the ~/twist output."),
    ParameterSpec(
        "publish_decimation",
        "integer",
        1,
        "Publish every n-th estimate (1 = every step).",
        minimum=1,
        maximum=1000,
    ),
    ParameterSpec(
        "diagnostics_period",
        "double",
        1.0,
        "Period of the /diagnostics message.",
        "s",
        minimum=0.05,
        maximum=60.0,
    ),
    # --- Faults: stream checks, degraded inputs, plausibility, diagnostics windows
    # (read by vehicle_state_estimator/robustness.py from Configuration.values).
    ParameterSpec(
        "stamp_tolerance",
        "double",
        0.1,
        "A stamp ahead of the node's clock or of the other inputs by more than this "
        "(at least sync_window) is refused without blocking the messages after it.",
        "s",
        minimum=0.001,
        maximum=10.0,
    ),
    ParameterSpec(
        "time_jump_confirmations",
        "integer",
        3,
        "Agreeing out-of-line stamps (> max_step_dt) that make a time jump, which "
        "restarts timing and re-initialises the filter; fewer are refused.",
        minimum=2,
        maximum=100,
    ),
    ParameterSpec(
        "min_interval_fraction",
        "double",
        0.5,
        "Messages of one input closer than this fraction of its expected period are "
        "refused (too_close); 0 disables.",
        minimum=0.0,
        maximum=0.95,
    ),
    ParameterSpec(
        "max_steer_rate",
        "double",
        2.0,
        "Fastest plausible road-wheel steer rate: a steering message whose angles moved from "
        "the last accepted one by more than this times their stamp difference plus "
        "steer_step_tolerance is refused (steer_implausible) and the last good value stands "
        "in; refusals for longer than max_step_dt accept the new level. 0 disables.",
        "rad/s",
        minimum=0.0,
        maximum=100.0,
    ),
    ParameterSpec(
        "steer_step_tolerance",
        "double",
        0.02,
        "Steer-angle change allowed between two steering messages on top of max_steer_rate "
        "times their stamp difference (sensor noise).",
        "rad",
        minimum=0.0,
        maximum=1.0,
    ),
    ParameterSpec(
        "frozen_input_time",
        "double",
        0.0,
        "An IMU or wheel-force message whose values (yaw rate and ay; Fx, Fy and Fz) are "
        "those of the input's messages for longer than this is refused (frozen: a stuck "
        "sensor or a logger repeating its last value) until a value changes; a wheel is then "
        "left out, a frozen IMU stops the steps. Noisy sensors never repeat every field; "
        "set 0 (off) for a quantised or sample-and-hold signal.",
        "s",
        minimum=0.0,
        maximum=10.0,
    ),
    ParameterSpec(
        "max_wheel_force_gain",
        "double",
        0.0,
        "Largest left/right gain of an axle's normalised lateral forces Fy/Fz (the ratio "
        "of their variations over the last second, judged while the axle is excited well "
        "above the force noise) before its wheel forces are taken for a wrong calibration: "
        "the filter restarts and that axle's Fy rows are dropped (degraded) until the two "
        "wheels agree again; a negative left/right correlation (a mirrored Fy channel) does "
        "the same. 0 = off, else > 1.",
        minimum=0.0,
        maximum=10.0,
    ),
    ParameterSpec(
        "mirrored_input_check",
        "bool",
        False,
        "Publish nothing (invalid) while one of steering, yaw rate and the sum of the "
        "lateral tyre forces varies against the other two over the last 2 s of cornering "
        "above 5 m/s (a sign convention wrong: positive right instead of left, an IMU "
        "upside down); the reason names the input.",
    ),
    ParameterSpec(
        "input_hold_time",
        "double",
        0.2,
        "Longest use of the last steering / speed value while that input is stale; "
        "after it no estimate is published until the input returns.",
        "s",
        minimum=0.0,
        maximum=5.0,
    ),
    *(
        ParameterSpec(
            f"expected_rate.{name}",
            "double",
            1000.0,
            f"Expected message rate of the {name.replace('_', ' ')} input(s): diagnostics "
            "frequency window, gap count, the too_close interval, and how long a sample "
            "stays fresh for the steps (2.5 periods, 2.5 of the trigger's shortest interval "
            "or sync_window, whichever is longest).",
            "Hz",
            minimum=0.1,
            maximum=1e5,
        )
        for name in ("imu", "twist", "steering", "wheels", "velocity_sensor")
    ),
    ParameterSpec(
        "rate_tolerance",
        "double",
        0.1,
        "Relative band around expected_rate that is OK in the diagnostics.",
        minimum=0.0,
        maximum=1.0,
    ),
    ParameterSpec(
        "rate_window",
        "integer",
        5,
        "Diagnostics periods the rates, refusals and NIS are judged over.",
        minimum=1,
        maximum=100,
    ),
    ParameterSpec(
        "max_sideslip",
        "double",
        0.5,
        "An estimate with a larger |sideslip| is absurd for a road car: not published, "
        "the filter is reset (ERROR).",
        "rad",
        minimum=0.05,
        maximum=1.5,
    ),
    ParameterSpec(
        "hardware_id",
        "string",
        "",
        "hardware_id of the diagnostic statuses ('' = the node's fully qualified name).",
    ),
)

# --- ROS integration (frames of the inputs and of ~/twist) ---------------------------------
_ROS_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "frames.cog_x",
        "double",
        0.0,
        "x of the centre of gravity in the frame_id frame (base_link), positive forward; "
        "~/twist is the CoG velocity moved there: Vy_bl = Vy - r * cog_x (0: base_link "
        "is at the CoG, as in the sample bags; e.g. lr when base_link is the rear axle).",
        "m",
        minimum=-10.0,
        maximum=10.0,
    ),
    ParameterSpec(
        "frames.imu",
        "string",
        "base_link",
        "Expected header.frame_id of the IMU messages (its z axis parallel to base_link's); "
        "a different one is counted and warned about once. '' = not checked.",
    ),
    ParameterSpec(
        "frames.twist",
        "string",
        "base_link",
        "Expected header.frame_id of the speed (twist) messages. '' = not checked.",
    ),
    ParameterSpec(
        "frames.velocity_sensor",
        "string",
        "base_link",
        "Expected header.frame_id of the velocity-sensor messages (a CoG velocity). "
        "'' = not checked.",
    ),
    *(
        ParameterSpec(
            f"frames.wheel_forces.{w}",
            "string",
            f"{w}_wheel",
            f"Expected header.frame_id of the {w.replace('_', ' ')} wheel-force messages "
            "(the wheel frame, x along the wheel heading). '' = not checked.",
        )
        for w in WHEELS
    ),
)
PARAMETERS = (*PARAMETERS, *_ROS_PARAMETERS)

TOPIC_PARAMETERS: dict[str, str] = {
    "imu": "topics.imu",
    "twist": "topics.twist",
    **{f"wheel_{w}": f"topics.wheel_forces.{w}" for w in WHEELS},
    "steering": "topics.steering",
    "velocity_sensor": "topics.velocity_sensor",
}
"""Pipeline input name -> the parameter naming its topic."""

FRAME_PARAMETERS: dict[str, str] = {
    "imu": "frames.imu",
    "twist": "frames.twist",
    "velocity_sensor": "frames.velocity_sensor",
    **{f"wheel_{w}": f"frames.wheel_forces.{w}" for w in WHEELS},
}
"""Pipeline input name -> the parameter with its expected header.frame_id (steering: none)."""


def expected_frames(config: Configuration) -> dict[str, str]:
    """Input name -> the header.frame_id its messages should carry (unchecked ones left out)."""
    return {
        name: config.values[parameter]
        for name, parameter in FRAME_PARAMETERS.items()
        if config.values[parameter]
    }


_TOPIC_NAME = re.compile(r"^(~/|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


def check_topic_name(parameter: str, topic: str) -> None:
    """Refuse a topic name ROS would refuse (empty, '//', a trailing '/', a digit first).

    Raises:
        ValueError: naming ``parameter`` and the value.
    """
    if not isinstance(topic, str) or not _TOPIC_NAME.match(topic):
        raise ValueError(
            f"{parameter}: {topic!r} is not a valid topic name (e.g. 'imu/data' relative "
            "to the node's namespace, or '/imu/data' absolute)"
        )


def root_topic(topic: str, node_name: str = "vehicle_state_estimator") -> str:
    """``topic`` resolved in the root namespace: 'imu/data' -> '/imu/data', '~/x' -> '/node/x'.

    The node resolves its topics in its own namespace (rcl); a bag recorded without a
    namespace names them like this, so the replay and tools use this form.
    """
    if topic.startswith("/"):
        return topic
    if topic.startswith("~/"):
        return f"/{node_name}/{topic[2:]}"
    return f"/{topic}"


SPECS: dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}


@dataclass(frozen=True)
class SteeringInput:
    """How the steering message maps to road-wheel angles."""

    mode: str
    joint_names: tuple[str, ...]
    ackermann_joint: str


@dataclass(frozen=True)
class Configuration:
    """Every validated setting of one estimator instance (filter, timing, inputs, outputs)."""

    filter: Any  # core.FilterSettings
    timing: TimingSettings
    limits: InputLimits
    steering: SteeringInput
    topics: dict[str, str]
    input_qos: str
    frame_id: str
    publish_decimation: int
    diagnostics_period: float
    values: dict[str, Any] = field(repr=False, default_factory=dict)


def defaults() -> dict[str, Any]:
    """Name -> default value of every parameter."""
    return {spec.name: _copy(spec.default) for spec in PARAMETERS}


def _copy(value: Any) -> Any:
    return list(value) if isinstance(value, list | tuple) else value


def _shown(value: Any) -> str:
    """A refused value as the message shows it (``-p name:=`` and ``name:`` give None)."""
    return "an empty value" if value is None else repr(value)


def check_value(spec: ParameterSpec, value: Any) -> Any:
    """Validate one value against its spec; return it normalised (float, list of float ...).

    Raises:
        ValueError: with a reason naming the parameter.
    """
    name = spec.name
    if spec.kind == "double":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{name} must be a number, got {_shown(value)}")
        value = float(value)
        _check_number(name, value, spec)
    elif spec.kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name} must be an integer, got {_shown(value)}")
        _check_number(name, float(value), spec)
    elif spec.kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {_shown(value)}")
    elif spec.kind == "string":
        if not isinstance(value, str):
            raise ValueError(f"{name} must be a string, got {_shown(value)}")
        allowed = spec.allowed()
        if allowed and value not in allowed:
            raise ValueError(f"{name} must be one of {list(allowed)}, got {_shown(value)}")
    elif spec.kind == "double_array":
        if isinstance(value, str) or not isinstance(value, Iterable):
            raise ValueError(f"{name} must be a list of numbers, got {_shown(value)}")
        items = list(value)
        for i, item in enumerate(items):
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise ValueError(f"{name}[{i}] must be a number, got {_shown(item)}")
            _check_number(f"{name}[{i}]", float(item), spec)
        value = [float(item) for item in items]
    elif spec.kind == "string_array":
        if isinstance(value, str) or not isinstance(value, Iterable):
            raise ValueError(f"{name} must be a list of strings, got {_shown(value)}")
        value = [str(item) for item in value]
    return value


def _check_number(name: str, value: float, spec: ParameterSpec) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if spec.minimum is not None and value < spec.minimum:
        raise ValueError(f"{name} = {value:g} is below its minimum {spec.minimum:g}")
    if spec.maximum is not None and value > spec.maximum:
        raise ValueError(f"{name} = {value:g} is above its maximum {spec.maximum:g}")


def _wheel_values(name: str, values: Sequence[float]) -> tuple[float, float, float, float]:
    """One value per wheel (FL, FR, RL, RR); [] -> zeros (ValueError naming ``name``)."""
    if len(values) == 0:
        return (0.0, 0.0, 0.0, 0.0)
    if len(values) != 4:
        raise ValueError(f"{name} has {len(values)} values; needs 4 (FL, FR, RL, RR) or []")
    fl, fr, rl, rr = (float(value) for value in values)
    return fl, fr, rl, rr


def _matrix(name: str, values: Sequence[float], size: int) -> np.ndarray | None:
    """Diagonal (size) or row-major full (size*size) list -> matrix; [] -> None."""
    if len(values) == 0:
        return None
    array = np.asarray(values, dtype=float)
    if array.size == size:
        return np.diag(array)
    if array.size == size * size:
        return array.reshape(size, size)  # FilterSettings checks symmetry and definiteness
    raise ValueError(
        f"{name} has {array.size} values; the model needs {size} (diagonal) or "
        f"{size * size} (full matrix)"
    )


def _other_model_hint(model: str, size: int) -> str:
    """What to say when the state vectors given have ``size`` entries, not ``model``'s."""
    fits = [name for name in model_names() if len(core.state_names(name)) == size]
    if not fits:
        return ""
    return (
        f" for model {model} ({', '.join(core.state_names(model))}); {size} is the state "
        f"of {' / '.join(fits)}: the initial_state, process_noise, initial_covariance and "
        f"measurement_noise given belong to that model. Start from config/bicycle.yaml or "
        f"config/four_wheel.yaml for the model you choose, or set those four to [] for "
        f"{model}'s published defaults"
    )


def _measurement_noise(
    v: Mapping[str, Any], base: Any, base_names: Sequence[str], names: Sequence[str]
) -> np.ndarray:
    """R of the variant: the base R with the velocity row inserted where the model has it."""
    default = base.measurement_noise
    given = _matrix("measurement_noise", v["measurement_noise"], len(base_names))
    velocity = v["velocity_measurement_noise"]
    if len(velocity) > 1:
        raise ValueError(f"velocity_measurement_noise takes one value, got {len(velocity)}")
    if given is None and not velocity:
        return default
    base_index = [names.index(name) for name in base_names]
    r = np.array(default, dtype=float)
    if given is not None:
        r[np.ix_(base_index, base_index)] = given
    extra = [i for i, name in enumerate(names) if name not in base_names]
    if extra and velocity:
        r[extra[0], :] = 0.0
        r[:, extra[0]] = 0.0
        r[extra[0], extra[0]] = velocity[0]
    return r


def _group(cls: Any, prefix: str, v: Mapping[str, Any]) -> Any:
    """``cls`` built from the parameters ``prefix + field`` (fields without one: default)."""
    return cls(**{f.name: v[prefix + f.name] for f in fields(cls) if prefix + f.name in SPECS})


def build_configuration(values: Mapping[str, Any]) -> Configuration:
    """Validate a complete set of parameter values and build the typed settings.

    Unknown names and missing names are errors; every value is checked against its
    spec, then the filter settings are validated as a whole.

    Raises:
        ValueError: the first problem found, naming the parameter.
    """
    unknown = sorted(set(values) - set(SPECS))
    if unknown:
        raise ValueError("; ".join(unknown_name_message(name) for name in unknown))
    v = defaults()
    for name, value in values.items():
        v[name] = check_value(SPECS[name], value)

    model, variant = v["model"], v["measure_velocity"]
    base = core.default_settings(model, measure_velocity=variant)
    n = len(core.state_names(model))
    base_names = core.measurement_names(model, False)
    names = core.measurement_names(model, variant)
    initial_state = base.initial_state
    if v["initial_state"]:
        if len(v["initial_state"]) != n:
            raise ValueError(
                f"initial_state has {len(v['initial_state'])} values; needs {n}"
                + _other_model_hint(model, len(v["initial_state"]))
            )
        initial_state = np.asarray(v["initial_state"], dtype=float)
    q = _matrix("process_noise", v["process_noise"], n)
    r = _measurement_noise(v, base, base_names, names)
    p0 = _matrix("initial_covariance", v["initial_covariance"], n)
    if len(v["steering.joint_names"]) != 4:
        raise ValueError("steering.joint_names needs 4 names (FL, FR, RL, RR)")
    if v["steering.mode"] == "per_wheel" and not all(v["steering.joint_names"][:2]):
        raise ValueError("steering.joint_names: the front joints need names")

    scalars = {  # FilterSettings fields named as their parameter (matrices: above)
        f.name: v[f.name]
        for f in fields(core.FilterSettings)
        if f.name in SPECS and SPECS[f.name].kind != "double_array"
    }
    filter_settings = core.FilterSettings(
        **scalars,
        vehicle=_group(core.VehicleParameters, "vehicle.", v),
        ukf=_group(core.UkfScaling, "ukf.", v),
        process_noise=base.process_noise if q is None else q,
        measurement_noise=r,
        initial_state=initial_state,
        initial_covariance=base.initial_covariance if p0 is None else p0,
        lateral_force_offsets=_wheel_values("lateral_force_offsets", v["lateral_force_offsets"]),
        backend=v["ukf_backend"],
    )
    timing = _group(TimingSettings, "", v)
    limits = _group(InputLimits, "limits.", v)
    for parameter in TOPIC_PARAMETERS.values():
        check_topic_name(parameter, v[parameter])
    topics = {name: root_topic(v[parameter]) for name, parameter in TOPIC_PARAMETERS.items()}
    return Configuration(
        filter=filter_settings,
        timing=timing,
        limits=limits,
        steering=SteeringInput(
            v["steering.mode"], tuple(v["steering.joint_names"]), v["steering.ackermann_joint"]
        ),
        topics=topics,
        input_qos=v["input_qos"],
        frame_id=v["frame_id"],
        publish_decimation=v["publish_decimation"],
        diagnostics_period=v["diagnostics_period"],
        values=v,
    )


def read_only_changes(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """Names of read-only parameters whose value differs between ``old`` and ``new``."""
    return [
        name
        for name, spec in SPECS.items()
        if spec.read_only and name in new and name in old and new[name] != old[name]
    ]


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested YAML mapping -> dotted names (``{'vehicle': {'mass': 1}}`` -> ``vehicle.mass``)."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


class _Yaml12FloatLoader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-13`` as a float, as YAML 1.2 and rcl's parser do."""


_Yaml12FloatLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+][0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def _node_key_pattern(key: str) -> re.Pattern[str]:
    """A parameter-file key as rcl reads it -> regex over fully qualified node names.

    ``/**`` matches every node, ``*`` one name segment, ``**`` any number of segments;
    a key without a leading '/' is taken from the root (``node`` = ``/node``).
    """
    parts = key.strip("/").split("/") if key.strip("/") else []
    pattern = ""
    for part in parts:
        if part == "**":
            pattern += "(/[^/]+)*"
        else:
            pattern += "/" + re.escape(part).replace(r"\*", "[^/]*")
    return re.compile(f"^{pattern}$")


def fully_qualified_name(node_name: str, namespace: str = "/") -> str:
    """'/car1', 'vse' -> '/car1/vse' (the name rcl matches parameter-file keys against)."""
    return f"{'/' + namespace.strip('/') if namespace.strip('/') else ''}/{node_name}"


class NotAParameterFile(ValueError):
    """A YAML file whose top level is not a mapping (a text, a list): no node sections."""


def split_node_name(name: str) -> tuple[str, str]:
    """'/car1/vse' -> ('vse', '/car1'); 'vse' -> ('vse', '/') (node name, namespace).

    Raises:
        ValueError: an empty name or one ending in '/'.
    """
    text = name.strip()
    if not text or text.endswith("/"):
        raise ValueError(
            f"node name {name!r}: give the node's name, e.g. /car1/vehicle_state_estimator"
        )
    namespace, _, node = ("/" + text.lstrip("/")).rpartition("/")
    return node, namespace or "/"


def node_section_keys(path: str | Path) -> list[str]:
    """The keys of a ROS 2 parameter file's sections that hold ``ros__parameters``."""
    with open(path, encoding="utf-8") as stream:
        document = yaml.load(stream, Loader=_Yaml12FloatLoader) or {}
    if not isinstance(document, Mapping):
        return []
    return [
        key
        for key, section in document.items()
        if isinstance(key, str)
        and isinstance(section, Mapping)
        and isinstance(section.get("ros__parameters"), Mapping)
    ]


def load_yaml(
    path: str | Path, node_name: str = "vehicle_state_estimator", namespace: str = "/"
) -> dict[str, Any]:
    """Read the ``ros__parameters`` that apply to ``namespace/node_name`` from a ROS 2 YAML.

    Every section whose key matches the node applies, in file order (a later one wins),
    as with ``--params-file``: ``/**``, ``vehicle_state_estimator``,
    ``/car1/vehicle_state_estimator``, ``/car1/*``, ``/**/vehicle_state_estimator`` ...

    Raises:
        NotAParameterFile: the file's top level is not a mapping (rcl takes such a file
            without a word, and the node would run on its defaults).
        ValueError: no section of the file applies to the node.
    """
    with open(path, encoding="utf-8") as stream:
        document = yaml.load(stream, Loader=_Yaml12FloatLoader) or {}
    if not isinstance(document, Mapping):
        kind = {str: "text", list: "list"}.get(type(document), type(document).__name__)
        raise NotAParameterFile(
            f"{path}: not a ROS 2 parameter file (its top level is a {kind}, not node names "
            "with ros__parameters, e.g. '/**:')"
        )
    fqn = fully_qualified_name(node_name, namespace)
    values: dict[str, Any] = {}
    found = False
    for key, section in document.items():
        if not isinstance(key, str) or not _node_key_pattern(key).match(fqn):
            continue
        if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
            values.update(flatten(section["ros__parameters"]))
            found = True
    if not found:
        raise ValueError(
            f"{path}: no 'ros__parameters' section applies to node {fqn} "
            "(use the key '/**' for any node, or the node's name)"
        )
    values.pop("use_sim_time", None)
    return values


def suggest_names(name: str, limit: int = 3) -> list[str]:
    """Parameter names close to ``name``: the dotted names ending in it, then difflib's."""
    ending = [n for n in SPECS if n.split(".")[-1] == name or n.endswith(f".{name}")]
    close = difflib.get_close_matches(name, list(SPECS), n=limit, cutoff=0.6)
    leaves = {n.split(".")[-1]: n for n in SPECS}
    close += [leaves[m] for m in difflib.get_close_matches(name, list(leaves), n=limit)]
    return list(dict.fromkeys(ending + close))[:limit]


def unknown_name_message(name: str) -> str:
    """'unknown parameter 'mass' (did you mean vehicle.mass?)', for every user-facing check."""
    suggestions = suggest_names(name)
    hint = f"; did you mean {' or '.join(suggestions)}?" if suggestions else ""
    return f"unknown parameter {name!r}{hint} (names are dotted, e.g. vehicle.mass)"


def parse_override(text: str) -> tuple[str, Any]:
    """``name=value`` (value in YAML syntax) -> (name, value).

    Raises:
        ValueError: no '=' or unknown name (with the closest names as a hint).
    """
    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ValueError(f"--set expects name=value, got {text!r}")
    if name not in SPECS:
        raise ValueError(f"--set: {unknown_name_message(name)}")
    return name, yaml_value(raw)


def yaml_value(text: str) -> Any:
    """One parameter value in YAML syntax, read as rcl reads it (``1e-3`` a float).

    Raises:
        yaml.YAMLError: ``text`` is not YAML.
    """
    return yaml.load(text, Loader=_Yaml12FloatLoader)


def markdown_table() -> str:
    """The README's parameter table (name, type, default, units, range, live, meaning)."""
    rows = [
        "| name | type | default | units | range | live | meaning |",
        "|---|---|---|---|---|---|---|",
    ]
    for spec in PARAMETERS:
        if spec.choices:
            span = " \\| ".join(spec.choices)
        elif spec.minimum is not None or spec.maximum is not None:
            low = "" if spec.minimum is None else f"{spec.minimum:g}"
            high = "" if spec.maximum is None else f"{spec.maximum:g}"
            span = f"[{low}, {high}]"
        else:
            span = ""
        default = spec.default if not isinstance(spec.default, float) else f"{spec.default:g}"
        rows.append(
            f"| `{spec.name}` | {spec.kind} | `{default}` | {spec.units} | {span} | "
            f"{'no' if spec.read_only else 'yes'} | {spec.description} |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())
