"""Sideslip and cornering-stiffness estimation for road vehicles (ROS-free core).

Conventions everywhere (REP-103 / ISO 8855): SI units, radians, x forward, y left,
z up, yaw rate positive counter-clockwise, steer angle positive to the left,
sideslip beta = atan2(Vy, Vx). Wheel order is always FL, FR, RL, RR.
"""

from vehicle_state_estimator import numba_cache as _numba_cache

# before anything of the package is compiled: numba cache files of other sources go
_numba_cache.drop_stale_caches()
