"""vse-play: a bag written here is played; a subscriber gets every message and /clock advances."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")

rclpy = pytest.importorskip("rclpy")

from conftest import start_module  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from vehicle_state_estimator.ros.player import (  # noqa: E402
    BagPlayer,
    executor_sleep,
    main,
    read_messages,
    to_rclpy,
)

DOMAIN_ID = 100 + (os.getpid() + 37) % 100
N = 300  # messages per topic, 1 kHz
T0_NS = 1_700_000_000_000_000_000
RECEIVE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE, depth=1
)


def write_bag(path: Path, storage: StoragePlugin) -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    Imu_ = store.types["sensor_msgs/msg/Imu"]
    Twist_ = store.types["geometry_msgs/msg/TwistStamped"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    Quaternion = store.types["geometry_msgs/msg/Quaternion"]
    Twist = store.types["geometry_msgs/msg/Twist"]
    zeros9 = np.zeros(9)
    with Writer(path, version=9, storage_plugin=storage) as writer:
        imu_c = writer.add_connection("/imu/data", Imu_.__msgtype__, typestore=store)
        twist_c = writer.add_connection("/vehicle/twist", Twist_.__msgtype__, typestore=store)
        for k in range(N):
            t = T0_NS + k * 1_000_000
            header = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="imu")
            imu = Imu_(
                header=header,
                orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=zeros9,
                angular_velocity=Vector3(x=0.0, y=0.0, z=0.001 * k),
                angular_velocity_covariance=zeros9,
                linear_acceleration=Vector3(x=0.0, y=0.0, z=9.81),
                linear_acceleration_covariance=zeros9,
            )
            writer.write(imu_c, t, store.serialize_cdr(imu, Imu_.__msgtype__))
            twist = Twist_(
                header=Header(stamp=header.stamp, frame_id="base_link"),
                twist=Twist(linear=Vector3(x=20.0 + k, y=0.0, z=0.0), angular=Vector3(0, 0, 0)),
            )
            writer.write(twist_c, t + 1000, store.serialize_cdr(twist, Twist_.__msgtype__))


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bag") / "short"
    write_bag(path, StoragePlugin.MCAP)
    return path


class Recorder:
    def __init__(self, context) -> None:
        self.node = rclpy.create_node("vse_test_recorder", context=context)
        self.imu: list[Imu] = []
        self.twist: list[TwistStamped] = []
        self.clock: list[float] = []
        self.node.create_subscription(Imu, "/imu/data", self.imu.append, RECEIVE_QOS)
        self.node.create_subscription(
            TwistStamped, "/vehicle/twist", self.twist.append, RECEIVE_QOS
        )
        self.node.create_subscription(
            Clock,
            "/clock",
            lambda m: self.clock.append(m.clock.sec + 1e-9 * m.clock.nanosec),
            RECEIVE_QOS,
        )


def check_content(rec: Recorder) -> None:
    assert len(rec.imu) == N and len(rec.twist) == N
    for k, (imu, twist) in enumerate(zip(rec.imu, rec.twist, strict=True)):
        t = T0_NS + k * 1_000_000
        assert imu.header.stamp.sec * 10**9 + imu.header.stamp.nanosec == t
        assert imu.angular_velocity.z == pytest.approx(0.001 * k)
        assert imu.linear_acceleration.z == 9.81
        assert twist.twist.linear.x == 20.0 + k
        assert twist.header.frame_id == "base_link"


def test_read_and_convert(bag: Path) -> None:
    messages = list(read_messages(bag, topics=["/imu/data"]))
    assert len(messages) == N
    assert [m.log_time_ns for m in messages] == sorted(m.log_time_ns for m in messages)
    first = to_rclpy(messages[0])
    assert isinstance(first, Imu) and first.linear_acceleration.z == 9.81


def play_in_process(context, bag: Path, **options) -> tuple[Recorder, object]:
    rec = Recorder(context)
    player_node = rclpy.create_node("vse_test_player", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec.node)
    executor.add_node(player_node)

    spin = executor_sleep(executor)

    try:
        player = BagPlayer(player_node, bag, **options)
        assert player.wait_for_subscribers(sleep=spin)
        result = player.play(sleep=spin)
        end = time.monotonic() + 5.0
        while (len(rec.imu) < N or len(rec.twist) < N) and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        spin(0.05)
    finally:
        executor.shutdown()
        player_node.destroy_node()
        rec.node.destroy_node()
    return rec, result


def test_play_recorded_timing_with_clock(context, bag: Path) -> None:
    rec, result = play_in_process(context, bag)
    check_content(rec)
    assert result.total == 2 * N
    # Paced: the bag spans 0.3 s and cannot be played faster (load only slows it down).
    assert result.wall_time_s > 0.25
    assert result.pacing_waits > 0
    clock = rec.clock
    assert len(clock) >= 25  # 100 Hz of bag time over 0.3 s
    assert all(b > a for a, b in zip(clock, clock[1:], strict=False))
    assert clock[0] == pytest.approx(T0_NS * 1e-9)
    assert clock[-1] == pytest.approx((T0_NS + (N - 1) * 1_000_000 + 1000) * 1e-9)


def test_play_topics_filter_and_max_speed(context, bag: Path) -> None:
    rec, result = play_in_process(context, bag, topics=["/vehicle/twist"], max_speed=True)
    assert result.published == {"/vehicle/twist": N}
    assert not rec.imu and len(rec.twist) == N
    assert result.pacing_waits == 0  # no wall-clock bound: timings are noisy on a loaded machine


def test_unknown_topic_is_refused(context, bag: Path) -> None:
    node = rclpy.create_node("vse_test_player_bad", context=context)
    try:
        with pytest.raises(ValueError, match="not in"):
            BagPlayer(node, bag, topics=["/nope"])
    finally:
        node.destroy_node()


def test_vse_play_command_line(context, tmp_path: Path) -> None:
    """The console entry point in its own process, a .db3 bag at twice the recorded rate."""
    path = tmp_path / "short_db3"
    write_bag(path, StoragePlugin.SQLITE3)
    db3 = next(path.glob("*.db3"))
    rec = Recorder(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec.node)
    process = start_module(
        "vehicle_state_estimator.ros.player",
        [str(db3), "--rate", "2", "--wait-subscribers", "10"],
        DOMAIN_ID,
    )
    try:
        end = time.monotonic() + 30.0
        while process.poll() is None and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 2.0
        while len(rec.twist) < N and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        output = process.communicate(timeout=10)[0]
    finally:
        if process.poll() is None:
            process.kill()
        executor.shutdown()
        rec.node.destroy_node()
    assert process.returncode == 0, output
    assert f"played {2 * N} messages" in output
    check_content(rec)
    assert rec.clock and rec.clock[-1] > rec.clock[0]


SAMPLE_BAG = Path(__file__).resolve().parents[1] / "bags" / "sine_80kmh.mcap"
INPUTS = [
    "/imu/data",
    "/vehicle/twist",
    "/steering/joint_states",
    *(f"/wheel_forces/{w}" for w in ("front_left", "front_right", "rear_left", "rear_right")),
]


@pytest.mark.skipif(not SAMPLE_BAG.exists(), reason="no sample bag")
def test_player_drives_the_node_in_process(context) -> None:
    """Player -> node in one thread at max speed, on sim time: every step, none held."""
    from vehicle_state_estimator.ros.node import VehicleStateEstimatorNode

    node = VehicleStateEstimatorNode(
        context=context,
        parameter_overrides=[
            rclpy.parameter.Parameter("input_qos", value="reliable"),
            rclpy.parameter.Parameter("use_sim_time", value=True),
        ],
    )
    player_node = rclpy.create_node("vse_test_player_e2e", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(player_node)
    spin = executor_sleep(executor)
    try:
        player = BagPlayer(player_node, SAMPLE_BAG, topics=INPUTS, max_speed=True, duration_s=0.5)
        assert player.wait_for_subscribers(sleep=spin)
        result = player.play(sleep=spin)
        imu = result.published["/imu/data"]
        stats = node.pipeline.statistics
        expected = {
            name: result.published[topic]
            for name, topic in zip(
                [
                    "imu",
                    "twist",
                    "steering",
                    "wheel_front_left",
                    "wheel_front_right",
                    "wheel_rear_left",
                    "wheel_rear_right",
                ],
                INPUTS,
                strict=True,
            )
        }

        def received() -> dict[str, int]:
            return {n: s.received for n, s in stats.inputs.items() if s.received}

        # every published message must arrive (reliable, keep-all); wait for the last ones
        end = time.monotonic() + 20.0
        while received() != expected and time.monotonic() < end:
            spin(0.01)
        spin(0.05)
        assert received() == expected
        assert stats.total_rejected() == 0
        assert stats.steps >= imu - 10
        assert not stats.held, stats.held
        assert all(s.stale_steps == 0 for s in stats.inputs.values())
        assert node.outputs.statistics.published >= imu - 10
        now = node.get_clock().now().nanoseconds
        assert abs(now - result.last_log_time_ns) < 20_000_000  # sim time = bag time
    finally:
        executor.shutdown()
        player_node.destroy_node()
        node.destroy_node()


DLC_BAG = Path(__file__).resolve().parents[1] / "bags" / "dlc_80kmh.mcap"
BAD_BAGS = {
    "missing": "no such bag (file or directory)",
    "random_bytes": "cannot be read as a rosbag2 bag (File magic is invalid.)",
    "truncated": (
        "cannot be read as a rosbag2 bag (File end magic is invalid.); the file ends early or "
        "is damaged (a recording cut off?): the mcap CLI's `mcap recover IN.mcap -o OUT.mcap` "
        "rebuilds its complete chunks"
    ),
    "empty_directory": "not a rosbag2 directory (no metadata.yaml) and not an .mcap/.db3 file",
}
"""Bad bag -> the reason ``vse-play`` gives after the bag's name."""


