"""Whether the wheel loads put the CoG where ``vehicle.cog_to_front_axle`` / ``_rear_axle`` say.

A car at rest or at a steady speed carries its weight on the axles in the ratio of
the CoG's distances to them: the front axle's share of the load is

    s = (Fz_FL + Fz_FR) / sum_i Fz_i = lr / (lf + lr)

(moments about the rear axle). The yaw balance the filters solve,
Iz dr/dt = lf Fy_front - lr Fy_rear, needs the same lf and lr: in steady cornering it
splits the lateral force between the axles in the ratio lr : lf, so a CoG configured
5 % of the wheelbase too far forward took the four-wheel filter on the sample lane
changes from 0.08-0.09 to 0.17-0.20 deg and on the 95 km/h circle from 0.08 to 0.64
(docs/accuracy.md, The CoG position). A datasheet's weight distribution without
the driver, the fuel or the luggage is easily that far off; the bearings measure it.

Method: the longitudinal acceleration the forces make, ax = g sum Fx / sum Fz,
low-passed (first order, ``FILTER_TIME``) forward and backward in time: both fall
below the bound 1.5 s from a 0.6 g stop, when the pitch has settled; the samples kept
where both |ax| are below ``MAX_ACCELERATION`` (braking and accelerating move load
between the axles by m ax h / L) and the speed below ``MAX_SPEED`` (aerodynamic lift
and downforce grow with its square). The share is the kept samples' load on the
front wheels over their whole load, determined with at least ``MIN_STEADY_S`` of them.

The commonroad plant of ``vse-simulate`` keeps its unsprung masses' load at the axles
but their lateral inertia at the sprung mass's CoG (its reference point), so there
the loads put the CoG 0.4-1.4 % of the wheelbase behind the plant's (0.616 / 0.631
Ford, 0.545 / 0.552 BMW, 0.530 / 0.534 VW) and the plant's own lf, lr score better.
On a real car the unsprung masses corner with their axles, and the loads' CoG, the one
a team weighs on four scales, is the one the yaw balance needs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from vehicle_state_estimator.log_checks.lateral_balance import GRAVITY, low_pass

FILTER_TIME = 0.5
"""Time constant of the low-pass of ax, s."""
MAX_ACCELERATION = 0.3
"""Largest |low-passed ax| of a kept sample, m/s^2 (moves the share by ~0.007 on a car)."""
MAX_SPEED = 30.0
"""Largest speed of a kept sample, m/s (108 km/h; a road car's lift is small below)."""
MIN_STEADY_S = 2.0
"""Least time of kept samples for a determined share, s."""
NOTE_ABOVE = 0.03
"""A determined |s - lr / L| above this is worth a note (a CoG 3 % of L off). With the
right vehicle block the simulated test plan is at most 0.018 off (the Ford under x10
force noise and a biased wheel; the plant's own offset, module docstring, is 0.014)."""


@dataclass(frozen=True)
class LoadSplit:
    """The front axle's share of the wheel loads over a log.

    Attributes:
        front_share: s = front load / whole load over the kept samples (NaN: none).
        steady_s: time of the kept samples, s.
        determined: enough kept samples (``MIN_STEADY_S``).
        reason: why not, when not determined ("" when determined).
    """

    front_share: float
    steady_s: float
    determined: bool
    reason: str

    def advice(self, lf: float, lr: float) -> str:
        """``split_advice`` for a CoG configured at ``lf``, ``lr`` (m); "" if not determined."""
        if not self.determined:
            return ""
        return split_advice(self.front_share, self.steady_s, lf, lr)

    def report(self) -> dict[str, Any]:
        """The REPORT.json entry (``load_split``)."""
        out = asdict(self)
        if not math.isfinite(out["front_share"]):
            out["front_share"] = None
        return out


def measure_load_split(
    stamp_s: np.ndarray, speed: np.ndarray, fx: np.ndarray, fz: np.ndarray
) -> LoadSplit:
    """Measure s (module docstring) over the steps that carry every wheel's Fx and Fz.

    Args:
        stamp_s: step stamps, s (increasing).
        speed: measured Vx, m/s (NaN: missing; such steps are left out).
        fx: (n, 4) wheel-frame Fx FL FR RL RR, N.
        fz: (n, 4) wheel loads, N.
    """
    t = np.asarray(stamp_s, dtype=float)
    fz = np.asarray(fz, dtype=float)
    front = fz[:, 0] + fz[:, 1]
    load = front + fz[:, 2] + fz[:, 3]  # NaN when a wheel's load is
    push = np.sum(fx, axis=1)
    ok = np.isfinite(load) & np.isfinite(push) & (load > 0.0)
    ok &= np.isfinite(t) & np.isfinite(speed)
    if np.count_nonzero(ok) < 3:
        return LoadSplit(math.nan, 0.0, False, "no steps with every wheel's Fx and Fz")
    t, load, front = t[ok], load[ok], front[ok]
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        return LoadSplit(math.nan, 0.0, False, "step stamps do not increase")
    ax = GRAVITY * push[ok] / load
    # forward and backward: a sample shortly before a stop is left out like one after it
    ax_after = low_pass(ax, dt, FILTER_TIME)
    ax_before = low_pass(ax[::-1], dt, FILTER_TIME)[::-1]
    kept = (np.maximum(np.abs(ax_after), np.abs(ax_before)) < MAX_ACCELERATION) & (
        np.abs(np.asarray(speed)[ok]) < MAX_SPEED
    )
    steady_s = float(np.count_nonzero(kept)) * dt
    if steady_s < MIN_STEADY_S:
        return LoadSplit(
            math.nan,
            steady_s,
            False,
            f"{steady_s:.1f} s below {MAX_ACCELERATION:g} m/s^2 and {3.6 * MAX_SPEED:.0f} km/h "
            f"(needs {MIN_STEADY_S:g} s)",
        )
    share = float(np.sum(front[kept]) / np.sum(load[kept]))
    return LoadSplit(share, steady_s, True, "")


def split_advice(front_share: float, steady_s: float, lf: float, lr: float) -> str:
    """The advice on a determined share off lr / (lf + lr) by more than ``NOTE_ABOVE``.

    ``lf``, ``lr``: the configured CoG to front / rear axle distances, m. "" when the
    share agrees. The text ``vse-replay``'s note and the node's diagnostics share.
    """
    wheelbase = lf + lr
    configured = lr / wheelbase
    if not abs(front_share - configured) > NOTE_ABOVE:
        return ""
    rear = front_share * wheelbase
    front = wheelbase - rear
    where = "ahead of" if front < lf else "behind"
    return (
        f"in {steady_s:.0f} s at a steady speed the front wheels carry "
        f"{100 * front_share:.1f} % of the load where the configured CoG gives them "
        f"{100 * configured:.1f} % (lr / (lf + lr)): the CoG is {abs(lf - front):.2f} m "
        f"{where} where vehicle.cog_to_front_axle says (a CoG 5 % of the wheelbase forward "
        "took sample lane changes from 0.08 to 0.19 deg, a circle from 0.08 to 0.64). Set "
        f"vehicle.cog_to_front_axle: {front:.3f}, vehicle.cog_to_rear_axle: {rear:.3f} (the "
        "same wheelbase), or check the wheel loads' calibration (at rest each wheel's Fz is "
        "its scale weight)"
    )
