"""The commonroad 29-state multibody plant, integrated and read out in REP-103.

Frames. ``vehicle_dynamics_mb`` works in the SAE body frame: x forward, y right,
z down. Checked in its source: the left wheels' speed is ``Vx + T/2*r`` (so a
positive r turns right), the yaw moment of a forward force on the left wheel is
``+T/2*Fx``, and ``p_ky1 < 0`` gives ``Fy = -C*alpha``. Going to REP-103 / ISO 8855
(x forward, y left, z up) is a rotation by pi about x:

- negated: steer delta, yaw rate r, Vy, sideslip beta, pitch, pitch rate, tyre Fy,
  lateral acceleration, global Y and yaw angle;
- kept: Vx, Fx, Fz (a load, positive up on the car), roll and roll rate;
- the tyre slip angle is *not* negated: the plant's
  ``alpha_LF = atan((Vy + a r)/(Vx + T/2 r)) - delta`` (SAE) equals the SPEC's
  ``alpha_FL = delta - atan((Vy + lf r)/(Vx - E r/2))`` (REP-103) term by term, and
  with Fy negated the REP-103 tyre gives ``Fy = C*alpha``, C > 0, as the SPEC defines.

Wheel order everywhere is FL, FR, RL, RR (the plant's LF, RF, LR, RR).

Integration: fixed-step classical RK4, input held over the step (zero-order hold).
Measured on the BMW at 80 km/h: one right-hand-side call costs ~32 us, so RK4 at
1 kHz runs ~8x faster than real time, and the fastest plant mode (wheel spin,
~250 1/s) is far inside RK4's stability region at h <= 1 ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from vehiclemodels.init_mb import init_mb
from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
from vehiclemodels.vehicle_parameters import VehicleParameters

from vehicle_state_estimator.simulation.tyres import (
    lateral_force,
    lateral_force_slope,
    longitudinal_force,
)

GRAVITY = 9.81
"""Gravity as the plant uses it, m/s^2."""

MIN_WHEEL_LOAD = 200.0
"""A run stops when any tyre load falls below this, N (wheel lift)."""

MAX_SIDESLIP = math.radians(15.0)
"""A run stops when |beta| exceeds this, rad (spin)."""

N_STATES = 29


class SimulationDivergedError(RuntimeError):
    """The plant left its valid range (wheel lift, spin or non-finite state)."""


@dataclass(frozen=True)
class WheelTruth:
    """Per-wheel truth at one state, REP-103 wheel frames, order FL FR RL RR.

    Attributes:
        steer: road-wheel steer angle, rad, positive left.
        fx: longitudinal force along the wheel heading, N.
        fy: lateral force, N, positive left (wheel frame).
        fz: vertical load, N, positive up.
        alpha: slip angle, rad, the sign that gives ``fy = C*alpha`` with C > 0.
        kappa: longitudinal slip of the plant, -.
        slope: instantaneous cornering stiffness dFy/dalpha, N/rad.
        fbx: body-frame x force, ``fx*cos(steer) - fy*sin(steer)``, N.
        fby: body-frame y force, ``fx*sin(steer) + fy*cos(steer)``, N.
    """

    steer: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    alpha: np.ndarray
    kappa: np.ndarray
    slope: np.ndarray
    fbx: np.ndarray
    fby: np.ndarray


@dataclass(frozen=True)
class BodyTruth:
    """Rigid-body truth at one state, REP-103 body frame at the sprung-mass CoG.

    Attributes:
        vx: longitudinal velocity, m/s.
        vy: lateral velocity, m/s, positive left.
        yaw_rate: r, rad/s, positive counter-clockwise.
        sideslip: beta = atan2(vy, vx), rad.
        ax: ``sum(fbx)/m``, longitudinal acceleration of the whole car, m/s^2.
        ay: ``sum(fby)/m``, lateral acceleration of the whole car, m/s^2, positive left.
        roll: roll angle of the sprung mass, rad (positive = right side down).
        pitch: pitch angle of the sprung mass, rad (positive = nose down).
        roll_rate: rad/s.
        pitch_rate: rad/s.
        x: global position x, m.
        y: global position y, m (REP-103, left of the start heading).
        yaw: yaw angle, rad, counter-clockwise.
        odometer_vx: Vx from the wheel speeds,
            ``R_w/4*((w_FL + w_FR)*cos(delta) + w_RL + w_RR)``, m/s.
    """

    vx: float
    vy: float
    yaw_rate: float
    sideslip: float
    ax: float
    ay: float
    roll: float
    pitch: float
    roll_rate: float
    pitch_rate: float
    x: float
    y: float
    yaw: float
    odometer_vx: float


class MultibodyPlant:
    """``vehicle_dynamics_mb`` with RK4 stepping and REP-103 read-out.

    Inputs ``u = [steer_rate, acceleration]`` in the plant's SAE convention
    (rad/s positive right, m/s^2); use ``sae_steer_rate`` to convert.
    Use inside ``tyres.smoothed_tyre_model()`` so the dynamics use the same
    smoothed tyre as the read-out.
    """

    def __init__(self, params: VehicleParameters) -> None:
        """Wrap a parameter set (see ``vehicles.plant_parameters``)."""
        self.p = params

    def initial_state(self, speed: float) -> np.ndarray:
        """Return ``init_mb`` at ``speed`` (m/s), straight, zero steer (not in equilibrium)."""
        return np.asarray(init_mb([0.0, 0.0, 0.0, speed, 0.0, 0.0, 0.0], self.p), dtype=float)

    def derivative(self, x: np.ndarray, u: tuple[float, float]) -> np.ndarray:
        """Return dx/dt; the plant mutates its state argument, so it gets a copy."""
        return np.asarray(vehicle_dynamics_mb(x.tolist(), [u[0], u[1]], self.p), dtype=float)

    def step(self, x: np.ndarray, u: tuple[float, float], h: float) -> np.ndarray:
        """Advance one RK4 step of ``h`` seconds with the input held."""
        k1 = self.derivative(x, u)
        k2 = self.derivative(x + 0.5 * h * k1, u)
        k3 = self.derivative(x + 0.5 * h * k2, u)
        k4 = self.derivative(x + h * k3, u)
        x_next = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        # The plant forbids negative wheel spin by clamping its state; do the same.
        x_next[23:27] = np.maximum(x_next[23:27], 0.0)
        return x_next

    def wheels(self, x: np.ndarray) -> WheelTruth:
        """Recompute the tyre forces of state ``x`` exactly as ``vehicle_dynamics_mb`` does.

        The kinematics (loads, slips, cambers) are the plant's lines transcribed;
        the forces come from the package's tyre functions (lateral one smoothed).
        Requires ``|Vx| >= 0.1`` m/s (the plant's dynamic branch).
        """
        p = self.p
        s = x.tolist()
        delta = s[2]
        Fz = [
            (s[16] + p.R_w * (math.cos(s[13]) - 1) - 0.5 * p.T_f * math.sin(s[13])) * p.K_zt,
            (s[16] + p.R_w * (math.cos(s[13]) - 1) + 0.5 * p.T_f * math.sin(s[13])) * p.K_zt,
            (s[21] + p.R_w * (math.cos(s[18]) - 1) - 0.5 * p.T_r * math.sin(s[18])) * p.K_zt,
            (s[21] + p.R_w * (math.cos(s[18]) - 1) + 0.5 * p.T_r * math.sin(s[18])) * p.K_zt,
        ]
        u_w = [
            (s[3] + 0.5 * p.T_f * s[5]) * math.cos(delta) + (s[10] + p.a * s[5]) * math.sin(delta),
            (s[3] - 0.5 * p.T_f * s[5]) * math.cos(delta) + (s[10] + p.a * s[5]) * math.sin(delta),
            s[3] + 0.5 * p.T_r * s[5],
            s[3] - 0.5 * p.T_r * s[5],
        ]
        u_w = [max(v, 0.0) for v in u_w]
        kappa = [1 - p.R_w * s[23 + i] / u_w[i] for i in range(4)]
        alpha = [
            math.atan((s[10] + p.a * s[5] - s[14] * (p.R_w - s[16])) / (s[3] + 0.5 * p.T_f * s[5]))
            - delta,
            math.atan((s[10] + p.a * s[5] - s[14] * (p.R_w - s[16])) / (s[3] - 0.5 * p.T_f * s[5]))
            - delta,
            math.atan((s[10] - p.b * s[5] - s[19] * (p.R_w - s[21])) / (s[3] + 0.5 * p.T_r * s[5])),
            math.atan((s[10] - p.b * s[5] - s[19] * (p.R_w - s[21])) / (s[3] - 0.5 * p.T_r * s[5])),
        ]
        cos_roll = math.cos(s[6])
        z_s = [
            (p.h_s - p.R_w + s[16] - s[11]) / cos_roll
            - p.h_s
            + p.R_w
            + p.a * s[8]
            + 0.5 * (s[6] - s[13]) * p.T_f,
            (p.h_s - p.R_w + s[16] - s[11]) / cos_roll
            - p.h_s
            + p.R_w
            + p.a * s[8]
            - 0.5 * (s[6] - s[13]) * p.T_f,
            (p.h_s - p.R_w + s[21] - s[11]) / cos_roll
            - p.h_s
            + p.R_w
            - p.b * s[8]
            + 0.5 * (s[6] - s[18]) * p.T_r,
            (p.h_s - p.R_w + s[21] - s[11]) / cos_roll
            - p.h_s
            + p.R_w
            - p.b * s[8]
            - 0.5 * (s[6] - s[18]) * p.T_r,
        ]
        gamma = [
            s[6] + p.D_f * z_s[0] + p.E_f * z_s[0] ** 2,
            s[6] - p.D_f * z_s[1] - p.E_f * z_s[1] ** 2,
            s[6] + p.D_r * z_s[2] + p.E_r * z_s[2] ** 2,
            s[6] - p.D_r * z_s[3] - p.E_r * z_s[3] ** 2,
        ]
        fx = [longitudinal_force(kappa[i], alpha[i], gamma[i], Fz[i], p.tire) for i in range(4)]
        fy_sae = [lateral_force(kappa[i], alpha[i], gamma[i], Fz[i], p.tire) for i in range(4)]
        slope_sae = [
            lateral_force_slope(kappa[i], alpha[i], gamma[i], Fz[i], p.tire) for i in range(4)
        ]
        steer = np.array([-delta, -delta, 0.0, 0.0])
        fx_a = np.array(fx)
        fy_a = -np.array(fy_sae)
        cos_d, sin_d = np.cos(steer), np.sin(steer)
        return WheelTruth(
            steer=steer,
            fx=fx_a,
            fy=fy_a,
            fz=np.array(Fz),
            alpha=np.array(alpha),
            kappa=np.array(kappa),
            slope=-np.array(slope_sae),
            fbx=fx_a * cos_d - fy_a * sin_d,
            fby=fx_a * sin_d + fy_a * cos_d,
        )

    def body(self, x: np.ndarray, wheels: WheelTruth) -> BodyTruth:
        """Return the REP-103 rigid-body truth of state ``x`` (``wheels`` = ``wheels(x)``)."""
        p = self.p
        vx = float(x[3])
        vy = -float(x[10])
        delta = float(x[2])
        odometer = 0.25 * p.R_w * ((x[23] + x[24]) * math.cos(delta) + x[25] + x[26])
        return BodyTruth(
            vx=vx,
            vy=vy,
            yaw_rate=-float(x[5]),
            sideslip=math.atan2(vy, vx),
            ax=float(np.sum(wheels.fbx)) / p.m,
            ay=float(np.sum(wheels.fby)) / p.m,
            roll=float(x[6]),
            pitch=-float(x[8]),
            roll_rate=float(x[7]),
            pitch_rate=-float(x[9]),
            x=float(x[0]),
            y=-float(x[1]),
            yaw=-float(x[4]),
            odometer_vx=float(odometer),
        )

    def check(self, x: np.ndarray, wheels: WheelTruth, body: BodyTruth, t: float) -> None:
        """Raise ``SimulationDivergedError`` if the state is outside the valid range.

        Args:
            x: plant state.
            wheels: ``wheels(x)``.
            body: ``body(x, wheels)``.
            t: time of the state (for the message), s.
        """
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(wheels.fy))):
            raise SimulationDivergedError(f"t = {t:.3f} s: non-finite plant state")
        fz_min = float(np.min(wheels.fz))
        if fz_min < MIN_WHEEL_LOAD:
            wheel = ("front_left", "front_right", "rear_left", "rear_right")[
                int(np.argmin(wheels.fz))
            ]
            raise SimulationDivergedError(
                f"t = {t:.3f} s: wheel lift, {wheel} load {fz_min:.0f} N < {MIN_WHEEL_LOAD:.0f} N"
            )
        if abs(body.sideslip) > MAX_SIDESLIP:
            raise SimulationDivergedError(
                f"t = {t:.3f} s: vehicle spinning, |sideslip| = "
                f"{math.degrees(abs(body.sideslip)):.1f} deg > {math.degrees(MAX_SIDESLIP):.0f} deg"
            )


def sae_steer_rate(rate_rep103: float) -> float:
    """Convert a REP-103 steer rate (rad/s, positive left) to the plant's input."""
    return -rate_rep103
