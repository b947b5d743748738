"""Replay figure: the a_y panel comes from the IMU of the bag itself, the NIS band is the
chi-square one, and the figure renders with the RMS figures of the report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.plot import nis_moving_band, plot_replay
from vehicle_state_estimator.replay.run import replay_bag

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "dlc_80kmh.mcap"


def test_nis_moving_band_covers_a_consistent_filter() -> None:
    rng = np.random.default_rng(3)
    dof = np.full(20_000, 6.0)
    nis = rng.chisquare(6, size=dof.size)  # what a consistent 6-row update produces
    mean, low, high = nis_moving_band(nis, dof, window=200)
    settled = slice(200, None)
    inside = np.mean((mean[settled] >= low[settled]) & (mean[settled] <= high[settled]))
    assert 0.9 < inside <= 1.0
    # band of the mean of 200 x 6 dof: chi2(1200) / 1200, about 1 -/+ 0.08
    assert low[-1] == pytest.approx(0.921, abs=0.005) and high[-1] == pytest.approx(
        1.081, abs=0.005
    )
    inflated = nis_moving_band(4.0 * nis, dof, window=200)[0]
    assert np.mean(inflated[settled] > high[settled]) > 0.99  # an inconsistent one leaves it


def test_lateral_acceleration_from_the_bag_imu_and_figure(tmp_path) -> None:
    from rosbags.highlevel import AnyReader

    config = build_configuration(load_yaml(ROOT / "config" / "bmw_320i.yaml"))
    result = replay_bag(BAG, config)
    with AnyReader([BAG]) as reader:
        connections = [c for c in reader.connections if c.topic == "/imu/data"]
        truth = [
            (t * 1e-9, reader.deserialize(raw, c.msgtype).linear_acceleration.y)
            for c, t, raw in reader.messages(connections=connections)
        ]
    t_ref, ay_ref = np.array(truth).T
    assert result.imu_lateral_acceleration.size == ay_ref.size > 1000
    assert np.array_equal(result.imu_lateral_acceleration, ay_ref)
    assert np.allclose(result.imu_time, t_ref, atol=1e-9)
    assert np.max(np.abs(ay_ref)) > 5.0  # m/s^2: the lane change, not an empty panel
    path = tmp_path / "figure.png"
    plot_replay(result, path, "dlc")
    assert path.stat().st_size > 50_000
