"""The stiffness excitation level in the filter diagnostics (issue 9, item 2).

The node's filter status (``DiagnosticsWindow.statuses``, the KeyValues of the
published DiagnosticArray) carries ``excitation`` (the latest step's
``FilterHealth.excitation``) and ``excitation_mean`` (over the run) next to the
observability flag. Checked on sample bags fed through EstimationPipeline as the
node feeds it: a lane change is excited (above the freeze threshold 0.5 of the
generic configuration), a steady circle is not (its stiffness is frozen), and the
run mean equals REPORT.json's ``excitation_mean`` of a replay of the same bag.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fault_cases import ROOT, bag_items, configuration, diagnostic_ticks

from vehicle_state_estimator.replay.run import replay_bag


def _filter_values(model: str, bag: str) -> list[dict[str, str]]:
    """The filter status KeyValues at every second of message time."""
    items = bag_items(configuration(model), ROOT / "bags" / f"{bag}.mcap")
    return [
        next(v for _, n, _, _, v in statuses if n.endswith(": filter"))
        for statuses in diagnostic_ticks(model, items)
    ]


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_lane_change_is_excited_steady_circle_is_not(model):
    dlc = _filter_values(model, "dlc_80kmh")
    levels = [float(t["excitation"]) for t in dlc]
    # target (issue 9: report the level): the lane change excites the stiffness
    assert max(levels) > 0.5
    assert all(0.0 <= v <= 1.0 for v in levels)
    circle = _filter_values(model, "circle_r100_90kmh")
    # target: on the held circle (yaw-rate ramp over by 3 s, window 1 s) the level is
    # below the freeze threshold 0.5 and the stiffness counts as unobservable
    assert float(circle[-1]["excitation"]) < 0.5
    assert circle[-1]["stiffness_observable"] == "false"
    # guard: the diagnostics' run mean is the mean of the replay's per-step levels (those
    # of REPORT.json's excitation_mean) over the steps run by the last tick
    replay = replay_bag(ROOT / "bags" / "circle_r100_90kmh.mcap", configuration(model))
    steps = int(circle[-1]["steps"])
    per_step = replay.estimates["excitation"][:steps]
    mean = float(circle[-1]["excitation_mean"])
    assert math.isfinite(mean) and 0.0 < mean < 1.0
    assert mean == pytest.approx(float(np.nanmean(per_step)), abs=1.5e-3)
