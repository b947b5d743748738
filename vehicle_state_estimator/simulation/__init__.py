"""Truth source: the commonroad multibody model turned into rosbag2 logs.

The plant is ``vehiclemodels.vehicle_dynamics_mb`` (29 states, Pacejka tyres,
BSD-3, not written by us). ``vse-simulate`` runs one manoeuvre on it and writes a
bag; ``vse-make-sample-bags`` regenerates ``bags/``.

Modules (one job each):

- ``vehicles``: supported cars, friction scaling, estimator rigid-body parameters;
- ``tyres``: the package's tyre with a smooth camber sign (tanh(gamma/1e-3));
- ``plant``: RK4 stepping, per-wheel/body truth recomputed from the state,
  SAE -> REP-103 conversion, divergence checks (``SimulationDivergedError``);
- ``maneuvers``: sine, step, ISO 3888-1 DLC (pure-pursuit driver), steady circle
  (yaw-rate PI), steering servo, speed PI;
- ``runner``: the simulation loop (settle 2 s unrecorded, then record);
- ``sensors``: noise model; ``truth``: cornering-stiffness truth;
- ``bag``: MCAP / sqlite3 writing; ``cli``; ``sample_suite``.

Bag topics (REP-103, SI, stamps = log time = sample time from 1_700_000_000 s):

Sensors at ``--rate-hz`` (default 1000):

- ``/imu/data`` sensor_msgs/Imu, frame ``base_link``: angular_velocity = (roll rate,
  pitch rate, yaw rate), linear_acceleration = specific force with gravity in the
  rolled body frame, orientation_covariance[0] = -1 (no orientation);
- ``/vehicle/twist`` geometry_msgs/TwistStamped: linear.x = wheel-speed odometer Vx;
- ``/wheel_forces/{front_left,front_right,rear_left,rear_right}``
  geometry_msgs/WrenchStamped, frame ``<wheel>_wheel``: force = (Fx, Fy, Fz) in the
  wheel frame (x along the wheel heading, y left, z up), N; torque 0;
- ``/steering/joint_states`` sensor_msgs/JointState: ``<wheel>_steer`` road-wheel
  angles, rad, positive left (rear = 0);
- ``/vehicle/velocity_sensor`` geometry_msgs/TwistStamped: Vx, Vy at the CoG.

Ground truth at ``--truth-rate-hz`` (default 100; every k-th sensor sample):

- ``/ground_truth/sideslip_angle`` std_msgs/Float64, rad, atan2(Vy, Vx);
- ``/ground_truth/twist`` TwistStamped: Vx, Vy, yaw rate (angular.z);
- ``/ground_truth/lateral_acceleration`` Float64, m/s^2: sum of body-frame tyre
  forces / total mass (road plane, no gravity);
- ``/ground_truth/cornering_stiffness/<tyre>`` Float64, N/rad, secant Fy/alpha;
  tyre in front_left, front_right, rear_left, rear_right, front, rear (axle:
  (Fy_L + Fy_R)/mean alpha); NaN where |alpha| < 0.25 deg;
- ``/ground_truth/instantaneous_cornering_stiffness/<tyre>`` Float64, N/rad,
  dFy/dalpha of the plant's tyre (axle: sum of its tyres).

Noise levels: see ``sensors``. Known plant property: its cornering stiffness is
exactly proportional to Fz (no load degression).
"""
