"""Estimate -> the node's output topics, never publishing a non-finite value.

Topics, in the node's namespace:

* ``~/sideslip_angle`` std_msgs/Float64, rad.
* ``~/cornering_stiffness/<tyre>`` std_msgs/Float64, N/rad; tyres are the keys of
  ``Estimate.cornering_stiffness`` (``WHEELS`` for four_wheel, ``AXLES`` for bicycle).
* ``~/twist`` geometry_msgs/TwistWithCovarianceStamped: (Vx, Vy, r) in m/s, m/s,
  rad/s with their covariance, stamped with the estimate's time, at the origin of
  ``frame_id`` (base_link): the CoG velocity transferred, Vy_bl = Vy - r * cog_x.
* ``~/sideslip_angle/with_variance`` and ``~/cornering_stiffness/<tyre>/with_variance``
  geometry_msgs/Vector3Stamped: ``vector.x`` the value (rad, N/rad), ``vector.y`` its
  variance from the state covariance (rad^2, (N/rad)^2), ``vector.z`` 0; the header
  stamp is the input step's stamp. No common_interfaces type is a stamped scalar with
  a variance (the sensor_msgs ones are named for other quantities); README "Outputs".
  Built and published only while they have a subscriber (checked every
  ``SUBSCRIBER_CHECK_PERIOD`` estimates): at 1 kHz five more messages per step cost
  the node CPU that an unused topic should not.
* ``~/tyre/<tyre>`` geometry_msgs/Vector3Stamped, models with a force-peak tyre
  (``*_load``, ``*_friction``) only: ``vector.x`` the instantaneous cornering
  stiffness dFy/dalpha (N/rad), ``vector.y`` the saturation indicator (0 linear, 1 at
  the force peak), ``vector.z`` 0 (``Estimate.tyre_slope`` / ``tyre_saturation``);
  published like the with_variance topics, only while subscribed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped, Vector3Stamped
from rclpy.node import Node
from std_msgs.msg import Float64

from msg_adapters.outputs import float64_message, time_message, twist_with_covariance_message
from vehicle_state_estimator.frames import cog_to_base_link
from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.models.tyre_state import TYRE_FUNCTIONS
from vehicle_state_estimator.ros.interfaces import OUTPUT_QOS, OUTPUT_TYPES
from vehicle_state_estimator.signals import Estimate

SUBSCRIBER_CHECK_PERIOD = 200
"""Estimates between two looks at the subscriber count of the with_variance topics."""


def tyre_names(model: str) -> tuple[str, ...]:
    """Tyres whose stiffness ``model`` estimates (keys of ``Estimate.cornering_stiffness``)."""
    return get_model(model).stiffness_keys


def is_finite(estimate: Estimate) -> bool:
    """True when every published field of ``estimate`` is finite (no NaN, no Inf)."""
    return (
        math.isfinite(estimate.sideslip)
        and math.isfinite(estimate.stamp)
        and bool(np.all(np.isfinite(estimate.velocity)))
        and bool(np.all(np.isfinite(estimate.velocity_covariance)))
        and all(math.isfinite(v) for v in estimate.cornering_stiffness.values())
        and math.isfinite(estimate.sideslip_variance)
        and all(math.isfinite(v) for v in estimate.cornering_stiffness_variance.values())
    )


@dataclass
class OutputStatistics:
    """Counters of the output side (for the diagnostics).

    Attributes:
        estimates: estimates handed to ``publish``.
        published: estimates published.
        skipped_non_finite: estimates not published because a field was NaN or Inf.
        last_publish_wall: time.monotonic() of the last publication, s (NaN before).
    """

    estimates: int = 0
    published: int = 0
    skipped_non_finite: int = 0
    last_publish_wall: float = math.nan


class EstimatePublishers:
    """The node's estimate publishers, with decimation and the non-finite guard."""

    def __init__(
        self, node: Node, model: str, frame_id: str, decimation: int, cog_x: float = 0.0
    ) -> None:
        """Create the publishers of ``model`` on ``node``.

        Args:
            node: the owning node (topics are in its private namespace).
            model: 'bicycle' or 'four_wheel' (selects the stiffness topics).
            frame_id: frame of the ``~/twist`` output.
            decimation: publish every n-th estimate (>= 1).
            cog_x: x of the CoG in ``frame_id``, m (the twist is moved to its origin).
        """
        self.frame_id = frame_id
        self.decimation = decimation
        self.cog_x = cog_x
        self.statistics = OutputStatistics()
        self._sideslip = node.create_publisher(Float64, "~/sideslip_angle", OUTPUT_QOS)
        self._twist = node.create_publisher(TwistWithCovarianceStamped, "~/twist", OUTPUT_QOS)
        self._stiffness = {
            tyre: node.create_publisher(Float64, f"~/cornering_stiffness/{tyre}", OUTPUT_QOS)
            for tyre in tyre_names(model)
        }
        self._sideslip_stamped = node.create_publisher(
            Vector3Stamped, "~/sideslip_angle/with_variance", OUTPUT_QOS
        )
        self._stiffness_stamped = {
            tyre: node.create_publisher(
                Vector3Stamped, f"~/cornering_stiffness/{tyre}/with_variance", OUTPUT_QOS
            )
            for tyre in tyre_names(model)
        }
        self._tyre = {
            tyre: node.create_publisher(Vector3Stamped, f"~/tyre/{tyre}", OUTPUT_QOS)
            for tyre in (tyre_names(model) if model in TYRE_FUNCTIONS else ())
        }
        self._stamped_wanted: dict[str, bool] = {}
        """'sideslip' / tyre -> its with_variance topic has a subscriber (refreshed)."""

    def _refresh_subscribers(self) -> None:
        self._stamped_wanted = {
            "sideslip": self._sideslip_stamped.get_subscription_count() > 0,
            **{
                tyre: publisher.get_subscription_count() > 0
                for tyre, publisher in self._stiffness_stamped.items()
            },
            **{
                f"tyre/{tyre}": publisher.get_subscription_count() > 0
                for tyre, publisher in self._tyre.items()
            },
        }

    @property
    def tyres(self) -> tuple[str, ...]:
        """Tyres with a ``~/cornering_stiffness/<tyre>`` publisher."""
        return tuple(self._stiffness)

    def publish(self, estimate: Estimate) -> bool:
        """Publish every ``decimation``-th estimate; False when one was skipped as non-finite."""
        stats = self.statistics
        stats.estimates += 1
        if (stats.estimates - 1) % self.decimation:
            return True
        if not is_finite(estimate):
            stats.skipped_non_finite += 1
            return False
        if stats.published % SUBSCRIBER_CHECK_PERIOD == 0:
            self._refresh_subscribers()
        wanted = self._stamped_wanted
        stamp = estimate.stamp_ns if estimate.stamp_ns >= 0 else estimate.stamp
        velocity, covariance = cog_to_base_link(
            estimate.velocity, estimate.velocity_covariance, self.cog_x
        )
        self._twist.publish(
            twist_with_covariance_message(OUTPUT_TYPES, stamp, self.frame_id, velocity, covariance)
        )
        self._sideslip.publish(float64_message(OUTPUT_TYPES, estimate.sideslip))
        if wanted["sideslip"]:
            self._sideslip_stamped.publish(
                self._with_variance(stamp, estimate.sideslip, estimate.sideslip_variance)
            )
        variances = estimate.cornering_stiffness_variance
        for tyre, value in estimate.cornering_stiffness.items():
            publisher = self._stiffness.get(tyre)
            if publisher is not None:
                publisher.publish(float64_message(OUTPUT_TYPES, value))
                if wanted[tyre]:
                    self._stiffness_stamped[tyre].publish(
                        self._with_variance(stamp, value, variances.get(tyre, math.nan))
                    )
        self._publish_tyres(stamp, estimate)
        stats.published += 1
        stats.last_publish_wall = time.monotonic()
        return True

    def _publish_tyres(self, stamp: float | int, estimate: Estimate) -> None:
        """``~/tyre/<tyre>``: (dFy/dalpha, saturation) of each subscribed, finite tyre."""
        slope, saturation = estimate.tyre_slope, estimate.tyre_saturation
        if slope is None or saturation is None:
            return
        for tyre, publisher in self._tyre.items():
            value, level = slope.get(tyre, math.nan), saturation.get(tyre, math.nan)
            if self._stamped_wanted[f"tyre/{tyre}"] and math.isfinite(value + level):
                publisher.publish(self._with_variance(stamp, value, level))

    def _with_variance(self, stamp: float | int, value: float, variance: float) -> Vector3Stamped:
        """Vector3Stamped (x = value, y = variance, z = 0) stamped with the step's stamp."""
        msg = Vector3Stamped()
        msg.header.stamp = time_message(OUTPUT_TYPES, stamp)
        msg.header.frame_id = self.frame_id
        msg.vector.x = float(value)
        msg.vector.y = float(variance)
        return msg

    def status_values(self) -> dict[str, str]:
        """Key/values of the diagnostics' output status."""
        stats = self.statistics
        return {
            "estimates": str(stats.estimates),
            "published": str(stats.published),
            "skipped_non_finite": str(stats.skipped_non_finite),
            "publish_decimation": str(self.decimation),
            "frame_id": self.frame_id,
            "cog_x": f"{self.cog_x:g}",
        }


class KeyedThrottle:
    """Rate-limits log lines per key (rclpy's throttle is per call site, not per reason)."""

    def __init__(self, period_s: float = 1.0) -> None:
        """Allow one line per key every ``period_s`` seconds (wall clock)."""
        self._period = period_s
        self._last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def allow(self, key: str) -> bool:
        """True when a line for ``key`` may be logged now."""
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < self._period:
            self.suppressed[key] = self.suppressed.get(key, 0) + 1
            return False
        self._last[key] = now
        return True
