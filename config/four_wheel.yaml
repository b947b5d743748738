# Generic starting configuration, four-wheel UKF (model four_wheel_friction):
# fill in the vehicle block (mass, yaw inertia, axle distances, tracks) of
# your car; the noise levels and adaptation settings were chosen on one
# simulated car and checked on two others (docs/accuracy.md).
# Every parameter: meaning, units, range, default; see README 'Parameters'.
/**:
  ros__parameters:

    # Vehicle model of the UKF: 'bicycle' (single-track, state [beta, r, Caf, Car]) or
    # 'four_wheel' (two-track, 11 states). One of: bicycle, four_wheel, bicycle_load,
    # four_wheel_load, bicycle_friction, four_wheel_friction. Default: "four_wheel".
    # Read-only (set at start-up).
    model: "four_wheel_friction"

    # Measurement variant that also uses the velocity sensor: bicycle measures beta =
    # atan2(vy, vx), four-wheel measures Vy. Needed on steady circles. Default: false.
    # Read-only (set at start-up).
    measure_velocity: false

    # UKF implementation: 'numba' (compiled, for 1 kHz), 'numpy' (vectorised, readable),
    # 'filterpy' (reference, ~40x slower). One of: numba, numpy, filterpy. Default:
    # "numba". Read-only (set at start-up).
    ukf_backend: "numba"

    vehicle:

      # Total vehicle mass m. Units: kg. Range: [1.0, 100000.0]. Default: 1530.0. Can be
      # changed live.
      mass: 1530.0

      # Yaw moment of inertia Iz about the CoG. Units: kg m^2. Range: [1.0, 1000000.0].
      # Default: 2315.3. Can be changed live.
      yaw_inertia: 2315.3

      # Distance lf from the CoG to the front axle. Units: m. Range: [0.01, 10.0]. Default:
      # 1.11. Can be changed live.
      cog_to_front_axle: 1.11

      # Distance lr from the CoG to the rear axle. Units: m. Range: [0.01, 10.0]. Default:
      # 1.67. Can be changed live.
      cog_to_rear_axle: 1.67

      # Front track width Ef (four-wheel model). Units: m. Range: [0.1, 5.0]. Default: 1.55.
      # Can be changed live.
      track_front: 1.55

      # Rear track width Er (four-wheel model). Units: m. Range: [0.1, 5.0]. Default: 1.55.
      # Can be changed live.
      track_rear: 1.55

      # Tyre relaxation length sigma of the four-wheel Fy states, tau = sigma/Vx; 0 = the
      # study's instantaneous tyre. Units: m. Range: [0.0, 5.0]. Default: 0.0. Can be changed
      # live.
      relaxation_length: 0.0

      # Friction coefficient mu of the force-peak tyre of the load-aware models; for the
      # *_friction models the prior of the estimated mu (its initial value and what
      # friction_reversion_time pulls it back to): about 1.0 for passenger-car tyres on a dry
      # road, more for racing tyres. Range: [0.05, 3.0]. Default: 1.0. Can be changed live.
      tyre_friction: 1.0

      # Shape factor Cs of the load-aware models' tyre Fy = mu Fz sin(Cs atan(C a/(Cs mu
      # Fz))). Range: [1.0, 1.99]. Default: 1.35. Can be changed live.
      tyre_shape: 1.35

    ukf:

      # Merwe sigma-point spread alpha. Range: [1e-06, 1.0]. Default: 0.001. Can be changed
      # live.
      alpha: 0.001

      # Merwe prior-distribution parameter beta (2 is optimal for Gaussians). Range: [0.0,
      # 10.0]. Default: 2.0. Can be changed live.
      beta: 2.0

      # Merwe secondary scaling kappa. Range: [-10.0, 10.0]. Default: 0.0. Can be changed
      # live.
      kappa: 0.0

    # Process noise Q per nominal sample time, in state order: diagonal (n) or full
    # row-major (n*n); scaled by dt/nominal_sample_time. [] = the study's published default
    # (docs/models.md). Units: state units^2. Range: [0.0, None]. Default: []. Can be
    # changed live.
    process_noise: [5.55e-05, 1.0e-13, 1.53e-07, 0.0001, 0.0001, 0.0001, 0.0001, 0.02, 0.02, 0.02, 0.02, 1.0e-07]

    # Measurement noise R of the base measurements (bicycle [r, Fyf, Fyr]; four-wheel [Vx,
    # r, FyFL, FyFR, FyRL, FyRR]): diagonal (m) or full row-major (m*m). [] = the study's
    # published default (docs/models.md). Units: measurement units^2. Range: [0.0, None].
    # Default: []. Can be changed live.
    measurement_noise: [0.001, 0.001, 6345.8, 6345.8, 6345.8, 6345.8]

    # Variance of the velocity-sensor row of measure_velocity: bicycle beta (rad^2),
    # four-wheel Vy ((m/s)^2); one value, [] = model default. Kept apart from
    # measurement_noise so that switching the variant needs no other change. Units: rad^2
    # or (m/s)^2. Range: [0.0, None]. Default: []. Can be changed live.
    velocity_measurement_noise: []

    # Initial state in state order; speed-like states are re-initialised from the first
    # measurements; the *_friction models' mu entry is vehicle.tyre_friction. [] = model
    # default. Units: state units. Default: []. Can be changed live.
    initial_state: [20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 20.0, 20.0, 20.0, 20.0, 1.0]

    # Initial covariance P0: diagonal (n) or full row-major (n*n). [] = default. Units:
    # state units^2. Range: [0.0, None]. Default: []. Can be changed live.
    initial_covariance: [1.0, 0.25, 0.010000000000000002, 250000.0, 250000.0, 250000.0, 250000.0, 25.0, 25.0, 25.0, 25.0, 0.0025000000000000005]

    # Sample time the Q values refer to, and dt of the first step. Units: s. Range: [1e-05,
    # 1.0]. Default: 0.001. Can be changed live.
    nominal_sample_time: 0.001

    # Below this longitudinal speed (or reversing) the filter holds. Units: m/s. Range:
    # [0.1, 50.0]. Default: 1.0. Can be changed live.
    min_speed: 1.0

    # After the filter held (speed below min_speed, no speed, a non-finite input) for
    # longer than this, its next step re-initialises velocity, yaw rate and tyre forces
    # from the measurements with the initial covariance, as a first step does; the
    # stiffness, mu and the noise adaptation keep what they learnt. 0 = never (go on from
    # the held state). 0.5 s: the max_step_dt after which an input outage restarts. Units:
    # s. Range: [0.0, 60.0]. Default: 0.5. Can be changed live.
    resume_after_hold: 0.5

    # Lower clamp of a tyre's cornering stiffness (an axle: twice). Units: N/rad. Range:
    # [1.0, 10000000.0]. Default: 1000.0. Can be changed live.
    stiffness_min: 6000.0

    # Upper clamp of a tyre's cornering stiffness (an axle: twice). Units: N/rad. Range:
    # [1.0, 100000000.0]. Default: 1000000.0. Can be changed live.
    stiffness_max: 240000.0

    # Slip angle every axle must exceed for the stiffness to count as observable. Units:
    # rad. Range: [0.0, 0.2]. Default: 0.003490658503988659. Can be changed live.
    observability_slip_threshold: 0.0026

    # While an axle's slip angle is below observability_slip_threshold, zero the Kalman
    # gain of its stiffness states (they keep their value), once it has stayed below it for
    # observability_dwell_time. Default: false. Can be changed live.
    freeze_unobservable_stiffness: true

    # With freeze_unobservable_stiffness: how long an axle's slip angle must stay below
    # observability_slip_threshold before its stiffness is frozen; a lane change's zero
    # crossings are shorter, a corner's exit onto a straight is not. Units: s. Range: [0.0,
    # 10.0]. Default: 0.0. Can be changed live.
    observability_dwell_time: 0.2

    # Zero error of the measured front road-wheel angles (measured = true + offset), taken
    # off them before the filter; a steering sensor's zero a few tenths of a degree off
    # biases the sideslip by about as much. Units: rad. Range: [-0.05, 0.05]. Default: 0.0.
    # Can be changed live.
    steering_offset: 0.0

    # Bias of the gyro's yaw rate (measured = true + bias), taken off it before the filter
    # (read it at standstill). Units: rad/s. Range: [-0.1, 0.1]. Default: 0.0. Can be
    # changed live.
    yaw_rate_bias: 0.0

    # Learn what remains of the front steering offset online, where both axles carry almost
    # no lateral force (abs(sum Fy) < 2 % of the axle load above 5 m/s: the slip angles are
    # ~0, so the front wheels point along atan(L r / Vx)): the mean of those samples, an
    # exponential one of this time constant once this much time has been seen; kept through
    # holds, started again by a filter reset. 0 = off (steering_offset only). The offset in
    # use is in the diagnostics (steering_offset_deg). Units: s. Range: [0.0, 3600.0].
    # Default: 0.0. Can be changed live.
    steering_offset_learning_time: 30.0

    # Learn what remains of the gyro's yaw-rate bias online, where both axles have carried
    # almost no lateral force for 0.3 s (abs(sum Fy) < 2 % of the axle load above 5 m/s:
    # driving straight or nearly, so the true yaw rate is ay / Vx with ay from the forces):
    # the mean of the yaw rate less ay / Vx there, shrunk towards 0 while it is noisier
    # than a typical bias, an exponential one of this time constant once this much time has
    # been seen; kept through holds, started again by a filter reset. 0 = off
    # (yaw_rate_bias only), the default: it pays on logs with straights (a biased gyro's
    # laps back to their clean figures) but costs short clean runs at 100 Hz up to 0.13
    # deg. The bias in use is in the diagnostics (yaw_rate_bias_deg_s). Units: s. Range:
    # [0.0, 3600.0]. Default: 0.0. Can be changed live.
    yaw_rate_bias_learning_time: 0.0

    # Learn the gyro's yaw-rate bias while the car stands still (measured abs(Vx) <= 0.05
    # m/s for 1 s, in the held steps below min_speed, no axle carrying more than 5 % of its
    # load laterally where loads are measured): the true yaw rate is 0 there, so the bias
    # is the mean yaw rate, shrunk towards 0 while it is noisier than a typical bias; an
    # exponential mean of this time constant once this much time has been seen. Taken off
    # the yaw rate when driving on; kept through filter resets. 0 = off (yaw_rate_bias
    # only). The bias in use is in the diagnostics (yaw_rate_bias_deg_s). Units: s. Range:
    # [0.0, 3600.0]. Default: 0.0. Can be changed live.
    yaw_rate_bias_standstill_time: 30.0

    # Learn each wheel's lateral-force zero error (a load-sensing bearing's Fy offset)
    # while the car drives straight, and take it off the measured Fy: the mean Fy beyond
    # the steady balance of the yaw rate, over straight driving judged from the yaw rate
    # and steering alone (abs(low-passed r) Vx below 0.05 g and the front wheels steady
    # within 0.06 deg for 0.3 s, above 5 m/s); an exponential mean of this time constant
    # once this much time has been seen. Taken off once 2 s of straight driving have been
    # learnt from, and only above a knee of 150 N (a healthy car's straight-line forces of
    # some tens of N stay). A front-left Fy 300 N off otherwise takes a road lap's sideslip
    # degrees off. Forgotten at a filter reset. 0 = off. A crossfall or crosswind on a long
    # straight counts as an offset too, for this time constant. The offsets in use are in
    # the diagnostics (fy_offset_fl_n ... fy_offset_rr_n) and REPORT.json
    # (lateral_force_offsets_n). Units: s. Range: [0.0, 3600.0]. Default: 0.0. Can be
    # changed live.
    lateral_force_offset_learning_time: 30.0

    # Each wheel's lateral-force zero error, FL FR RL RR (measured Fy = true + offset),
    # taken off the measured Fy in the filter step (the input checks read the forces as
    # measured); with lateral_force_offset_learning_time the learner learns what remains. A
    # bearing's zero read at a standstill on a level floor, or what vse-replay's note
    # reports was learnt on a log (the start of every log is then corrected too). [] =
    # none, as the zeros. Units: N. Range: [-3000.0, 3000.0]. Default: [0.0, 0.0, 0.0,
    # 0.0]. Can be changed live.
    lateral_force_offsets: [0.0, 0.0, 0.0, 0.0]

    # Take the vehicle mass of the process model's lateral and longitudinal balances from
    # the measured wheel loads, sum Fz / g, averaged over this time (a running mean at
    # first), instead of vehicle.mass: a car 3 % heavier than vehicle.mass (a passenger,
    # fuel) otherwise shifts a steady-state sideslip by about 1.2 deg. Steps without four
    # loads, or whose sum is outside 0.5-2 times vehicle.mass g, keep the average; kept
    # through filter resets. 0 = off (vehicle.mass). Leave it 0 for a car with aerodynamic
    # downforce or lift above ~1 % of its weight, and where the loads are not measured
    # (derived from accelerations with vehicle.mass, they only give it back). The mass in
    # use is in the diagnostics (mass_kg). Units: s. Range: [0.0, 3600.0]. Default: 0.0.
    # Can be changed live.
    mass_from_loads_time: 10.0

    # k: the yaw-rate entry of process_noise holds for a gyro sampled every
    # nominal_sample_time; for a gyro sampled every T (measured between its samples, at
    # most 0.1 s) it is scaled by (T / nominal_sample_time)^k. Less yaw-rate random walk
    # passes less gyro noise into the slip angles, which biases the stiffness low in steady
    # cornering; a slower gyro needs more to follow the yaw rate. 0 = the value as
    # configured at any gyro rate. Range: [0.0, 1.0]. Default: 0.0. Can be changed live.
    yaw_rate_noise_interval_exponent: 0.0

    # Excitation-aware stiffness adaptation: window over which the variation of the
    # kinematic axle slips is measured; the stiffness process noise is scaled by the
    # excitation and its gain frozen below excitation_freeze_below. 0 = off. Units: s.
    # Range: [0.0, 5.0]. Default: 0.0. Can be changed live.
    excitation_window: 1.0

    # Range of the low-passed kinematic axle slip within the window, beyond what its
    # measurement noise alone spans (9 noise standard deviations, estimated online), that
    # counts as full excitation. Units: rad. Range: [1e-06, 0.2]. Default: 0.002. Can be
    # changed live.
    excitation_reference: 0.002

    # Low-pass time constant of the kinematic axle slips of the excitation monitor. Units:
    # s. Range: [0.0, 5.0]. Default: 0.1. Can be changed live.
    excitation_filter_time: 0.1

    # Below this excitation the Kalman gain of the stiffness states is zeroed and the
    # stiffness counts as unobservable. Range: [0.0, 1.0]. Default: 0.5. Can be changed
    # live.
    excitation_freeze_below: 0.5

    # Adaptive measurement noise: time constant of the per-row R scale that follows the
    # innovation variance (numba backend). 0 = off. Units: s. Range: [0.0, 100.0]. Default:
    # 0.0. Can be changed live.
    adaptive_noise_time_constant: 1.0

    # Largest factor the adaptive measurement noise may put on R. Range: [1.0, 1000000.0].
    # Default: 1000.0. Can be changed live.
    adaptive_noise_max_scale: 1000.0

    # Coloured measurement noise (forces derived from filtered accelerations): low-pass
    # time constant of the adaptive R's colour factor, which raises a row's R by how much
    # its innovations are correlated over this time. 0 = off (white noise); no effect while
    # adaptive_noise_time_constant is 0. Units: s. Range: [0.0, 10.0]. Default: 0.0. Can be
    # changed live.
    adaptive_noise_colour_time: 0.01

    # Low-pass time constant of the measured wheel loads read by the load-aware models.
    # Units: s. Range: [0.0, 1.0]. Default: 0.0. Can be changed live.
    load_filter_time: 0.05

    # Chi-square gate per measurement row: a row whose innovation exceeds this many
    # standard deviations of its predicted innovation (y^2 > gate^2 S_rr) is left out of
    # that update, counted in the diagnostics (numba backend). 0 = off. Range: [0.0,
    # 100.0]. Default: 0.0. Can be changed live.
    innovation_gate: 5.0

    # A row refused by the innovation gate for longer than this is taken again, so a filter
    # that drifted away re-converges instead of refusing its measurements for good. Units:
    # s. Range: [0.0, 10.0]. Default: 0.1. Can be changed live.
    innovation_gate_max_time: 0.1

    # Models with the road friction mu as a state (*_friction): mu's Kalman gain is zeroed,
    # and friction_reversion_time pulls it back, while the most saturated tyre's estimated
    # saturation (0 linear .. 1 at the force peak) is below this. 0 = off (the default: on
    # the Ford limit run, mu 0.5, thresholds 0.2-0.5 kept mu near 1 and cost up to 0.27
    # deg; docs/accuracy.md). Range: [0.0, 1.0]. Default: 0.0. Can be changed live.
    friction_adapt_saturation: 0.0

    # Models with mu as a state: time constant of mu's pull back to its initial value
    # (initial_state), every step unless friction_adapt_saturation lets mu adapt. Near the
    # limit the measurements hold mu at the road's against it; in the moderately nonlinear
    # range it stops mu drifting below the road's (docs/accuracy.md). 0 = off. Units: s.
    # Range: [0.0, 1000.0]. Default: 15.0. Can be changed live.
    friction_reversion_time: 15.0

    # Input whose header stamps define the filter steps. One of: imu, twist, steering,
    # wheel_front_left, wheel_front_right, wheel_rear_left, wheel_rear_right. Default:
    # "imu". Can be changed live.
    trigger: "imu"

    # A sample older than this at a step is stale (its rows are dropped). Units: s. Range:
    # [0.0001, 10.0]. Default: 0.05. Can be changed live.
    sensor_timeout: 0.05

    # Longest wait, in message time, for the other inputs of a step. Raise it (e.g. to 2 s)
    # when a player publishes faster than real time and the topics arrive out of step by
    # more than the live default. Units: s. Range: [0.0001, 10.0]. Default: 0.005. Can be
    # changed live.
    sync_window: 0.005

    # A stamp gap or backward jump longer than this re-initialises the filter. Units: s.
    # Range: [0.001, 60.0]. Default: 0.5. Can be changed live.
    max_step_dt: 0.5

    # How long before its header stamp a wheel-force message describes the tyres: 0 for
    # load-sensing bearings; for forces derived from low-passed accelerations the filter's
    # group delay (a 2nd-order Butterworth of cutoff fc: sqrt(2)/(2 pi fc), 22 ms at 10
    # Hz). The estimate of a step is released this much later. Units: s. Range: [0.0, 0.5].
    # Default: 0.0. Read-only (set at start-up).
    wheel_force_delay: 0.0

    limits:

      # Yaw-rate magnitude beyond which an IMU message is refused. Units: rad/s. Range:
      # [0.01, None]. Default: 3.0. Can be changed live.
      max_yaw_rate: 3.0

      # Speed magnitude beyond which a twist message is refused. Units: m/s. Range: [0.1,
      # None]. Default: 90.0. Can be changed live.
      max_speed: 90.0

      # Fx/Fy magnitude beyond which a wheel-force message is refused. Units: N. Range: [1.0,
      # None]. Default: 30000.0. Can be changed live.
      max_force: 30000.0

      # Fz beyond which a wheel-force message is refused. Units: N. Range: [1.0, None].
      # Default: 40000.0. Can be changed live.
      max_vertical_force: 40000.0

      # Road-wheel angle magnitude beyond which a steering message is refused. Units: rad.
      # Range: [0.01, 1.5]. Default: 0.8. Can be changed live.
      max_steer_angle: 0.8

    topics:

      # sensor_msgs/Imu: yaw rate. Default: "imu/data". Read-only (set at start-up).
      imu: "imu/data"

      # geometry_msgs/TwistStamped: longitudinal speed. Default: "vehicle/twist". Read-only
      # (set at start-up).
      twist: "vehicle/twist"

      wheel_forces:

        # geometry_msgs/WrenchStamped: front left tyre forces, wheel frame. Default:
        # "wheel_forces/front_left". Read-only (set at start-up).
        front_left: "wheel_forces/front_left"

        # geometry_msgs/WrenchStamped: front right tyre forces, wheel frame. Default:
        # "wheel_forces/front_right". Read-only (set at start-up).
        front_right: "wheel_forces/front_right"

        # geometry_msgs/WrenchStamped: rear left tyre forces, wheel frame. Default:
        # "wheel_forces/rear_left". Read-only (set at start-up).
        rear_left: "wheel_forces/rear_left"

        # geometry_msgs/WrenchStamped: rear right tyre forces, wheel frame. Default:
        # "wheel_forces/rear_right". Read-only (set at start-up).
        rear_right: "wheel_forces/rear_right"

      # sensor_msgs/JointState: road-wheel angles. Default: "steering/joint_states".
      # Read-only (set at start-up).
      steering: "steering/joint_states"

      # geometry_msgs/TwistStamped: CoG velocity (used by measure_velocity only). Default:
      # "vehicle/velocity_sensor". Read-only (set at start-up).
      velocity_sensor: "vehicle/velocity_sensor"

    # QoS of the input subscriptions: 'sensor_data' (best effort, matches reliable
    # publishers too) or 'reliable'. One of: sensor_data, reliable. Default: "sensor_data".
    # Read-only (set at start-up).
    input_qos: "sensor_data"

    steering:

      # 'per_wheel': one joint per road wheel; 'ackermann': one mean front angle spread over
      # the front wheels with Ackermann geometry. One of: per_wheel, ackermann. Default:
      # "per_wheel". Read-only (set at start-up).
      mode: "per_wheel"

      # Joint of each road wheel (FL, FR, RL, RR); an absent rear joint means 0. Default:
      # ["front_left_steer", "front_right_steer", "rear_left_steer", "rear_right_steer"].
      # Read-only (set at start-up).
      joint_names: ["front_left_steer", "front_right_steer", "rear_left_steer", "rear_right_steer"]

      # Joint with the mean front road-wheel angle (steering.mode 'ackermann'). Default:
      # "front_steer". Read-only (set at start-up).
      ackermann_joint: "front_steer"

    # frame_id of the ~/twist output. Default: "base_link". Can be changed live.
    frame_id: "base_link"

    # Publish every n-th estimate (1 = every step). Range: [1, 1000]. Default: 1. Can be
    # changed live.
    publish_decimation: 1

    # Period of the /diagnostics message. Units: s. Range: [0.05, 60.0]. Default: 1.0. Can
    # be changed live.
    diagnostics_period: 1.0

    # A stamp ahead of the node's clock or of the other inputs by more than this (at least
    # sync_window) is refused without blocking the messages after it. Units: s. Range:
    # [0.001, 10.0]. Default: 0.1. Can be changed live.
    stamp_tolerance: 0.1

    # Agreeing out-of-line stamps (> max_step_dt) that make a time jump, which restarts
    # timing and re-initialises the filter; fewer are refused. Range: [2, 100]. Default: 3.
    # Can be changed live.
    time_jump_confirmations: 3

    # Messages of one input closer than this fraction of its expected period are refused
    # (too_close); 0 disables. Range: [0.0, 0.95]. Default: 0.5. Can be changed live.
    min_interval_fraction: 0.5

    # Fastest plausible road-wheel steer rate: a steering message whose angles moved from
    # the last accepted one by more than this times their stamp difference plus
    # steer_step_tolerance is refused (steer_implausible) and the last good value stands
    # in; refusals for longer than max_step_dt accept the new level. 0 disables. Units:
    # rad/s. Range: [0.0, 100.0]. Default: 2.0. Can be changed live.
    max_steer_rate: 2.0

    # Steer-angle change allowed between two steering messages on top of max_steer_rate
    # times their stamp difference (sensor noise). Units: rad. Range: [0.0, 1.0]. Default:
    # 0.02. Can be changed live.
    steer_step_tolerance: 0.02

    # An IMU or wheel-force message whose values (yaw rate and ay; Fx, Fy and Fz) are those
    # of the input's messages for longer than this is refused (frozen: a stuck sensor or a
    # logger repeating its last value) until a value changes; a wheel is then left out, a
    # frozen IMU stops the steps. Noisy sensors never repeat every field; set 0 (off) for a
    # quantised or sample-and-hold signal. Units: s. Range: [0.0, 10.0]. Default: 0.0. Can
    # be changed live.
    frozen_input_time: 0.1

    # Largest left/right gain of an axle's normalised lateral forces Fy/Fz (the ratio of
    # their variations over the last second, judged while the axle is excited well above
    # the force noise) before its wheel forces are taken for a wrong calibration: the
    # filter restarts and that axle's Fy rows are dropped (degraded) until the two wheels
    # agree again; a negative left/right correlation (a mirrored Fy channel) does the same.
    # 0 = off, else > 1. Range: [0.0, 10.0]. Default: 0.0. Can be changed live.
    max_wheel_force_gain: 1.8

    # Publish nothing (invalid) while one of steering, yaw rate and the sum of the lateral
    # tyre forces varies against the other two over the last 2 s of cornering above 5 m/s
    # (a sign convention wrong: positive right instead of left, an IMU upside down); the
    # reason names the input. Default: false. Can be changed live.
    mirrored_input_check: true

    # Longest use of the last steering / speed value while that input is stale; after it no
    # estimate is published until the input returns. Units: s. Range: [0.0, 5.0]. Default:
    # 0.2. Can be changed live.
    input_hold_time: 0.2

    expected_rate:

      # Expected message rate of the imu input(s): diagnostics frequency window, gap count,
      # the too_close interval, and how long a sample stays fresh for the steps (2.5 periods,
      # 2.5 of the trigger's shortest interval or sync_window, whichever is longest). Units:
      # Hz. Range: [0.1, 100000.0]. Default: 1000.0. Can be changed live.
      imu: 1000.0

      # Expected message rate of the twist input(s): diagnostics frequency window, gap count,
      # the too_close interval, and how long a sample stays fresh for the steps (2.5 periods,
      # 2.5 of the trigger's shortest interval or sync_window, whichever is longest). Units:
      # Hz. Range: [0.1, 100000.0]. Default: 1000.0. Can be changed live.
      twist: 1000.0

      # Expected message rate of the steering input(s): diagnostics frequency window, gap
      # count, the too_close interval, and how long a sample stays fresh for the steps (2.5
      # periods, 2.5 of the trigger's shortest interval or sync_window, whichever is
      # longest). Units: Hz. Range: [0.1, 100000.0]. Default: 1000.0. Can be changed live.
      steering: 1000.0

      # Expected message rate of the wheels input(s): diagnostics frequency window, gap
      # count, the too_close interval, and how long a sample stays fresh for the steps (2.5
      # periods, 2.5 of the trigger's shortest interval or sync_window, whichever is
      # longest). Units: Hz. Range: [0.1, 100000.0]. Default: 1000.0. Can be changed live.
      wheels: 1000.0

      # Expected message rate of the velocity sensor input(s): diagnostics frequency window,
      # gap count, the too_close interval, and how long a sample stays fresh for the steps
      # (2.5 periods, 2.5 of the trigger's shortest interval or sync_window, whichever is
      # longest). Units: Hz. Range: [0.1, 100000.0]. Default: 1000.0. Can be changed live.
      velocity_sensor: 1000.0

    # Relative band around expected_rate that is OK in the diagnostics. Range: [0.0, 1.0].
    # Default: 0.1. Can be changed live.
    rate_tolerance: 0.1

    # Diagnostics periods the rates, refusals and NIS are judged over. Range: [1, 100].
    # Default: 5. Can be changed live.
    rate_window: 5

    # An estimate with a larger |sideslip| is absurd for a road car: not published, the
    # filter is reset (ERROR). Units: rad. Range: [0.05, 1.5]. Default: 0.5. Can be changed
    # live.
    max_sideslip: 0.5

    # hardware_id of the diagnostic statuses ('' = the node's fully qualified name).
    # Default: "". Can be changed live.
    hardware_id: ""

    frames:

      # x of the centre of gravity in the frame_id frame (base_link), positive forward;
      # ~/twist is the CoG velocity moved there: Vy_bl = Vy - r * cog_x (0: base_link is at
      # the CoG, as in the sample bags; e.g. lr when base_link is the rear axle). Units: m.
      # Range: [-10.0, 10.0]. Default: 0.0. Can be changed live.
      cog_x: 0.0

      # Expected header.frame_id of the IMU messages (its z axis parallel to base_link's); a
      # different one is counted and warned about once. '' = not checked. Default:
      # "base_link". Can be changed live.
      imu: "base_link"

      # Expected header.frame_id of the speed (twist) messages. '' = not checked. Default:
      # "base_link". Can be changed live.
      twist: "base_link"

      # Expected header.frame_id of the velocity-sensor messages (a CoG velocity). '' = not
      # checked. Default: "base_link". Can be changed live.
      velocity_sensor: "base_link"

      wheel_forces:

        # Expected header.frame_id of the front left wheel-force messages (the wheel frame, x
        # along the wheel heading). '' = not checked. Default: "front_left_wheel". Can be
        # changed live.
        front_left: "front_left_wheel"

        # Expected header.frame_id of the front right wheel-force messages (the wheel frame, x
        # along the wheel heading). '' = not checked. Default: "front_right_wheel". Can be
        # changed live.
        front_right: "front_right_wheel"

        # Expected header.frame_id of the rear left wheel-force messages (the wheel frame, x
        # along the wheel heading). '' = not checked. Default: "rear_left_wheel". Can be
        # changed live.
        rear_left: "rear_left_wheel"

        # Expected header.frame_id of the rear right wheel-force messages (the wheel frame, x
        # along the wheel heading). '' = not checked. Default: "rear_right_wheel". Can be
        # changed live.
        rear_right: "rear_right_wheel"
