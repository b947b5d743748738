"""The sample-bag suite in bags/: present, under budget, documented, regenerable bit for bit."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("vehiclemodels", reason="the simulator is the optional [sim] extra")
from mcap.reader import make_reader  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402

from vehicle_state_estimator.simulation.bag import topic_types  # noqa: E402
from vehicle_state_estimator.simulation.sample_suite import SIZE_BUDGET, SUITE, make_suite  # noqa: E402

BAGS = Path(__file__).resolve().parent.parent / "bags"
EXPECTED = {
    "sine_80kmh", "dlc_75kmh", "dlc_80kmh", "circle_r100_90kmh", "circle_r100_95kmh",
}  # fmt: skip


def test_suite_names():
    names = {b.name for b in SUITE}
    assert EXPECTED <= names
    mu05 = [b for b in SUITE if b.config.mu == 0.5]
    assert len(mu05) == 1 and mu05[0].name.startswith("dlc_mu05_")
    assert all(b.config.vehicle == "bmw_320i" and b.config.rate_hz == 1000.0 for b in SUITE)


def test_bags_exist_and_fit_the_budget():
    total = sum(f.stat().st_size for f in BAGS.rglob("*") if f.is_file())
    assert total < SIZE_BUDGET
    readme = (BAGS / "README.md").read_text()
    for bag in SUITE:
        path = BAGS / f"{bag.name}.mcap"
        assert path.is_file(), path
        assert f"`{bag.name}.mcap`" in readme
        with Reader(path) as reader:
            assert {c.topic for c in reader.connections} == set(topic_types())
            assert reader.duration == pytest.approx(bag.config.duration * 1e9, abs=2e6)
        with open(path, "rb") as f:
            meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
        assert meta["vse_simulation"]["seed"] == str(bag.config.seed)


def test_a_sample_bag_regenerates_bit_for_bit(tmp_path):
    name = "dlc_80kmh"
    make_suite(tmp_path, [name])
    assert (tmp_path / f"{name}.mcap").read_bytes() == (BAGS / f"{name}.mcap").read_bytes()
