"""A small linear toy model, declared and registered the way a new model module is.

Everything the filter needs is declared once in this module (names, units and the
model functions under the names ``ModelSpec.of_module`` reads, the rest in ``MODEL``)
and the one line ``register(MODEL)``; nothing in the package knows this model. Linear so that the
UKF must equal a textbook Kalman filter:

  x_k = A x + B u,  z = H x (+ x[3] with the velocity variant),
  u = [steer FL, fx FL / 1000], z = [yaw_rate, fy FL, fy FR] (+ sensor_vy).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.models import MODELS, register
from vehicle_state_estimator.models.base import (
    SIG_FX,
    SIG_FY,
    SIG_SENSOR_VY,
    SIG_STEER,
    SIG_YAW_RATE,
    ModelSpec,
)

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
def step_inputs(sig, mv, u, z):
    u[0] = sig[SIG_STEER]
    u[1] = sig[SIG_FX] / 1000.0
    z[0] = sig[SIG_YAW_RATE]
    z[1] = sig[SIG_FY]
    z[2] = sig[SIG_FY + 1]
    if mv:
        z[3] = sig[SIG_SENSOR_VY]


@numba.njit(cache=True)
def init_point(x, sig, mv):
    if math.isfinite(sig[SIG_YAW_RATE]):
        x[0] = sig[SIG_YAW_RATE]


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


@numba.njit(cache=True)
def stiffness_point(x, u, p, out, scale):
    out[0] = x[3]
    scale[0] = 1.0


STATE_NAMES = ("s0", "s1", "s2", "s3")
STATE_UNITS = ("1", "1", "rad", "N/rad")
INPUT_NAMES = ("steer", "force")
INPUT_UNITS = ("rad", "kN")
MEASUREMENT_NAMES = ("z0", "z1", "z2")
MEASUREMENT_NAMES_VELOCITY = ("z0", "z1", "z2", "z3")
MEASUREMENT_UNITS = {"z0": "1", "z1": "1", "z2": "1", "z3": "1"}

MODEL = ModelSpec.of_module(
    globals(),
    name=NAME,
    angle_states=(),
    angle_measurements_velocity=(),
    stiffness_states=(3,),
    stiffness_keys=("toy",),
    axle_of_stiffness=(0,),
    stiffness_per_tyre=1.0,
    speed_state=-1,
    measured_states_base=None,
    measured_states_velocity=None,
    default_process_noise=(1e-4, 2e-4, 1e-5, 3e-4),
    default_measurement_noise=lambda mv: (0.04, 0.09, 0.01, 0.01)[: 4 if mv else 3],
    default_initial_state=(0.0, 0.0, 0.0, 5.0e4),
    default_initial_covariance=(1.0, 2.0, 0.5, 1.0),
)

if NAME not in MODELS:
    register(MODEL)  # the one registry line of a new model
