"""Node benchmark: can the node keep up with seven input topics at 1 kHz?

Three processes, so that each one's CPU use is its own:

* the node (``VehicleStateEstimatorNode`` with the default four-wheel configuration
  and the chosen executor; its log at ERROR: the inputs' expected "no message yet"
  and "stale" warnings around the run are not shown); it measures its own CPU time
  (``resource.getrusage``) over the measurement window and reports what the pipeline
  received;
* a publisher sending the seven inputs (IMU, twist, steering, four wheel forces) at
  ``rate_hz``, all with the same header stamp per step, recording when each step was
  sent;
* a recorder of ``~/twist`` (one estimate per step), recording when each arrived.

Latency is input-to-output: receive time of the estimate of step k minus the time the
publisher started sending step k (wall clock, one machine), ms. CPU share is the node
process's user + system CPU time over the wall time of the window (1.0 = one core).

    python -m vehicle_state_estimator.ros.benchmark_node --duration 5 --executor both
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import resource
import sys
import threading
import time
from collections.abc import Sequence
from multiprocessing.synchronize import Event
from typing import Any

import numpy as np

from vehicle_state_estimator import cli_help

EXECUTOR_NAMES = ("events", "single_threaded")

RSS_SAMPLE_PERIOD_S = 5.0
"""The node's RSS is sampled this often over the window: growth that stops (queues filling
to their depth while the node is behind) tells apart from growth that goes on (a leak)."""


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _rss_mb() -> float:
    """Resident set size of this process now, MB (Linux /proc; NaN elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as stream:
            return int(stream.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        return math.nan


def _context(domain_id: int) -> Any:
    """A started rclpy Context of this process on ROS domain ``domain_id``."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    return context


def _node_process(
    domain_id: int,
    executor_name: str,
    overrides: dict[str, Any],
    ready: Event,
    measure: Event,
    finished: Event,
    stop: Event,
    results: Any,
) -> None:
    """Run the node until ``stop``; report CPU share over [measure, finished], input counts."""
    from rclpy.logging import LoggingSeverity, set_logger_level
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from vehicle_state_estimator.ros.command_line import NODE_NAME
    from vehicle_state_estimator.ros.executors import EXECUTORS
    from vehicle_state_estimator.ros.node import VehicleStateEstimatorNode

    context = _context(domain_id)
    # its inputs' warnings before the publisher starts and after it stops are expected
    # here: errors only, so that the figures are not buried in them
    set_logger_level(NODE_NAME, LoggingSeverity.ERROR)
    node = VehicleStateEstimatorNode(
        context=context,
        parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
    )
    executor = EXECUTORS[executor_name](context=context)
    executor.add_node(node)
    stopped = Future()
    window: dict[str, float] = {}

    rss: list[float] = []  # sampled every RSS_SAMPLE_PERIOD_S over the window, MB

    def watch() -> None:  # a thread: the window is exact even while the executor is busy
        measure.wait()
        window.update(cpu0=_cpu_seconds(), wall0=time.monotonic(), load0=os.getloadavg()[0])
        rss.append(_rss_mb())
        while not finished.wait(RSS_SAMPLE_PERIOD_S):
            rss.append(_rss_mb())
        rss.append(_rss_mb())
        window.update(cpu1=_cpu_seconds(), wall1=time.monotonic(), load1=os.getloadavg()[0])
        stop.wait()
        stopped.set_result(True)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    ready.set()
    try:
        while not stopped.done():
            executor.spin_until_future_complete(stopped, timeout_sec=0.5)
        watcher.join()
        cpu1, wall1 = window["cpu1"], window["wall1"]
        stats = node.pipeline.statistics
        results.put(
            {
                "received": {n: s.received for n, s in stats.inputs.items() if s.received},
                "rejected": stats.total_rejected(),
                "steps": stats.steps,
                "published": node.outputs.statistics.published,
                "step_time_us_p50": 1e6 * float(np.median(stats.step_time_s)),
                "cpu_share": (cpu1 - window["cpu0"]) / max(wall1 - window["wall0"], 1e-9),
                "rss_growth_mb": rss[-1] - rss[0],
                "rss_growth_second_half_mb": rss[-1] - rss[len(rss) // 2],
                "rss_peak_growth_mb": max(rss) - rss[0],
                "load_average": (window["load0"], window["load1"]),
                "lost": sum(s.lost for s in stats.inputs.values()),
                "missed": sum(s.missed for s in stats.inputs.values()),
            }
        )
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


def _publisher(
    domain_id: int,
    rate_hz: float,
    warmup_s: float,
    duration_s: float,
    measure: Event,
    finished: Event,
    results: Any,
) -> None:
    """Publish the seven inputs at ``rate_hz`` for warmup + duration; report send times."""
    import rclpy
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, JointState

    from vehicle_state_estimator.parameters import defaults
    from vehicle_state_estimator.signals import WHEELS

    context = _context(domain_id)
    node = rclpy.create_node("vse_benchmark_publisher", context=context)
    topics = defaults()
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    imu, twist, steering = Imu(), TwistStamped(), JointState()
    # the frames the node expects by default: a clean run, no frame_id mismatch per message
    imu.header.frame_id = topics["frames.imu"]
    twist.header.frame_id = topics["frames.twist"]
    imu.angular_velocity.z = 0.072
    twist.twist.linear.x = 20.0
    steering.name = [f"{w}_steer" for w in WHEELS]
    steering.position = [0.01, 0.01, 0.0, 0.0]
    wrenches = [WrenchStamped() for _ in WHEELS]
    for w, wrench in zip(WHEELS, wrenches, strict=True):
        wrench.header.frame_id = topics[f"frames.wheel_forces.{w}"]
        wrench.wrench.force.x, wrench.wrench.force.y, wrench.wrench.force.z = 50.0, 550.0, 3750.0
    channels = [
        (node.create_publisher(Imu, topics["topics.imu"], qos), imu),
        (node.create_publisher(TwistStamped, topics["topics.twist"], qos), twist),
        (node.create_publisher(JointState, topics["topics.steering"], qos), steering),
        *[
            (node.create_publisher(WrenchStamped, topics[f"topics.wheel_forces.{w}"], qos), m)
            for w, m in zip(WHEELS, wrenches, strict=True)
        ],
    ]
    end = time.monotonic() + 20.0
    while time.monotonic() < end and not all(p.get_subscription_count() for p, _ in channels):
        time.sleep(0.01)
    time.sleep(0.5)  # let the best-effort readers settle

    n_warmup = round(warmup_s * rate_hz)
    n = n_warmup + round(duration_s * rate_hz)
    sent_at = np.zeros(n)
    start = time.monotonic()
    wall_start = time.time()
    for k in range(n):
        due = start + k / rate_hz
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        if k == n_warmup:
            measure.set()
        total_ns = round((wall_start + k / rate_hz) * 1e9)
        sec, nanosec = total_ns // 1_000_000_000, total_ns % 1_000_000_000
        sent_at[k] = time.time()
        for publisher, msg in channels:
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            publisher.publish(msg)
    finished.set()
    lag = time.monotonic() - (start + (n - 1) / rate_hz)
    results.put(
        {
            "wall_start": wall_start,
            "sent_at": sent_at,
            "sent_per_topic": n,
            "n_warmup": n_warmup,
            "publisher_lag_s": lag,
        }
    )
    node.destroy_node()
    context.try_shutdown()


def _recorder(domain_id: int, ready: Event, stop: Event, results: Any) -> None:
    """Record the arrival time of every ``~/twist`` estimate, by header stamp (ns)."""
    import rclpy
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.task import Future

    context = _context(domain_id)
    node = rclpy.create_node("vse_benchmark_recorder", context=context)
    stamps: list[int] = []
    arrivals: list[float] = []

    def on_twist(msg: TwistWithCovarianceStamped) -> None:
        arrivals.append(time.time())
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)

    subscription = node.create_subscription(
        TwistWithCovarianceStamped,
        "/vehicle_state_estimator/twist",
        on_twist,
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
    )
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    never = Future()
    end = time.monotonic() + 20.0
    while time.monotonic() < end and subscription.get_publisher_count() == 0:
        executor.spin_until_future_complete(never, timeout_sec=0.01)
    ready.set()
    while not stop.is_set():
        executor.spin_until_future_complete(never, timeout_sec=0.05)
    results.put({"stamps": np.array(stamps, dtype=np.int64), "arrivals": np.array(arrivals)})
    node.destroy_node()
    context.try_shutdown()


def _wait(event: Event, process: mp.process.BaseProcess, timeout_s: float, error: str) -> None:
    end = time.monotonic() + timeout_s
    while not event.wait(0.1):
        if not process.is_alive() or time.monotonic() > end:
            raise RuntimeError(error)


def run(
    executor: str = "events",
    rate_hz: float = 1000.0,
    duration_s: float = 5.0,
    warmup_s: float = 1.0,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Measure the node at ``rate_hz`` on seven topics; return the figures.

    Returns:
        dict with ``sent`` / ``received`` (messages per input), ``dropped`` (sent minus
        received, all inputs), ``outputs`` (estimates received by the recorder),
        ``latency_ms`` (p50, p99, max), ``node_cpu_share`` (fraction of one core over
        the window after the warm-up), step counts and the filter's step time.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain_id = 200 + os.getpid() % 32  # the node tests use 100..200
    spawn = mp.get_context("spawn")
    ready_node, ready_recorder = spawn.Event(), spawn.Event()
    measure, finished, stop = spawn.Event(), spawn.Event(), spawn.Event()
    node_q, pub_q, rec_q = spawn.Queue(), spawn.Queue(), spawn.Queue()
    params = {"diagnostics_period": 1.0, **(overrides or {})}
    node_p = spawn.Process(
        target=_node_process,
        args=(domain_id, executor, params, ready_node, measure, finished, stop, node_q),
    )
    rec_p = spawn.Process(target=_recorder, args=(domain_id, ready_recorder, stop, rec_q))
    pub_p = spawn.Process(
        target=_publisher, args=(domain_id, rate_hz, warmup_s, duration_s, measure, finished, pub_q)
    )
    processes = [node_p, rec_p, pub_p]
    try:
        node_p.start()
        _wait(ready_node, node_p, 120.0, "the node did not start")
        rec_p.start()
        _wait(ready_recorder, rec_p, 30.0, "the recorder did not connect to the node")
        pub_p.start()
        sent = pub_q.get(timeout=warmup_s + duration_s + 60.0)
        time.sleep(0.5)  # the last estimates in flight
        stop.set()
        node = node_q.get(timeout=30.0)
        recorded = rec_q.get(timeout=30.0)
    finally:
        stop.set()
        for process in processes:
            if process.pid is None:
                continue
            process.join(timeout=10.0)
            if process.is_alive():
                process.kill()
    return _summary(executor, rate_hz, duration_s, sent, node, recorded)


def _summary(
    executor: str,
    rate_hz: float,
    duration_s: float,
    sent: dict[str, Any],
    node: dict[str, Any],
    recorded: dict[str, Any],
) -> dict[str, Any]:
    n = sent["sent_per_topic"]
    k = np.rint((recorded["stamps"] * 1e-9 - sent["wall_start"]) * rate_hz).astype(np.int64)
    valid = (k >= sent["n_warmup"]) & (k < n)
    latency_ms = 1e3 * (recorded["arrivals"][valid] - sent["sent_at"][k[valid]])
    received = node["received"]
    total_received = sum(received.values())

    def pct(q: float) -> float:
        return round(float(np.percentile(latency_ms, q)), 3) if latency_ms.size else math.nan

    return {
        "executor": executor,
        "rate_hz": rate_hz,
        "duration_s": duration_s,
        "topics": len(received) if received else 7,
        "sent_per_topic": n,
        "sent": 7 * n,
        "received": total_received,
        "received_per_input": received,
        "dropped": 7 * n - total_received,
        "rejected": node["rejected"],
        "steps": node["steps"],
        "published": node["published"],
        "outputs_received": int(recorded["stamps"].size),
        "latency_ms": {"p50": pct(50), "p99": pct(99), "max": pct(100)},
        "node_cpu_share": round(node["cpu_share"], 3),
        "filter_step_time_us_p50": round(node["step_time_us_p50"], 1),
        "publisher_lag_s": round(sent["publisher_lag_s"], 4),
        "node_rss_growth_mb": round(node["rss_growth_mb"], 2),
        "node_rss_growth_second_half_mb": round(node["rss_growth_second_half_mb"], 2),
        "node_rss_peak_growth_mb": round(node["rss_peak_growth_mb"], 2),
        "load_average": [round(v, 2) for v in node["load_average"]],
        "cpu_count": os.cpu_count(),
        "lost_reported": node["lost"],
        "missed_by_stamps": node["missed"],
        "first_missing_steps": sorted(set(range(n)) - set(k.tolist()))[:5],
    }


def compare(rate_hz: float = 1000.0, duration_s: float = 5.0) -> dict[str, dict[str, Any]]:
    """``run`` with each executor in turn."""
    return {name: run(name, rate_hz, duration_s) for name in EXECUTOR_NAMES}


def main(argv: Sequence[str] | None = None) -> int:
    """Print the benchmark figures as JSON; 1 when inputs were dropped."""
    parser = cli_help.parser("python -m vehicle_state_estimator.ros.benchmark_node", __doc__)
    parser.add_argument("--rate", type=float, default=1000.0, help="steps per second, Hz")
    parser.add_argument("--duration", type=float, default=5.0, help="measured time, s")
    parser.add_argument(
        "--executor",
        choices=(*EXECUTOR_NAMES, "both"),
        default="both",
        help="executor of the node under test; both: one run each",
    )
    options = parser.parse_args(argv)
    if options.executor == "both":
        report: Any = compare(options.rate, options.duration)
        dropped = any(r["dropped"] for r in report.values())
    else:
        report = run(options.executor, options.rate, options.duration)
        dropped = bool(report["dropped"])
    print(json.dumps(report, indent=2))
    return 1 if dropped else 0


if __name__ == "__main__":
    sys.exit(main())
