"""``vse-play``: publish a bag's messages on their topics, at recorded timing, with /clock.

    vse-play bags/sine_80kmh.mcap                 # recorded timing, /clock at 100 Hz
    vse-play bags/sine_80kmh.mcap --rate 0.5 --topics /imu/data /vehicle/twist
    vse-play my_bag_directory --max-speed         # as fast as reliable readers keep up
    vse-play bags/sine_80kmh.mcap --ros-args -r /imu/data:=/car1/imu/data   # remap, per topic

A bag is a rosbag2 directory, a single ``.mcap`` or a single ``.db3`` file, read with
``rosbags``. The recorded CDR bytes are published as they are (rclpy publishes
serialized messages given as ``bytes``), so nothing is deserialised on the way and a
subscriber receives exactly what was recorded. Timing follows the bag's log time
(receive time of the recording); /clock (rosgraph_msgs/Clock) carries that log time,
so a node with ``use_sim_time`` runs on bag time.

``BagPlayer`` is the reusable part: give it a node and a ``sleep`` function (the
default sleeps; an in-process test passes one that spins its executor).

Exit status: 0 on success; 2 on a bad option or a bag that cannot be played (missing,
not a bag, corrupt, truncated, empty): one line ``vse-play: error: ...`` on stderr
naming the bag and the reason, as ``vse-replay``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from vehicle_state_estimator import cli_help
from vehicle_state_estimator.replay.bag_source import BagError
from vehicle_state_estimator.ros.bag_messages import (
    BagMessage,
    bag_topics,
    message_class,
    read_messages,
    time_from_ns,
    to_rclpy,
)

__all__ = [  # the bag reading lives in bag_messages; importable from here too
    "BagMessage",
    "BagPlayer",
    "PlaybackResult",
    "bag_topics",
    "executor_sleep",
    "message_class",
    "read_messages",
    "time_from_ns",
    "to_rclpy",
]

PUBLISH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""QoS of the replayed topics: reliable (matches reliable and best-effort readers), deep."""

MAX_SPEED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""--max-speed: reliable and KEEP_ALL, so nothing is overwritten before a reliable reader has
it; pair it with a reliable KEEP_ALL subscription (the node's ``input_qos: reliable``)."""

CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
"""QoS of /clock (rclpy's and rclcpp's time sources subscribe best effort: this matches)."""

SPIN_SLICE_S = 0.001
"""Timeout of every ``spin_once`` of ``executor_sleep``, s (a wait overshoots by at most this)."""

YIELD_BATCH = 8
"""--max-speed: call ``sleep(0)`` every this many messages (lets an in-process executor spin)."""

EXIT_ERROR = 2
"""Exit status of a bad option or bag (``vse-replay``'s ``EXIT_ERROR``)."""


def executor_sleep(executor: Executor) -> Callable[[float], None]:
    """A ``sleep`` for ``BagPlayer.play`` that spins ``executor`` instead of sleeping.

    With it, the player and its subscribers (e.g. the estimator node) share one thread:
    a positive wait spins until the deadline; ``sleep(0)`` (every ``YIELD_BATCH``
    messages at --max-speed) handles up to ``YIELD_BATCH`` ready callbacks, so the
    subscribers see the topics in bag order.

    Every ``spin_once`` gets the same timeout, ``SPIN_SLICE_S``: rclpy's executor starts
    a new pass over the ready entities whenever the arguments of ``spin_once`` change,
    and a pass serves them in creation order. With a timeout of "the time left" each
    call, the first subscription (the IMU) was taken again and again while the later
    ones (steering, wheels) waited: they fell behind by more than the step assembler's
    ``sync_window`` and their steps ran with them stale.
    """

    def sleep(seconds: float) -> None:
        if seconds <= 0.0:
            for _ in range(YIELD_BATCH):
                executor.spin_once(timeout_sec=SPIN_SLICE_S)
            return
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=SPIN_SLICE_S)

    return sleep


@dataclass
class PlaybackResult:
    """What a playback did.

    Attributes:
        published: messages published, per topic.
        clock_messages: /clock messages published.
        first_log_time_ns: log time of the first message, ns (0 when the bag was empty).
        last_log_time_ns: log time of the last message, ns.
        wall_time_s: duration of the playback, s.
        pacing_waits: waits issued to keep the recorded timing (0 with ``max_speed``).
    """

    published: dict[str, int] = field(default_factory=dict)
    clock_messages: int = 0
    first_log_time_ns: int = 0
    last_log_time_ns: int = 0
    wall_time_s: float = 0.0
    pacing_waits: int = 0

    @property
    def total(self) -> int:
        """All messages published (without /clock)."""
        return sum(self.published.values())


