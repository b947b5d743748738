"""Outputs identical to the stored golden run (scripts/make_golden.py) on every sample bag.

Every bag, both models, with and without the velocity sensor, through the replay path
of ``vse-replay`` with the frozen parameter files of test/golden/; every numeric field
of the estimates must agree to 1e-12 absolute, NaN where the golden run had NaN.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "make_golden.py"
_spec = importlib.util.spec_from_file_location("make_golden", _SCRIPT)
assert _spec is not None and _spec.loader is not None
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)

TOLERANCE = 1e-12


def _assert_same(name: str, got: np.ndarray, want: np.ndarray) -> None:
    assert got.shape == want.shape, f"{name}: shape {got.shape} != {want.shape}"
    if got.dtype.kind in "US":
        assert got.tolist() == want.tolist(), name
        return
    got_nan, want_nan = np.isnan(got), np.isnan(want)
    bad = np.flatnonzero((got_nan != want_nan).ravel())
    assert bad.size == 0, f"{name}: NaN at different positions, first flat index {bad[:5]}"
    finite = ~want_nan
    if np.any(finite):
        diff = np.abs(got[finite] - want[finite])
        assert float(diff.max()) <= TOLERANCE, f"{name}: max |diff| {diff.max():.3g}"


@pytest.mark.parametrize(
    ("bag", "model", "measure_velocity"),
    golden.variants(),
    ids=[golden.key(*v) for v in golden.variants()],
)
def test_outputs_equal_golden(bag: str, model: str, measure_velocity: bool) -> None:
    """Today's estimates of one run against the stored ones, field by field."""
    archive = golden.GOLDEN / f"{bag}.npz"
    prefix = golden.key(bag, model, measure_velocity) + "/"
    with np.load(archive) as data:
        want = {k[len(prefix) :]: data[k] for k in data.files if k.startswith(prefix)}
    assert want, f"no golden data for {prefix} in {archive.name}"
    got = golden.run(bag, model, measure_velocity)
    assert set(got) == set(want)
    assert int(got["steps"]) == int(want["steps"]) > 100
    for name in sorted(want):
        _assert_same(name, np.asarray(got[name]), np.asarray(want[name]))


def test_golden_detects_a_change() -> None:
    """The comparison fails on a perturbation far below any physical tolerance."""
    with np.load(golden.GOLDEN / "dlc_80kmh.npz") as data:
        state = data["dlc_80kmh-four_wheel-base/state"]
    _assert_same("state", state.copy(), state)
    nudged = state.copy()
    nudged[len(nudged) // 2, 8] += 1e-9
    with pytest.raises(AssertionError, match="max"):
        _assert_same("state", nudged, state)