def bad_bag(kind: str, folder: Path) -> Path:
    """A bag of ``BAD_BAGS`` in ``folder``."""
    if kind == "missing":
        return folder / "missing.mcap"
    if kind == "random_bytes":
        path = folder / "random.mcap"
        path.write_bytes(np.random.default_rng(1).bytes(4000))
        return path
    if kind == "truncated":
        path = folder / "truncated.mcap"
        data = DLC_BAG.read_bytes()
        path.write_bytes(data[: int(0.3 * len(data))])
        return path
    path = folder / "empty"
    path.mkdir()
    return path


@pytest.mark.parametrize("kind", sorted(BAD_BAGS))
def test_vse_play_bad_bag_is_one_line_and_status_2(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """As vse-replay: one line naming the bag and the reason, exit status 2, no traceback."""
    path = bad_bag(kind, tmp_path)
    assert main(["vse-play", str(path), "--duration", "1"]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"vse-play: error: {path}: {BAD_BAGS[kind]}\n"
    assert "Traceback" not in captured.out + captured.err


def test_vse_play_process_on_a_corrupt_bag_exits_2_without_traceback(tmp_path: Path) -> None:
    """The command in its own process (what a user runs) on random bytes."""
    path = bad_bag("random_bytes", tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "vehicle_state_estimator.ros.player", str(path)],
        env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID)),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [f"vse-play: error: {path}: {BAD_BAGS['random_bytes']}"]
    assert "Traceback" not in done.stdout + done.stderr


