"""Bag writing: layout, round trips (rosbags + mcap), reproducibility, CLI errors."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("vehiclemodels", reason="the simulator is the optional [sim] extra")
from mcap.reader import make_reader  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from vehicle_state_estimator.simulation import cli  # noqa: E402
from vehicle_state_estimator.simulation.bag import topic_types, write_bag  # noqa: E402
from vehicle_state_estimator.simulation.runner import SimulationConfig, simulate  # noqa: E402
from vehicle_state_estimator.simulation.sensors import NoiseModel, measure  # noqa: E402
from vehicle_state_estimator.simulation.truth import secant_stiffness  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
CFG = SimulationConfig(
    maneuver="sine", speed_kmh=80.0, amplitude_deg=2.5, frequency_hz=1.0, cycles=1.0,
    duration=2.0, rate_hz=200.0, truth_rate_hz=50.0, settle_time=1.5, seed=7,
)  # fmt: skip
N = 400
N_TRUTH = 100


@pytest.fixture(scope="module")
def run():
    result = simulate(CFG)
    return result, measure(result, CFG.seed)


@pytest.fixture(scope="module")
def mcap_bag(run, tmp_path_factory):
    path = tmp_path_factory.mktemp("bag") / "run.mcap"
    assert write_bag(*run, path) == path
    return path


def _read_rosbags(path: Path) -> dict[str, list[tuple[int, object]]]:
    out: dict[str, list[tuple[int, object]]] = {}
    with Reader(path) as reader:
        for conn, stamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (stamp, TYPESTORE.deserialize_cdr(raw, conn.msgtype))
            )
    return out


def _check_contents(msgs, result, sensors):
    assert set(msgs) == set(topic_types())
    t0 = CFG.epoch_ns
    for topic in topic_types():
        expected = N_TRUTH if topic.startswith("/ground_truth/") else N
        assert len(msgs[topic]) == expected, topic
        for stamp, msg in msgs[topic][:3]:
            if hasattr(msg, "header"):
                h = msg.header.stamp
                assert h.sec * 1_000_000_000 + h.nanosec == stamp
        assert msgs[topic][0][0] == t0
    # values survive exactly, in REP-103 wheel frames and order
    imu = [m for _, m in msgs["/imu/data"]]
    np.testing.assert_array_equal(
        [m.angular_velocity.z for m in imu], sensors.angular_velocity[:, 2]
    )
    assert imu[0].orientation_covariance[0] == -1.0
    assert imu[0].header.frame_id == "base_link"
    for i, wheel in enumerate(("front_left", "front_right", "rear_left", "rear_right")):
        w = [m for _, m in msgs[f"/wheel_forces/{wheel}"]]
        assert w[0].header.frame_id == f"{wheel}_wheel"
        np.testing.assert_array_equal([m.wrench.force.y for m in w], sensors.fy[:, i])
        np.testing.assert_array_equal([m.wrench.force.z for m in w], sensors.fz[:, i])
    js = msgs["/steering/joint_states"][5][1]
    assert list(js.name) == [
        "front_left_steer", "front_right_steer", "rear_left_steer", "rear_right_steer",
    ]  # fmt: skip
    np.testing.assert_array_equal(js.position, sensors.steer[5])
    vel = [m for _, m in msgs["/vehicle/velocity_sensor"]]
    np.testing.assert_array_equal([m.twist.linear.y for m in vel], sensors.velocity[:, 1])
    odo = [m for _, m in msgs["/vehicle/twist"]]
    np.testing.assert_array_equal([m.twist.linear.x for m in odo], sensors.odometer_vx)
    # truth at the truth rate, log time = sample time
    ratio = N // N_TRUTH
    beta = msgs["/ground_truth/sideslip_angle"]
    np.testing.assert_array_equal([m.data for _, m in beta], result.sideslip[::ratio])
    assert [s for s, _ in beta] == [t0 + k * 5_000_000 for k in range(0, N, ratio)]
    gt = [m for _, m in msgs["/ground_truth/twist"]]
    np.testing.assert_array_equal([m.twist.angular.z for m in gt], result.yaw_rate[::ratio])
    ay = [m.data for _, m in msgs["/ground_truth/lateral_acceleration"]]
    np.testing.assert_array_equal(ay, result.ay[::ratio])
    cs = [m.data for _, m in msgs["/ground_truth/cornering_stiffness/front"]]
    np.testing.assert_array_equal(cs, secant_stiffness(result)[::ratio, 4])  # NaN == NaN here
    inst = [m.data for _, m in msgs["/ground_truth/instantaneous_cornering_stiffness/rear_left"]]
    np.testing.assert_array_equal(inst, result.slope[::ratio, 2])


def test_mcap_single_file_rosbags_round_trip(run, mcap_bag):
    assert mcap_bag.is_file()
    _check_contents(_read_rosbags(mcap_bag), *run)
    with AnyReader([mcap_bag], default_typestore=TYPESTORE) as reader:
        assert {c.topic for c in reader.connections} == set(topic_types())


def test_mcap_library_round_trip(run, mcap_bag):
    result, sensors = run
    with open(mcap_bag, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 8 * N + 15 * N_TRUTH
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["vse_simulation"]["seed"] == "7"
        fy, log_times = [], []
        for schema, channel, msg in reader.iter_messages(topics=["/wheel_forces/front_left"]):
            assert channel.message_encoding == "cdr"
            assert msg.log_time == msg.publish_time
            log_times.append(msg.log_time)
            fy.append(TYPESTORE.deserialize_cdr(msg.data, schema.name).wrench.force.y)
    np.testing.assert_array_equal(fy, sensors.fy[:, 0])
    assert log_times == [CFG.epoch_ns + k * 5_000_000 for k in range(N)]


def test_sqlite3_directory_round_trip(run, tmp_path):
    path = write_bag(*run, tmp_path / "run.mcap", storage="sqlite3")
    assert path == tmp_path / "run"
    assert (path / "metadata.yaml").is_file() and (path / "run.db3").is_file()
    assert not list(tmp_path.glob(".*partial*"))
    _check_contents(_read_rosbags(path), *run)


def test_same_seed_same_bytes_other_seed_other_noise(run, mcap_bag, tmp_path):
    result, sensors = run
    again = tmp_path / "again.mcap"
    write_bag(result, measure(result, CFG.seed), again)
    assert again.read_bytes() == mcap_bag.read_bytes()
    # a fresh simulation is deterministic too
    again2 = tmp_path / "again2.mcap"
    result2 = simulate(CFG)
    write_bag(result2, measure(result2, CFG.seed), again2)
    assert again2.read_bytes() == mcap_bag.read_bytes()
    other = measure(result, CFG.seed + 1)
    assert not np.any(other.fy == sensors.fy)
    assert not np.any(other.angular_velocity == sensors.angular_velocity)


def test_noise_levels(run):
    result, sensors = run
    n = NoiseModel()
    assert n.gyro == pytest.approx(math.sqrt(1e-3))
    assert n.force == pytest.approx(79.66, abs=0.01)
    resid = (sensors.fy - result.fy).ravel()
    assert np.std(resid) == pytest.approx(n.force, rel=0.06)
    resid_r = sensors.angular_velocity[:, 2] - result.yaw_rate
    assert np.std(resid_r) == pytest.approx(n.gyro, rel=0.1)
    resid_v = sensors.velocity[:, 1] - result.vy
    assert np.std(resid_v) == pytest.approx(0.02, rel=0.1)
    # the accelerometer sees gravity on z (REP-145) and roll-tilted gravity on y
    assert np.mean(sensors.linear_acceleration[:, 2]) == pytest.approx(9.81, abs=0.3)


def test_cli_writes_bag(tmp_path, capsys):
    out = tmp_path / "cli.mcap"
    argv = [
        "--maneuver", "circle", "--speed-kmh", "60", "--radius", "80", "--duration", "1",
        "--rate-hz", "200", "--truth-rate-hz", "100", "--seed", "3", "--settle-time", "1.5",
        "--output", str(out),
    ]  # fmt: skip
    assert cli.main(argv) == 0
    assert out.is_file()
    assert "peak ay" in capsys.readouterr().out


def test_cli_blow_up_exits_nonzero_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "boom.mcap"
    argv = [
        "--maneuver", "sine", "--speed-kmh", "120", "--mu", "0.3", "--amplitude-deg", "5",
        "--frequency-hz", "0.7", "--duration", "4", "--rate-hz", "200", "--truth-rate-hz", "100",
        "--settle-time", "1.5", "--output", str(out),
    ]  # fmt: skip
    assert cli.main(argv) == cli.EXIT_DIVERGED
    err = capsys.readouterr().err
    assert "simulation diverged" in err and "spinning" in err
    assert list(tmp_path.iterdir()) == []


def test_forces_at_a_lower_rate_are_every_kth_sample_of_the_same_run(run, mcap_bag, tmp_path):
    """force_rate_hz 50 at 200 Hz: each fourth wheel-force sample, the rest unchanged."""
    result, sensors = run
    thinned = simulate(replace(CFG, force_rate_hz=50.0))
    path = write_bag(thinned, measure(thinned, CFG.seed), tmp_path / "forces50.mcap")
    full, slow = _read_rosbags(mcap_bag), _read_rosbags(path)
    for topic in topic_types():
        if topic.startswith("/wheel_forces/"):
            assert [t for t, _ in slow[topic]] == [t for t, _ in full[topic]][::4], topic
            got = [m.wrench.force.y for _, m in slow[topic]]
            assert got == [m.wrench.force.y for _, m in full[topic]][::4], topic
        else:
            assert len(slow[topic]) == len(full[topic]), topic
    with pytest.raises(ValueError, match="force_rate_hz must divide rate_hz"):
        replace(CFG, force_rate_hz=30.0).validate()
    argv = ["--rate-hz", "1000", "--force-rate-hz", "300", "--output", str(tmp_path / "x.mcap")]
    assert cli.main(argv) == 2


def test_cli_rejects_bad_truth_rate(tmp_path):
    argv = ["--rate-hz", "1000", "--truth-rate-hz", "300", "--output", str(tmp_path / "x.mcap")]
    assert cli.main(argv) == 2


def test_cli_refuses_an_mcap_output_without_its_suffix(tmp_path, capsys):
    """vse-simulate wrote an MCAP to out.txt, which vse-replay then refused
    ("Unrecognized storage format '.txt'"; a newcomer audit): said before simulating."""
    argv = ["--maneuver", "dlc", "--duration", "1", "--output", str(tmp_path / "out.txt")]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "--output" in err and "*.mcap" in err and "--storage sqlite3" in err
    assert list(tmp_path.iterdir()) == []
