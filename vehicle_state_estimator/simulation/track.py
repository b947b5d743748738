"""A road course and the driver that laps it at a set share of the road's grip.

The ``lap`` manoeuvre stands in for a log of a car driven hard on a circuit: a
minute or more of corners of different radii in both directions, joined by
straights, braking before each corner and accelerating out of it. A car then
runs through long stretches of steady and combined (braking plus cornering)
slip, which none of the short manoeuvres has.

- ``COURSE``: the centreline, a list of arcs and straights (``Segment``) joined by
  clothoids (curvature linear in distance over ``TRANSITION`` m), so the path,
  its heading and its curvature are continuous. Built by ``centreline``.
- ``speed_profile``: the fastest speed along the course with
  |ay| = v^2 |kappa| <= ``lateral``, braking <= ``braking`` and acceleration <=
  ``acceleration`` (m/s^2), by a forward and a backward pass.
- ``LapDriver``: pure pursuit on the centreline (the double lane change's law,
  ``delta = atan(2 l e / L^2)``) and the profile's speed a little ahead of the car
  as the speed controller's reference, with v dv/ds as its feed-forward.

Frames REP-103: the course starts at the car's position at ``t = 0``, along its
heading; curvature positive = a left turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vehicle_state_estimator.simulation.maneuvers import DriverView


@dataclass(frozen=True)
class Segment:
    """A piece of the course of constant curvature.

    Attributes:
        length: m (the transition into it not included).
        curvature: 1/m, positive left (0 = a straight).
    """

    length: float
    curvature: float


COURSE: tuple[Segment, ...] = (
    Segment(120.0, 0.0),
    Segment(70.0, 1.0 / 60.0),
    Segment(80.0, 0.0),
    Segment(55.0, -1.0 / 35.0),
    Segment(160.0, 0.0),
    Segment(140.0, 1.0 / 120.0),
    Segment(60.0, 0.0),
    Segment(45.0, -1.0 / 45.0),
    Segment(45.0, 1.0 / 45.0),
    Segment(140.0, 0.0),
    Segment(110.0, -1.0 / 80.0),
    Segment(90.0, 0.0),
    Segment(60.0, 1.0 / 40.0),
    Segment(200.0, 0.0),
)
"""The course: 1.4 km of straights and corners of radius 35-120 m, both directions
(a circuit-like stretch, not closed; past its end the path runs straight on)."""
TRANSITION = 25.0
"""Length of each clothoid between segments, m."""
SPACING = 0.5
"""Distance between centreline points, m."""

GRIP_BRAKING = 0.6
"""Braking planned by the profile, as a share of the planned lateral acceleration."""
ACCELERATION_MAX = 2.5
"""Largest acceleration the profile plans, m/s^2 (a road car's power)."""
SPEED_PREVIEW = 0.5
"""How far ahead the driver reads the speed profile, s (braking starts on time)."""


@dataclass(frozen=True)
class Centreline:
    """The course sampled every ``SPACING`` m.

    Attributes:
        s: distance along the course, m, (N,).
        x: global x, m.
        y: global y, m.
        heading: rad, counter-clockwise from x.
        curvature: 1/m, positive left.
    """

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray


def centreline(
    course: tuple[Segment, ...] = COURSE,
    transition: float = TRANSITION,
    spacing: float = SPACING,
    run_out: float = 2000.0,
) -> Centreline:
    """Integrate the course's curvature into a path (trapezoidal heading, midpoint x/y).

    The curvature ramps linearly over ``transition`` m into each segment (the first
    starts at its own curvature); ``run_out`` m of straight are appended so a car that
    outruns the course keeps a path.
    """
    knots_s = [0.0]
    knots_k = [course[0].curvature]
    for i, seg in enumerate(course):
        if i > 0:
            knots_s.append(knots_s[-1] + transition)
            knots_k.append(seg.curvature)
        knots_s.append(knots_s[-1] + seg.length)
        knots_k.append(seg.curvature)
    knots_s.append(knots_s[-1] + transition)
    knots_k.append(0.0)
    knots_s.append(knots_s[-1] + run_out)
    knots_k.append(0.0)
    s = np.arange(0.0, knots_s[-1], spacing)
    k = np.interp(s, knots_s, knots_k)
    heading = np.concatenate(([0.0], np.cumsum(0.5 * (k[1:] + k[:-1]) * spacing)))
    mid = 0.5 * (heading[1:] + heading[:-1])
    x = np.concatenate(([0.0], np.cumsum(np.cos(mid) * spacing)))
    y = np.concatenate(([0.0], np.cumsum(np.sin(mid) * spacing)))
    return Centreline(s, x, y, heading, k)


def speed_profile(
    curvature: np.ndarray,
    spacing: float,
    top_speed: float,
    lateral: float,
    braking: float,
    acceleration: float,
) -> np.ndarray:
    """Fastest speed at each centreline point, m/s.

    v <= min(top_speed, sqrt(lateral / |kappa|)); then a backward pass
    v_i <= sqrt(v_{i+1}^2 + 2 braking ds) and a forward pass
    v_i <= sqrt(v_{i-1}^2 + 2 acceleration ds) (all accelerations m/s^2, > 0).
    """
    with np.errstate(divide="ignore"):
        v = np.minimum(top_speed, np.sqrt(lateral / np.abs(curvature)))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * braking * spacing))
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * acceleration * spacing))
    return v