@pytest.mark.parametrize(
    ("option", "said"),
    [
        (["--duration", "-1"], "--duration -1: must be > 0"),
        (["--clock-hz", "-5"], "--clock-hz -5: must be >= 0"),
        (["--rate", "0"], "--rate 0: must be > 0"),
        (["--wait-subscribers", "nan"], "--wait-subscribers nan: must be >= 0"),
    ],
)
def test_vse_play_bad_option_values_are_refused(
    option: list[str], said: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Before: --duration -1 played nothing and exited 0, --clock-hz -5 quietly had no /clock."""
    assert main(["vse-play", str(DLC_BAG), *option]) == 2
    assert capsys.readouterr().err == f"vse-play: error: {said}\n"


def test_vse_play_waits_for_the_sensor_topics_only(tmp_path: Path) -> None:
    """No estimator subscribes to the simulator's /ground_truth/* topics: the wait and its
    line are about the sensor topics (before: every run waited the whole timeout and named
    20 topics, the truth first)."""
    done = subprocess.run(
        [sys.executable, "-m", "vehicle_state_estimator.ros.player", str(DLC_BAG),
         "--wait-subscribers", "0.5", "--duration", "0.1"],
        env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID)), capture_output=True, text=True,
        timeout=60,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (line,) = [x for x in done.stderr.splitlines() if "no subscriber on" in x]
    assert "/imu/data" in line and "/wheel_forces/front_left" in line
    assert "/ground_truth/" not in line
    # a warning: a node that subscribes later misses the start of the bag
    assert line.startswith("[WARN]") and "within 0.5 s" in line and "misses the start" in line


def test_vse_play_names_the_remapped_topics_it_waited_for() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "vehicle_state_estimator.ros.player", str(DLC_BAG),
         "--wait-subscribers", "0.3", "--duration", "0.1",
         "--ros-args", "-r", "/imu/data:=/car1/imu/data"],
        env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID)), capture_output=True, text=True,
        timeout=60,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (line,) = [x for x in done.stderr.splitlines() if "no subscriber on" in x]
    assert "/car1/imu/data" in line


class _CountingPublisher:
    """A publisher stand-in whose subscriber count turns 1 at ``from_s`` of a fake clock."""

    def __init__(self, clock: list[float], from_s: float | None) -> None:
        self._clock, self._from = clock, from_s

    def get_subscription_count(self) -> int:
        return int(self._from is not None and self._clock[0] >= self._from)


def _waited(first_reader_s: dict[str, float | None], settle_s: float | None) -> tuple[bool, float]:
    """(result, fake seconds waited) of ``wait_for_subscribers`` over fake publishers."""
    clock = [0.0]
    player = BagPlayer.__new__(BagPlayer)  # only the publishers are used
    player._publishers = {t: _CountingPublisher(clock, s) for t, s in first_reader_s.items()}

    def sleep(seconds: float) -> None:
        clock[0] += seconds

    done = player.wait_for_subscribers(
        list(first_reader_s), timeout_s=2.0, sleep=sleep, settle_s=settle_s, now=lambda: clock[0]
    )
    return done, clock[0]


def test_the_wait_stops_soon_after_the_last_reader_found() -> None:
    """The shipped configs never read /vehicle/velocity_sensor: every vse-play run waited
    the whole --wait-subscribers (2 s) for it and said no subscriber was there."""
    readers = {"/imu/data": 0.2, "/wheel_forces/front_left": 0.35, "/vehicle/velocity_sensor": None}
    done, waited = _waited(readers, settle_s=0.5)
    assert not done and waited == pytest.approx(0.85, abs=0.02)  # 0.5 s after the 0.35 s match
    assert _waited(readers, settle_s=None) == (False, pytest.approx(2.0, abs=0.02))
    # a topic that finds its reader within the settle time is waited for
    done, waited = _waited({"/imu/data": 0.2, "/vehicle/twist": 0.6}, settle_s=0.5)
    assert done and waited == pytest.approx(0.6, abs=0.02)
    # no reader at all: the whole timeout, as before
    assert _waited({"/imu/data": None}, settle_s=0.5) == (False, pytest.approx(2.0, abs=0.02))
