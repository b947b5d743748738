"""vse-tune's base trial: the base configuration is trial 0, its warnings, the closing lines."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import optuna
import pytest

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.tune import study as st
from vehicle_state_estimator.tune.cli import main
from vehicle_state_estimator.tune.space import build_space

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags/dlc_80kmh.mcap"
BASE = ROOT / "config/bmw_320i.yaml"


def _tune(tmp_path, objective, trials, *extra, quiet=True):
    output, report = tmp_path / "tuned.yaml", tmp_path / "tune.json"
    code = main(
        [str(BAG), "--params", str(BASE), "--objective", objective, "--trials", str(trials),
         "--output", str(output), "--report", str(report), *(["--quiet"] if quiet else []),
         *extra],
    )  # fmt: skip
    return code, output, json.loads(report.read_text())


def test_the_base_as_the_search_runs_it_is_trial_0_and_never_beaten_by_the_output(tmp_path):
    # truth on this bag: vse-tune measures the forces' delay (5.6 ms) and keeps it, so the
    # trials run the base with a delay its own score (report "base") does not have.
    code, output, result = _tune(tmp_path, "truth", 3)
    assert code == 0
    first = result["trials"][0]
    assert first["params"] == {d["name"]: d["base"] for d in result["space"]}
    assert set(first["params"].values()) == {1.0}  # every family factor 1: the base exactly
    assert first["number"] == 0 and first["base"] is True and first["state"] == "COMPLETE"
    assert result["base"]["trial"] == 0
    searched = result["base_with_force_delay"]
    assert searched["wheel_force_delay"] == result["wheel_force_delay"]["chosen_s"] > 0.0
    assert first["score"] == pytest.approx(searched["train"]["score"], rel=1e-12)
    assert first["score"] == pytest.approx(
        result["wheel_force_delay"]["score_candidate"], rel=1e-12
    )
    assert result["tuned"]["train"]["score"] <= searched["train"]["score"]
    assert result["trials_completed"] == 3 == len(result["trials"])  # the base counts
    assert "as the trials run it, scores train" in output.read_text()


def test_no_trial_beating_the_base_is_warned_and_the_output_is_the_base(tmp_path, capsys):
    code, output, result = _tune(tmp_path, "innovation", 1)
    assert code == 0
    (warning,) = result["warnings"]
    assert warning.startswith("no trial beat the base configuration on the training part")
    assert f"{output} is the base" in warning
    assert f"warning: {warning}" in capsys.readouterr().err
    assert result["tuned"]["train"]["score"] == result["base"]["train"]["score"]
    assert result["tuned"]["trial"] == result["base"]["trial"] == 0
    base, tuned = load_yaml(BASE), load_yaml(output)
    for name in ("process_noise", "measurement_noise"):
        assert np.array_equal(np.ravel(tuned[name]), np.ravel(base[name])), name
    assert "trial 0 (the base configuration)" in output.read_text()


def test_a_base_outside_the_space_is_not_a_trial_and_is_warned(tmp_path):
    code, _, result = _tune(tmp_path, "innovation", 2, "--space", "q.stiffness=1e-3:1e-2")
    assert code == 0
    outside = [w for w in result["warnings"] if "outside the search space" in w]
    assert len(outside) == 1 and "q.stiffness 1 not in [0.001, 0.01]" in outside[0]
    assert all(1e-3 <= t["params"]["q.stiffness"] <= 1e-2 for t in result["trials"])
    assert not any(t.get("base") for t in result["trials"])
    assert result["base"]["trial"] is None


def test_closing_summary_and_one_progress_line_per_state(tmp_path, capsys):
    plot = tmp_path / "tune.png"
    code, output, result = _tune(tmp_path, "truth", 3, "--plot", str(plot), quiet=False)
    assert code == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    tuned = result["tuned"]
    assert lines[0].startswith(f"vse-tune: 3 completed trials in study {result['study']}")
    assert f"best: trial {tuned['trial']}" in lines[0]
    train = f"{result['base_with_force_delay']['train']['score']:.6g}"
    assert lines[1].startswith("vse-tune: train score (truth, deg): base ")
    delay = f"wheel_force_delay {result['base_with_force_delay']['wheel_force_delay']:g} s"
    assert f"{delay} {train} -> tuned {tuned['train']['score']:.6g}" in lines[1]
    assert lines[2] == f"vse-tune: wrote {output}, {tmp_path / 'tune.json'}, {plot}"
    # Not a terminal here: a plain line per state, the first and the last once each.
    assert "\r" not in captured.err
    drawn = captured.err.splitlines()
    assert drawn.count("vse-tune: 0/3 trials") == 1
    assert len([x for x in drawn if x.startswith("vse-tune: 3/3 trials, best ")]) == 1
    # Rerunning resumes: nothing to run, the base not enqueued again.
    code, _, again = _tune(tmp_path, "truth", 3)
    assert code == 0 and again["trials"] == result["trials"]
    assert "(0 run now)" in capsys.readouterr().out


def _toy_space():
    return build_space(build_configuration(load_yaml(BASE)))


def _toy_evaluate(point):
    return float(sum(np.log(v) ** 2 for v in point.values())), {}


def test_a_racing_workers_copy_of_the_base_is_not_run_twice(tmp_path):
    space = _toy_space()
    storage = f"journal:{tmp_path / 'race.log'}"
    study = st.open_study(storage, "race")
    # Two workers that both saw the study empty: each enqueues the base.
    for _ in range(2):
        study.enqueue_trial(space.base_point(), user_attrs={st.BASE_ATTR: True})
    settings = st.WorkerSettings(storage, "race", "tpe", 0, 4, base=space.base_point())
    assert st.enqueue_base(study, settings.base) is False  # not empty: not a third copy
    assert st.run_worker(settings, space, _toy_evaluate) == 4
    trials = study.get_trials(deepcopy=False)
    bases = [t for t in trials if t.user_attrs.get(st.BASE_ATTR)]
    assert [(t.number, t.state) for t in bases] == [
        (0, optuna.trial.TrialState.COMPLETE),
        (1, optuna.trial.TrialState.PRUNED),
    ]
    assert bases[1].user_attrs.get("surplus") is True
    assert len(st.scored_trials(study)) == 4
    assert st.base_trial(study).number == 0 and st.best_trial(study).number == 0
    assert [r["number"] for r in st.trial_records(study)] == [0, 2, 3, 4]


def test_a_trial_another_worker_finished_first_is_left_to_it(tmp_path):
    """SQLite can let two workers pop one enqueued trial; the second tell must not crash."""
    space = _toy_space()
    storage = f"sqlite:///{tmp_path / 'popped.db'}"
    settings = st.WorkerSettings(storage, "popped", "tpe", 0, 3, base=space.base_point())
    calls = []

    def raced(point):
        calls.append(point)
        if len(calls) == 1:  # the other worker finishes this very trial meanwhile
            study = st.open_study(storage, "popped")
            (running,) = study.get_trials(states=(optuna.trial.TrialState.RUNNING,))
            study._storage.set_trial_state_values(
                running._trial_id, optuna.trial.TrialState.COMPLETE, [0.5]
            )
        return _toy_evaluate(point)

    assert st.run_worker(settings, space, raced) == 2  # the first is the other's
    study = st.open_study(storage, "popped")
    assert len(st.scored_trials(study)) == 3
    assert [t.values for t in study.get_trials()][0] == [0.5]  # its record stands
    assert len(calls) == 3


def test_a_failed_base_trial_is_enqueued_again(tmp_path):
    space = _toy_space()
    storage = f"journal:{tmp_path / 'fail.log'}"
    settings = st.WorkerSettings(storage, "fail", "tpe", 0, 3, base=space.base_point())

    def aborted(point):
        raise KeyboardInterrupt  # a second Ctrl-C during the base trial

    with pytest.raises(KeyboardInterrupt):
        st.run_worker(settings, space, aborted)
    study = st.open_study(storage, "fail")
    assert [t.state for t in study.get_trials()] == [optuna.trial.TrialState.FAIL]
    assert st.run_worker(settings, space, _toy_evaluate) == 3
    base = st.base_trial(study)
    assert base is not None and base.number == 1 and base.params == space.base_point()
    assert st.enqueue_base(study, settings.base) is False
