"""Sideslip and cornering-stiffness estimation for road vehicles (ROS-free core).

Conventions everywhere (REP-103 / ISO 8855): SI units, radians, x forward, y left,
z up, yaw rate positive counter-clockwise, steer angle positive to the left,
sideslip beta = atan2(Vy, Vx). Wheel order is always FL, FR, RL, RR.
"""