class BagPlayer:
    """Publishes one bag through the publishers of ``node``."""

    def __init__(
        self,
        node: Node,
        path: str | Path,
        topics: Iterable[str] | None = None,
        rate: float = 1.0,
        max_speed: bool = False,
        clock_hz: float = 100.0,
        duration_s: float | None = None,
    ) -> None:
        """Open the bag and create one publisher per topic (and /clock).

        Args:
            node: node that owns the publishers.
            path: rosbag2 directory, .mcap or .db3 file.
            topics: only these topics (None: all).
            rate: playback speed factor (2 = twice as fast as recorded), > 0.
            max_speed: ignore the recorded timing; publish as fast as possible with reliable
                KEEP_ALL publishers (the DDS reliability protocol delivers everything to
                reliable readers) and wait at the end until every reader acknowledged.
            clock_hz: /clock publication rate in bag time, Hz; 0 disables /clock.
            duration_s: play only the first ``duration_s`` seconds of bag time (None: all).

        Raises:
            ValueError: bad rate, unknown topic or unavailable message type.
            BagError: the bag is missing, unreadable or holds no messages (named).
        """
        if not rate > 0.0:
            raise ValueError(f"rate must be > 0, got {rate}")
        self.path = Path(path)
        available = bag_topics(self.path)
        selected = dict(available) if topics is None else {}
        for topic in topics or ():
            if topic not in available:
                raise ValueError(f"topic {topic!r} is not in {self.path} ({sorted(available)})")
            selected[topic] = available[topic]
        self.topics = selected
        self.rate = rate
        self.max_speed = max_speed
        self.duration_ns = None if duration_s is None else round(duration_s * 1e9)
        self.clock_period_ns = round(1e9 / clock_hz) if clock_hz > 0 else 0
        self._node = node
        self._publishers = {
            topic: node.create_publisher(
                message_class(msgtype), topic, MAX_SPEED_QOS if max_speed else PUBLISH_QOS
            )
            for topic, msgtype in selected.items()
        }
        self._clock = node.create_publisher(Clock, "/clock", CLOCK_QOS) if clock_hz > 0 else None

    def subscriber_counts(self) -> dict[str, int]:
        """Topic -> number of matched subscriptions."""
        return {t: p.get_subscription_count() for t, p in self._publishers.items()}

    def published_names(self, topics: Iterable[str]) -> list[str]:
        """The names ``topics`` (the bag's) are published on, after remapping."""
        return [self._publishers[t].topic_name for t in topics]

    def wait_for_subscribers(
        self,
        topics: Iterable[str] | None = None,
        timeout_s: float = 5.0,
        sleep: Callable[[float], None] = time.sleep,
        settle_s: float | None = None,
        now: Callable[[], float] = time.monotonic,
    ) -> bool:
        """Wait until every one of ``topics`` (default: all) has a subscriber; False if not.

        Gives up at ``timeout_s`` or, with ``settle_s``, once at least one of them has a
        subscriber and no other has found one for ``settle_s`` seconds: a node subscribes
        to all its inputs at once, so a topic still without a reader then is one it does
        not read (the velocity sensor's, with ``measure_velocity`` false).
        """
        names = list(self._publishers if topics is None else topics)
        start = now()
        matched, last_match = 0, start
        while now() - start < timeout_s:
            count = sum(self._publishers[t].get_subscription_count() > 0 for t in names)
            if count == len(names):
                return True
            if count > matched:
                matched, last_match = count, now()
            if settle_s is not None and matched > 0 and now() - last_match >= settle_s:
                return False
            sleep(0.01)
        return False

    def destroy(self) -> None:
        """Destroy the publishers."""
        for publisher in self._publishers.values():
            self._node.destroy_publisher(publisher)
        if self._clock is not None:
            self._node.destroy_publisher(self._clock)

    def _publish_clock(self, stamp_ns: int, result: PlaybackResult) -> None:
        if self._clock is not None:
            self._clock.publish(Clock(clock=time_from_ns(stamp_ns)))
            result.clock_messages += 1

    def play(
        self,
        sleep: Callable[[float], None] = time.sleep,
        ok: Callable[[], bool] = lambda: True,
    ) -> PlaybackResult:
        """Publish the whole bag; return what was published.

        Args:
            sleep: called with the wall time to wait before the next message, s (and
                with 0 between ``--max-speed`` batches). Pass a function that spins an
                executor to play in the same thread as the subscribers.
            ok: polled before every message; playback stops when it returns False.
        """
        result = PlaybackResult(published={topic: 0 for topic in self._publishers})
        started = time.monotonic()
        first = None
        last_clock = None
        since_yield = 0
        for message in read_messages(self.path, self._publishers):
            if not ok():
                break
            stamp = message.log_time_ns
            if first is None:
                first = stamp
                result.first_log_time_ns = stamp
                started = time.monotonic()
            if self.duration_ns is not None and stamp - first > self.duration_ns:
                break
            if not self.max_speed:
                due = started + (stamp - first) * 1e-9 / self.rate
                wait = due - time.monotonic()
                if wait > 2e-4:
                    result.pacing_waits += 1
                    sleep(wait)
            if self.clock_period_ns and (
                last_clock is None or stamp - last_clock >= self.clock_period_ns
            ):
                self._publish_clock(stamp, result)
                last_clock = stamp
            self._publishers[message.topic].publish(message.data)
            result.published[message.topic] += 1
            result.last_log_time_ns = stamp
            since_yield += 1
            if self.max_speed and since_yield >= YIELD_BATCH:
                since_yield = 0
                sleep(0.0)
        self._wait_acked(sleep)
        if first is not None and last_clock != result.last_log_time_ns:
            self._publish_clock(result.last_log_time_ns, result)
        result.wall_time_s = time.monotonic() - started
        return result

    def _wait_acked(self, sleep: Callable[[float], None], timeout_s: float = 30.0) -> bool:
        """Wait until every reliable reader acknowledged everything sent; False on timeout."""
        end = time.monotonic() + timeout_s
        for publisher in self._publishers.values():
            while not publisher.wait_for_all_acked(Duration(nanoseconds=0)):
                if time.monotonic() > end:
                    return False
                sleep(0.002)
        return True


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """Command-line options (ROS arguments removed)."""
    first, examples = __doc__.split("\n\n")[:2]
    parser = cli_help.parser("vse-play", first, epilog="examples:\n" + examples)
    parser.add_argument("bag", type=Path, help="rosbag2 directory, .mcap or .db3 file")
    parser.add_argument(
        "--rate", type=float, default=1.0, help="speed factor of the recorded timing"
    )
    parser.add_argument(
        "--max-speed",
        action="store_true",
        help="ignore the recorded timing; as fast as reliable subscribers acknowledge",
    )
    parser.add_argument(
        "--topics",
        nargs="+",
        default=None,
        help="only these topics (default: every topic of the bag)",
    )
    parser.add_argument(
        "--clock-hz", type=float, default=100.0, help="/clock rate in bag time, Hz (0: off)"
    )
    parser.add_argument(
        "--wait-subscribers",
        type=float,
        default=10.0,
        metavar="S",
        help="wait up to S seconds for a subscriber on every sensor topic before playing "
        "(0.5 s after the last one found once some have one)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="play only the first DURATION s of the bag (default: all of it)",
    )
    parser.add_argument("--loop", action="store_true", help="play again and again")
    return parser.parse_args(list(argv)[1:])


