"""Manoeuvres, the path-following driver and the speed controller (REP-103).

Every manoeuvre maps what the driver sees (``DriverView``) to a road-wheel steer
angle command, rad, positive left. Time ``t`` is measured from the start of the
recorded part of the run (the settle phase before it has ``t < 0`` and always
commands zero steer). The steering servo (``SteeringServo``) and the speed
controller (``SpeedController``) turn commands into the plant inputs
(steer rate, longitudinal acceleration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol


@dataclass(frozen=True)
class DriverView:
    """What a manoeuvre may look at, REP-103.

    Attributes:
        t: time since the start of the recording, s.
        dt: control interval, s.
        x: global x, m.
        y: global y, m (left of the initial heading).
        yaw: heading, rad, counter-clockwise.
        vx: longitudinal speed, m/s.
        yaw_rate: rad/s.
        steer: current road-wheel steer angle, rad.
    """

    t: float
    dt: float
    x: float
    y: float
    yaw: float
    vx: float
    yaw_rate: float
    steer: float


class Maneuver(Protocol):
    """A steer-angle command law."""

    def steer_command(self, view: DriverView) -> float:
        """Return the road-wheel steer angle command, rad, positive left."""
        ...


@dataclass
class SineSteer:
    """Sine steer: ``delta = A sin(2 pi f (t - t0))`` for ``cycles`` periods, then 0.

    Attributes:
        amplitude: road-wheel amplitude A, rad.
        frequency: f, Hz.
        start: t0, s.
        cycles: number of full periods.
    """

    amplitude: float
    frequency: float = 0.5
    start: float = 1.0
    cycles: float = 3.0

    def steer_command(self, view: DriverView) -> float:
        """See class docstring."""
        tau = view.t - self.start
        if tau < 0.0 or tau > self.cycles / self.frequency:
            return 0.0
        return self.amplitude * math.sin(2.0 * math.pi * self.frequency * tau)


@dataclass
class StepSteer:
    """Step steer: a ramp from 0 to ``amplitude`` over ``rise_time`` starting at ``start``.

    Attributes:
        amplitude: final road-wheel angle, rad.
        start: s.
        rise_time: s (ISO 7401 asks for a fast ramp, ~0.1-0.2 s).
    """

    amplitude: float
    start: float = 1.0
    rise_time: float = 0.15

    def steer_command(self, view: DriverView) -> float:
        """See class docstring."""
        frac = min(max((view.t - self.start) / self.rise_time, 0.0), 1.0)
        return self.amplitude * frac


def dlc_centreline(s: float, offset: float = 3.5) -> float:
    """ISO 3888-1 style double-lane-change centreline, m.

    Distances along the course, m: entry lane 0-15 (y = 0), change over 15-45,
    side lane 45-70 (y = offset), return over 70-95, exit lane from 95 (y = 0).
    Transitions are half-cosines, so y, dy/ds are continuous.

    Args:
        s: distance from the course entry, m.
        offset: lateral offset of the side lane, m, positive left.
    """
    if s < 15.0 or s >= 95.0:
        return 0.0
    if s < 45.0:
        return 0.5 * offset * (1.0 - math.cos(math.pi * (s - 15.0) / 30.0))
    if s < 70.0:
        return offset
    return 0.5 * offset * (1.0 + math.cos(math.pi * (s - 70.0) / 25.0))


@dataclass
class DoubleLaneChange:
    """ISO 3888-1 style double lane change driven by a pure-pursuit driver.

    The course entry is ``lead_time * vx`` ahead of the car at ``t = 0``. The driver
    aims at the centreline point ``L = max(preview_time*vx, 5 m)`` ahead along x and
    steers ``delta = atan(2 l e / L^2)`` with e the lateral offset of that point in
    the body frame and l the wheelbase; a shorter preview is a more aggressive driver.

    Attributes:
        wheelbase: l, m.
        preview_time: s.
        offset: side-lane offset, m.
        lead_time: s.
    """

    wheelbase: float
    preview_time: float = 0.8
    offset: float = 3.5
    lead_time: float = 1.0
    _entry_x: float | None = field(default=None, init=False)

    def steer_command(self, view: DriverView) -> float:
        """See class docstring."""
        if view.t < 0.0:
            return 0.0
        if self._entry_x is None:
            self._entry_x = view.x + self.lead_time * view.vx
        lookahead = max(self.preview_time * view.vx, 5.0)
        tx = view.x + lookahead
        ty = dlc_centreline(tx - self._entry_x, self.offset)
        dx, dy = tx - view.x, ty - view.y
        e = -math.sin(view.yaw) * dx + math.cos(view.yaw) * dy
        return math.atan(2.0 * self.wheelbase * e / (dx * dx + dy * dy))

    def path_error(self, x: float, y: float) -> float:
        """Lateral distance of (x, y) from the centreline, m (NaN before the first command)."""
        if self._entry_x is None:
            return float("nan")
        return y - dlc_centreline(x - self._entry_x, self.offset)


@dataclass
class SteadyCircle:
    """Steady-state circle of radius R (left turn) by a yaw-rate PI driver.

    The target yaw rate ramps from 0 to ``vx/R`` over ``ramp_time`` from ``start``
    (a half-cosine), then holds; ``delta = l/R*ramp + kp*e + ki*int(e)``, e the
    yaw-rate error. At steady state r = vx/R, i.e. the path radius is R.

    Attributes:
        radius: R, m.
        wheelbase: l, m.
        start: s.
        ramp_time: s.
        kp: rad per rad/s.
        ki: rad per rad.
    """

    radius: float
    wheelbase: float
    start: float = 0.5
    ramp_time: float = 3.0
    kp: float = 0.05
    ki: float = 0.3
    _integral: float = field(default=0.0, init=False)

    def steer_command(self, view: DriverView) -> float:
        """See class docstring."""
        tau = (view.t - self.start) / self.ramp_time
        ramp = 0.0 if tau <= 0.0 else 1.0 if tau >= 1.0 else 0.5 * (1 - math.cos(math.pi * tau))
        r_ref = ramp * view.vx / self.radius
        err = r_ref - view.yaw_rate
        if view.t >= 0.0:
            self._integral += err * view.dt
        return ramp * self.wheelbase / self.radius + self.kp * err + self.ki * self._integral


@dataclass
class SteeringServo:
    """Road-wheel steer actuator: ``rate = clip(gain*(cmd - delta), +-rate_max)``.

    Attributes:
        gain: 1/s (time constant 1/gain).
        rate_max: rad/s (also set as the plant's own steer-rate limit).
    """

    gain: float = 40.0
    rate_max: float = 2.0

    def rate(self, command: float, steer: float) -> float:
        """Return the steer rate, rad/s, REP-103."""
        return min(max(self.gain * (command - steer), -self.rate_max), self.rate_max)


@dataclass
class SteerHold:
    """Wraps a manoeuvre and holds its steer command fixed from ``hold_time`` on.

    Brake in a turn (ISO 7975 style): the driver keeps the wheel where it was when
    braking began. Before ``hold_time`` the wrapped manoeuvre steers.

    Attributes:
        inner: the manoeuvre before the hold.
        hold_time: s.
    """

    inner: Maneuver
    hold_time: float
    _held: float | None = field(default=None, init=False)

    def steer_command(self, view: DriverView) -> float:
        """See class docstring."""
        if view.t < self.hold_time:
            return self.inner.steer_command(view)
        if self._held is None:
            self._held = view.steer
        return self._held


@dataclass
class SpeedController:
    """PI speed controller: ``a = a_ff + kp (v_ref - vx) + ki int(v_ref - vx)``, clipped.

    Without a ramp ``v_ref`` = ``target`` and ``a_ff`` = 0. With a ramp
    (``ramp_rate`` != 0, m/s^2) the reference leaves ``target`` at ``ramp_start`` and
    moves at ``ramp_rate`` until it reaches ``ramp_final`` (``a_ff`` = ``ramp_rate``
    meanwhile): negative for braking in a turn, positive for a speed sweep towards
    the friction limit on a circle.

    Attributes:
        target: v_ref, m/s.
        kp: 1/s.
        ki: 1/s^2.
        a_max: acceleration limit, m/s^2.
        ramp_start: s (time since the start of the recording).
        ramp_rate: m/s^2 (0 = no ramp).
        ramp_final: m/s, where the ramp stops.
    """

    target: float
    kp: float = 2.0
    ki: float = 0.5
    a_max: float = 5.0
    ramp_start: float = math.inf
    ramp_rate: float = 0.0
    ramp_final: float = 0.0
    _integral: float = field(default=0.0, init=False)

    def reference(self, t: float) -> tuple[float, float]:
        """Return (v_ref in m/s, feed-forward acceleration in m/s^2) at time ``t``."""
        if self.ramp_rate == 0.0 or t < self.ramp_start:
            return self.target, 0.0
        v = self.target + self.ramp_rate * (t - self.ramp_start)
        if (self.ramp_rate < 0.0 and v <= self.ramp_final) or (
            self.ramp_rate > 0.0 and v >= self.ramp_final
        ):
            return self.ramp_final, 0.0
        return v, self.ramp_rate

    def acceleration(
        self,
        vx: float,
        dt: float,
        t: float = -math.inf,
        reference: tuple[float, float] | None = None,
    ) -> float:
        """Return the commanded longitudinal acceleration, m/s^2.

        ``t``: recording time, s; ``reference``: (v_ref in m/s, a_ff in m/s^2) given by
        the manoeuvre (a lap's speed profile) instead of ``target`` and the ramp.
        """
        v_ref, a_ff = self.reference(t) if reference is None else reference
        err = v_ref - vx
        self._integral += err * dt
        a = a_ff + self.kp * err + self.ki * self._integral
        return min(max(a, -self.a_max), self.a_max)