@dataclass
class LapDriver:
    """Drives ``COURSE`` at ``grip`` x mu g in the corners (a ``Maneuver``).

    Steering: pure pursuit at ``L = max(preview_time vx, 5 m)`` along the path ahead
    of the nearest centreline point. Speed: the profile of ``speed_profile`` with
    lateral = grip mu g, braking = ``GRIP_BRAKING`` x that, acceleration
    <= ``ACCELERATION_MAX``, read ``SPEED_PREVIEW`` s ahead.

    Attributes:
        wheelbase: l, m.
        top_speed: m/s (the profile's cap, and the speed of the straight at the start).
        lateral: planned lateral acceleration in the corners, m/s^2.
        preview_time: s.
    """

    wheelbase: float
    top_speed: float
    lateral: float
    preview_time: float = 0.8
    path: Centreline = field(default_factory=centreline, repr=False)
    _profile: np.ndarray = field(init=False, repr=False)
    _origin: tuple[float, float, float] | None = field(default=None, init=False)
    _index: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        """Plan the speed profile."""
        self._profile = speed_profile(
            self.path.curvature,
            SPACING,
            self.top_speed,
            self.lateral,
            GRIP_BRAKING * self.lateral,
            min(ACCELERATION_MAX, self.lateral),
        )

    def _course_xy(self, x: float, y: float) -> tuple[float, float]:
        """Global (x, y) in the course frame (origin and axes: the car at t = 0), m."""
        assert self._origin is not None
        x0, y0, yaw0 = self._origin
        c, s = math.cos(yaw0), math.sin(yaw0)
        dx, dy = x - x0, y - y0
        return c * dx + s * dy, -s * dx + c * dy

    def _local(self, view: DriverView) -> tuple[float, float, float]:
        """The car's (x, y, yaw) in the course frame (the origin set on the first call)."""
        if self._origin is None:
            self._origin = (view.x, view.y, view.yaw)
        return (*self._course_xy(view.x, view.y), view.yaw - self._origin[2])

    def _advance(self, x: float, y: float) -> int:
        """Index of the centreline point nearest (x, y), searched forward from the last."""
        lo = self._index
        hi = min(lo + 200, len(self.path.s))
        d = (self.path.x[lo:hi] - x) ** 2 + (self.path.y[lo:hi] - y) ** 2
        self._index = lo + int(np.argmin(d))
        return self._index

    def steer_command(self, view: DriverView) -> float:
        """See class docstring (0 before ``t = 0``)."""
        if view.t < 0.0:
            return 0.0
        x, y, yaw = self._local(view)
        i = self._advance(x, y)
        lookahead = max(self.preview_time * view.vx, 5.0)
        j = min(i + round(lookahead / SPACING), len(self.path.s) - 1)
        dx, dy = self.path.x[j] - x, self.path.y[j] - y
        e = -math.sin(yaw) * dx + math.cos(yaw) * dy
        return math.atan(2.0 * self.wheelbase * e / (dx * dx + dy * dy))

    def speed_reference(self, view: DriverView) -> tuple[float, float]:
        """Return (v_ref in m/s, feed-forward acceleration v dv/ds in m/s^2)."""
        if view.t < 0.0:
            return self.top_speed, 0.0
        i = self._index
        j = min(i + max(1, round(SPEED_PREVIEW * view.vx / SPACING)), len(self._profile) - 2)
        v = float(self._profile[j])
        dv = float(self._profile[j + 1] - self._profile[j]) / SPACING
        return v, v * dv

    def path_error(self, x: float, y: float) -> float:
        """Lateral distance of global (x, y) from the nearest centreline point, m."""
        if self._origin is None:
            return float("nan")
        lx, ly = self._course_xy(x, y)
        i = self._index
        h = self.path.heading[i]
        return -math.sin(h) * (lx - self.path.x[i]) + math.cos(h) * (ly - self.path.y[i])