SETTLE_S = 0.5
"""``--wait-subscribers`` stops waiting this long after the last topic that found a reader."""

TRUTH_PREFIX = "/ground_truth/"
"""Topics ``--wait-subscribers`` does not wait for (the simulator's truth)."""


def _error(text: str) -> int:
    """One line ``vse-play: error: text`` on stderr; the exit status of an error."""
    print(f"vse-play: error: {text}", file=sys.stderr)
    return EXIT_ERROR


def main(args: Sequence[str] | None = None) -> int:
    """Play a bag; 0 on success, 2 on a bad bag or option (one line on stderr)."""
    argv = list(sys.argv if args is None else args)
    options = parse_arguments(remove_ros_args(argv))
    try:
        bag_topics(options.bag)  # a bad bag is said before ROS starts
    except BagError as error:
        return _error(str(error))
    for option, value, zero_allowed in (
        ("--rate", options.rate, False),
        ("--clock-hz", options.clock_hz, True),
        ("--wait-subscribers", options.wait_subscribers, True),
        ("--duration", options.duration, False),
    ):
        if value is not None and not (
            math.isfinite(value) and (value >= 0.0 if zero_allowed else value > 0.0)
        ):
            return _error(f"{option} {value:g}: must be {'>= 0' if zero_allowed else '> 0'}")
    rclpy.init(args=argv)
    node = rclpy.create_node("vse_player")
    logger = node.get_logger()
    try:
        player = BagPlayer(
            node,
            options.bag,
            topics=options.topics,
            rate=options.rate,
            max_speed=options.max_speed,
            clock_hz=options.clock_hz,
            duration_s=options.duration,
        )
        # the simulator's ground truth is for vse-replay, no estimator subscribes to it
        awaited = [t for t in player.subscriber_counts() if not t.startswith(TRUTH_PREFIX)]
        if not player.wait_for_subscribers(
            awaited, timeout_s=options.wait_subscribers, settle_s=SETTLE_S
        ):
            counts = player.subscriber_counts()
            missing = [t for t in awaited if counts[t] == 0]
            names = ", ".join(player.published_names(missing))
            if len(missing) < len(awaited):
                logger.info(f"no subscriber on {names} (the others have one); playing it anyway")
            else:
                logger.warning(
                    f"no subscriber on {names} within {options.wait_subscribers:g} s; playing "
                    "anyway: a node that subscribes later misses the start of the bag (start "
                    "it first, or give --wait-subscribers more time)"
                )
        while True:
            result = player.play(ok=rclpy.ok)
            logger.info(
                f"played {result.total} messages on {len(result.published)} topics in "
                f"{result.wall_time_s:.2f} s ({result.clock_messages} /clock)"
            )
            if not options.loop or not rclpy.ok():
                break
    except BagError as error:
        return _error(str(error))
    except ValueError as error:  # a bad --rate or --topics (the message names it)
        return _error(str(error))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # rcl's RCLError: a publish after a Ctrl-C shut the context down
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
