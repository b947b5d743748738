"""What a log tells about its own sensors, with no filter and no truth (numpy, no ROS).

``force_lag``: how far the wheel forces lag the yaw rate (the ``wheel_force_delay`` a
log needs); ``force_smoothness``: whether the forces are low-passed (derived) or carry
white noise (bearings); ``lateral_balance``: whether the speed, the yaw rate and the
forces close the lateral balance in steady cornering; ``load_split``: whether the wheel
loads put the CoG where the vehicle block does; ``yaw_inertia``: the yaw inertia the
forces' yaw moment implies. ``vse-replay`` and ``vse-tune``
run them over a whole bag (``replay.arrays``); the node over its recent steps
(``recent``).
"""
