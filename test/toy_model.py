"""A small linear toy model, declared and registered the way a new model module is.

Everything the filter needs is in ``MODEL`` (one ``ModelSpec``) and the one line
``register(MODEL)``; nothing in the package knows this model. Linear so that the
UKF must equal a textbook Kalman filter:

  x_k = A x + B u,  z = H x (+ x[3] with the velocity variant),
  u = [steer FL, fx FL / 1000], z = [yaw_rate, fy FL, fy FR] (+ sensor_vy).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.models import MODELS, register
from vehicle_state_estimator.models.base import ModelSpec

A = np.array([[1.0, 0.01, 0, 0], [-0.02, 0.99, 0.001, 0], [0, 0, 1, 0], [0, 0, 0.003, 1]])
B = np.array([[0.0, 0.1], [0.05, 0], [0, 0], [0.01, 0.02]])
H = np.array([[1.0, 0, 0, 0], [0, 1, 0, 0.5], [0.2, 0, 1, 0]])
NAME = "toy_linear"


@numba.njit(cache=True)
def process_points(X, u, p, dt, out):
    for k in range(X.shape[0]):
        for i in range(4):
            t = B[i, 0] * u[0] + B[i, 1] * u[1]
            for j in range(4):
                t += A[i, j] * X[k, j]
            out[k, i] = t


@numba.njit(cache=True)
def measure_point(x, u, p, mv, out):
    for i in range(3):
        t = 0.0
        for j in range(4):
            t += H[i, j] * x[j]
        out[i] = t
    if mv:
        out[3] = x[3]


@numba.njit(cache=True)
def step_inputs(steer, fx, fy, speed, yaw_rate, sensor_vx, sensor_vy, mv, u, z):
    u[0] = steer[0]
    u[1] = fx[0] / 1000.0
    z[0] = yaw_rate
    z[1] = fy[0]
    z[2] = fy[1]
    if mv:
        z[3] = sensor_vy


@numba.njit(cache=True)
def init_point(x, speed, yaw_rate, sensor_vx, sensor_vy, fy, mv):
    if math.isfinite(yaw_rate):
        x[0] = yaw_rate


@numba.njit(cache=True)
def slip_point(x, u, p, out):
    out[0] = u[0]
    out[1] = u[0]


@numba.njit(cache=True)
def pack_estimate(x, P, speed, velocity, vcov):
    velocity[0] = speed
    velocity[1] = x[1]
    velocity[2] = x[0]
    for i in range(3):
        for k in range(3):
            vcov[i, k] = 0.0
    vcov[1, 1] = P[1, 1]
    vcov[2, 2] = P[0, 0]
    vcov[1, 2] = P[1, 0]
    vcov[2, 1] = P[0, 1]
    return x[2], P[2, 2]


MODEL = ModelSpec(
    name=NAME,
    state_names=("s0", "s1", "s2", "s3"),
    state_units=("1", "1", "rad", "N/rad"),
    input_names=("steer", "force"),
    input_units=("rad", "kN"),
    measurement_names_base=("z0", "z1", "z2"),
    measurement_names_velocity=("z0", "z1", "z2", "z3"),
    measurement_units={"z0": "1", "z1": "1", "z2": "1", "z3": "1"},
    angle_states=(),
    angle_measurements_velocity=(),
    stiffness_states=(3,),
    stiffness_keys=("toy",),
    axle_of_stiffness=(0,),
    stiffness_per_tyre=1.0,
    speed_state=-1,
    measured_states_base=None,
    measured_states_velocity=None,
    process_points=process_points,
    measure_point=measure_point,
    step_inputs=step_inputs,
    init_point=init_point,
    slip_point=slip_point,
    pack_estimate=pack_estimate,
    default_process_noise=(1e-4, 2e-4, 1e-5, 3e-4),
    default_measurement_noise=lambda mv: (0.04, 0.09, 0.01, 0.01)[: 4 if mv else 3],
    default_initial_state=(0.0, 0.0, 0.0, 5.0e4),
    default_initial_covariance=(1.0, 2.0, 0.5, 1.0),
)

if NAME not in MODELS:
    register(MODEL)  # the one registry line of a new model
