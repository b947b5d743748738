"""vse-tune end to end: recovering good noise settings, shared studies, resume, errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from bag_edits import rewrite
from rosbags.rosbag2 import Reader

from vehicle_state_estimator.bag_writer import BagWriter
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.tune import study as st
from vehicle_state_estimator.tune.cli import main

ROOT = Path(__file__).resolve().parents[1]
# The study's plain four-wheel filter as shipped before the adaptive configurations (the
# golden test's frozen copy): its accuracy depends on Q and R alone. The shipped
# config/bmw_320i.yaml adapts R online and gates outliers, so a base 100x wrong in R is
# barely worse there and could not show what the tuner recovers.
SHIPPED = ROOT / "test" / "golden" / "bmw_320i.yaml"
TRAIN = [ROOT / "bags/dlc_75kmh.mcap", ROOT / "bags/sine_80kmh.mcap"]
TEST = ROOT / "bags/dlc_80kmh.mcap"
STIFFNESS = slice(7, 11)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One decode cache for the module (each bag is decoded once)."""
    directory = tmp_path_factory.mktemp("cache")
    saved = os.environ.get("VSE_CACHE_DIR")
    os.environ["VSE_CACHE_DIR"] = str(directory)
    yield directory
    if saved is None:
        os.environ.pop("VSE_CACHE_DIR")
    else:
        os.environ["VSE_CACHE_DIR"] = saved


@pytest.fixture(scope="module")
def wrong_base(tmp_path_factory) -> Path:
    """The shipped four-wheel config with R x100 and the stiffness Q /100."""
    from vehicle_state_estimator.config_file import render

    values = load_yaml(SHIPPED)
    q = np.array(values["process_noise"], dtype=float)
    q[STIFFNESS] /= 100.0
    values["process_noise"] = q.tolist()
    values["measurement_noise"] = (np.array(values["measurement_noise"]) * 100.0).tolist()
    path = tmp_path_factory.mktemp("base") / "wrong.yaml"
    path.write_text(render(values, ["R x100, stiffness Q /100"]))
    return path


@pytest.fixture(scope="module")
def stripped(tmp_path_factory) -> list[Path]:
    """The training bags without any ground-truth topic."""
    directory = tmp_path_factory.mktemp("stripped")
    out = []
    for bag in TRAIN:
        target = directory / bag.name
        with Reader(bag) as reader, BagWriter(target) as writer:
            for connection, log_time, raw in reader.messages():
                if not connection.topic.startswith("/ground_truth/"):
                    writer.write_serialized(connection.topic, connection.msgtype, log_time, raw)
        out.append(target)
    return out


@pytest.fixture(scope="module")
def shipped_rms() -> float:
    """Sideslip RMS of the shipped config on the test bag (per-message replay)."""
    return replay_bag(TEST, build_configuration(load_yaml(SHIPPED))).report()["sideslip_rms_deg"]


def _tune(tmp_path, bags, base, objective, trials, *extra, name="tuned"):
    output, report = tmp_path / f"{name}.yaml", tmp_path / f"{name}.json"
    code = main(
        [*map(str, bags), "--params", str(base), "--objective", objective,
         "--trials", str(trials), "--output", str(output), "--report", str(report),
         "--quiet", *extra],
    )  # fmt: skip
    return code, output, report


def _replayed_rms(params: Path, bag: Path = TEST) -> float:
    config = build_configuration(load_yaml(params))
    return replay_bag(bag, config).report()["sideslip_rms_deg"]


def test_truth_tuning_recovers_the_shipped_accuracy(tmp_path, cache, wrong_base, shipped_rms):
    code, output, report = _tune(
        tmp_path, TRAIN, wrong_base, "truth", 40, "--test", str(TEST), "--plot",
        str(tmp_path / "tune.png"),
    )  # fmt: skip
    assert code == 0
    result = json.loads(report.read_text())
    base_rms = _replayed_rms(wrong_base)
    tuned_rms = _replayed_rms(output)  # the YAML as vse-replay / the node load it
    assert tuned_rms <= 1.2 * shipped_rms < base_rms / 3
    test_part = result["tuned"]["test"]["parts"][TEST.name]
    assert test_part["sideslip_rms_deg"] == pytest.approx(tuned_rms, rel=1e-9)
    assert result["base"]["test"]["parts"][TEST.name]["sideslip_rms_deg"] == pytest.approx(
        base_rms, rel=1e-9
    )
    assert len(result["trials"]) == 40 == result["trials_completed"]
    assert all(set(t["params"]) == {d["name"] for d in result["space"]} for t in result["trials"])
    assert min(t["score"] for t in result["trials"]) == result["tuned"]["train"]["score"]
    assert (tmp_path / "tune.png").read_bytes()[:4] == b"\x89PNG"
    assert result["warnings"] == []
    # The commented format of config/*.yaml, with the tuned values.
    text = output.read_text()
    assert text.startswith("# vehicle_state_estimator parameters tuned by vse-tune")
    assert "# Process noise Q per nominal sample time" in text


def test_innovation_tuning_without_truth(tmp_path, cache, wrong_base, stripped, shipped_rms):
    code, output, report = _tune(
        tmp_path, stripped, wrong_base, "innovation", 120, "--test", str(TEST)
    )
    assert code == 0
    result = json.loads(report.read_text())
    base_rms = _replayed_rms(wrong_base)
    tuned_rms = _replayed_rms(output)
    assert tuned_rms <= 1.5 * shipped_rms
    assert base_rms >= 2.0 * tuned_rms
    assert result["sideslip_rms_deg_at_innovation_optimum"] == {
        TEST.name: pytest.approx(tuned_rms, rel=1e-9)
    }
    assert "sideslip_rms_deg" not in result["tuned"]["train"]["parts"][TRAIN[0].name]
    base_nll = result["base"]["test"]["score"]
    assert result["tuned"]["test"]["score"] < base_nll


def test_truth_objective_needs_truth(tmp_path, cache, wrong_base, stripped, capsys):
    code, output, _ = _tune(tmp_path, stripped[:1], wrong_base, "truth", 2)
    assert code == 2 and not output.exists()
    err = capsys.readouterr().err
    assert "dlc_75kmh.mcap" in err and "/ground_truth/sideslip_angle" in err
    assert "Traceback" not in err


def test_bag_without_the_needed_topics_is_a_clear_error(tmp_path, cache, capsys):
    bag = tmp_path / "no_wheels.mcap"
    with Reader(TEST) as reader, BagWriter(bag) as writer:
        for connection, log_time, raw in reader.messages():
            if not connection.topic.startswith("/wheel_forces/"):
                writer.write_serialized(connection.topic, connection.msgtype, log_time, raw)
    code, _, _ = _tune(tmp_path, [bag], SHIPPED, "innovation", 2)
    assert code == 2
    err = capsys.readouterr().err
    assert "no_wheels.mcap" in err and "/wheel_forces/" in err and "Traceback" not in err
    # refused: nothing written (it left an empty <output>.optuna.log journal behind)
    assert not list(tmp_path.glob("*.optuna.log"))


def test_a_log_with_a_speed_in_km_h_is_warned_about(tmp_path, cache, capsys):
    def km_h(topic: str, t: float, message: object) -> tuple[int, object]:
        if topic == "/vehicle/twist":
            message.twist.linear.x *= 3.6  # type: ignore[attr-defined]
        return 0, message

    bag = tmp_path / "speed_in_km_h.mcap"
    rewrite(TEST, bag, 1e9, km_h)
    code, output, report = _tune(tmp_path, [bag], SHIPPED, "innovation", 2)
    assert code == 0 and output.exists()
    (warning,) = [w for w in json.loads(report.read_text())["warnings"] if "km/h" in w]
    assert warning.startswith(f"{bag}: in ") and "the speed in km/h reads 3.6x" in warning
    assert "tuning on it fits the noise to that error" in warning
    assert f"vse-tune: warning: {warning}" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("space", "message"),
    [
        ("q.stiffness=10:1", "low bound 10.0 must be below high bound 1.0"),
        ("r.force=0:10", "low bound 0.0 must be finite and > 0"),
        ("r.force=-1:10", "must be finite and > 0"),
        ("vehicle.yaw_inertia=1e-3:10", "below its minimum"),
        ("vehicle.mass=1000:2000", "decoded"),  # the pipeline's wheel-load check reads it
        ("q.stiffness=1:inf", "must be finite"),
        ("nonsense=1:2", "not a parameter nor a family"),
        ("sync_window=0.001:0.01", "decoded"),
        ("max_sideslip=0.1:1", "decoded"),  # the pipeline's fault policy: fixed per bag
        ("input_hold_time=0.1:1", "decoded"),
        ("r.velocity=1:2", "searched only with measure_velocity: true"),
        ("q.stiffness", "expected name=low:high"),
        ("q.stiffness=a:b", "bounds must be numbers"),
    ],
)
def test_bad_search_space_is_a_clear_error(tmp_path, cache, capsys, space, message):
    code, _, _ = _tune(tmp_path, [TEST], SHIPPED, "truth", 2, "--space", space)
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and space.split("=")[0] in err and "Traceback" not in err
    assert not list(tmp_path.glob("*.optuna.log"))


def test_resume_continues_the_trial_count(tmp_path, cache):
    args = ("--split", "0.3", "--seed", "3")
    assert _tune(tmp_path, [TEST], SHIPPED, "truth", 4, *args)[0] == 0
    code, output, report = _tune(tmp_path, [TEST], SHIPPED, "truth", 7, *args)
    assert code == 0
    result = json.loads(report.read_text())
    assert [t["number"] for t in result["trials"]] == list(range(7))
    assert result["train_parts"] == ["dlc_80kmh.mcap[0:0.3]"]
    assert result["test_parts"] == ["dlc_80kmh.mcap[0.3:1]"]
    params = [tuple(t["params"].values()) for t in result["trials"]]
    assert len(set(params)) == 7  # the resumed sampler does not redraw the first points
    # The same command again: nothing more to do, same outputs.
    assert _tune(tmp_path, [TEST], SHIPPED, "truth", 7, *args)[0] == 0
    assert len(json.loads(report.read_text())["trials"]) == 7


def _command(tmp_path, name, trials, *extra):
    return [
        sys.executable, "-m", "vehicle_state_estimator.tune.cli", str(TEST), "--params",
        str(SHIPPED), "--objective", "innovation", "--trials", str(trials), "--split", "0.3",
        "--output", str(tmp_path / f"{name}.yaml"), "--report", str(tmp_path / f"{name}.json"),
        "--quiet", *extra,
    ]  # fmt: skip


def _completed(storage: str, name: str) -> list:
    return st.scored_trials(st.open_study(storage, name))


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_two_workers_on_one_storage_finish_one_study(tmp_path, cache, kind):
    storage = (
        f"sqlite:///{tmp_path / 'study.db'}"
        if kind == "sqlite"
        else f"journal:{tmp_path / 'j.log'}"
    )
    shared = ("--storage", storage, "--study", "fleet")
    workers = [
        subprocess.Popen(_command(tmp_path, f"w{i}", 16, *shared, "--seed", str(i)),
                         stderr=subprocess.PIPE, text=True)
        for i in range(2)
    ]  # fmt: skip
    errors = [w.communicate(timeout=600)[1] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], errors
    study = st.open_study(storage, "fleet")
    trials = study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    assert len(complete) == 16
    assert sorted(t.number for t in complete) == sorted({t.number for t in complete})
    surplus = [t for t in trials if t.user_attrs.get("surplus")]
    assert len(trials) == 16 + len(surplus) and all(t.state.name == "PRUNED" for t in surplus)
    assert len({tuple(t.params.values()) for t in complete}) == 16
    for i in range(2):  # both reports see the whole study
        report = json.loads((tmp_path / f"w{i}.json").read_text())
        assert report["trials_completed"] == 16 and len(report["trials"]) == 16


def test_jobs_run_worker_processes_on_the_default_journal(tmp_path, cache):
    code = subprocess.run(_command(tmp_path, "jobs", 10, "--jobs", "2"), timeout=600).returncode
    assert code == 0
    report = json.loads((tmp_path / "jobs.json").read_text())
    assert report["storage"].startswith("journal:") and (tmp_path / "jobs.optuna.log").exists()
    assert report["trials_completed"] == 10
    assert sorted(t["number"] for t in report["trials"]) == list(range(10))


def test_ctrl_c_keeps_the_finished_trials_and_rerun_resumes(tmp_path, cache):
    storage = f"journal:{tmp_path / 'ctrl_c.log'}"
    command = _command(tmp_path, "c", 100_000, "--storage", storage, "--study", "c")
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if (tmp_path / "ctrl_c.log").exists() and len(_completed(storage, "c")) >= 3:
            break
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    err = process.communicate(timeout=120)[1]
    assert process.returncode == 130, err
    assert "Traceback" not in err and "rerun the same command" in err
    done = len(_completed(storage, "c"))
    report = json.loads((tmp_path / "c.json").read_text())
    assert report["trials_completed"] == done >= 3
    assert (tmp_path / "c.yaml").exists()
    command = _command(tmp_path, "c", done + 2, "--storage", storage, "--study", "c")
    assert subprocess.run(command, timeout=600).returncode == 0
    numbers = [t.number for t in _completed(storage, "c")]
    assert len(numbers) == done + 2 and max(numbers) >= done + 1


def test_warns_and_still_writes_when_tuned_is_worse_on_test(tmp_path, cache, capsys):
    # A space that excludes the base: the best trial cannot match the shipped config.
    code, output, report = _tune(
        tmp_path, [TEST], SHIPPED, "truth", 3, "--split", "0.5", "--space", "q.stiffness=1e-3:1e-2"
    )
    assert code == 0 and output.exists()
    result = json.loads(report.read_text())
    assert result["tuned"]["test"]["score"] > result["base"]["test"]["score"]
    assert result["tuned"]["train"]["score"] > result["base"]["train"]["score"]
    # The base is not a trial (outside the space), so the tuned file is worse on train too.
    outside, train, test = result["warnings"]
    assert "base configuration is outside the search space" in outside
    assert "worse than the base on the training part" in train
    assert "worse than the base on the test part" in test
    err = capsys.readouterr().err
    assert f"warning: {train}" in err and f"warning: {test}" in err


def test_cma_es_sampler_runs_the_study(tmp_path, cache):
    code, output, report = _tune(
        tmp_path, [TEST], SHIPPED, "innovation", 4, "--sampler", "cmaes", "--split", "0.3"
    )
    assert code == 0 and output.exists()
    result = json.loads(report.read_text())
    assert result["sampler"] == "cmaes" and result["trials_completed"] == 4
    assert len({tuple(t["params"].values()) for t in result["trials"]}) == 4


def test_innovation_optimum_worse_on_a_test_bag_with_truth_is_warned():
    from vehicle_state_estimator.tune.report import _worse_sideslip

    base = {"a": {"sideslip_rms_deg": 0.2}, "b": {"sideslip_rms_deg": 0.1}, "c": {}}
    tuned = {"a": {"sideslip_rms_deg": 0.1}, "b": {"sideslip_rms_deg": 0.3}, "c": {}}
    (warning,) = _worse_sideslip(base, tuned)
    assert "b 0.100 -> 0.300 deg" in warning and "a " not in warning
    assert warning.startswith("on test bags") and "same kind of driving" in warning
    assert _worse_sideslip(base, base) == []


def test_innovation_optimum_worse_on_a_training_bag_with_truth_is_warned(tmp_path, cache):
    """The newcomer's sample bags (all with truth) tuned on the innovation: the estimate
    got worse with no word. Forced here by a space that excludes the base."""
    code, _, report = _tune(
        tmp_path, [TEST], SHIPPED, "innovation", 2, "--space", "q.stiffness=300:1000"
    )
    assert code == 0
    result = json.loads(report.read_text())
    base = result["base"]["train"]["parts"][TEST.name]["sideslip_rms_deg"]
    tuned = result["tuned"]["train"]["parts"][TEST.name]["sideslip_rms_deg"]
    assert tuned > base
    (warning,) = [w for w in result["warnings"] if w.startswith("on train bags")]
    assert f"{TEST.name} {base:.3f} -> {tuned:.3f} deg" in warning
    assert "--objective truth" in warning


def test_a_tuning_that_chose_a_large_r_is_warned_of_its_low_nis(tmp_path, cache, capsys):
    """A truth tuning may choose R far larger than the innovations need: the node's
    diagnostics then warn of the NIS all the time. Forced by a space of large R."""
    code, output, report = _tune(
        tmp_path, [TEST], SHIPPED, "truth", 2, "--space", "r.force=300:1000"
    )
    assert code == 0 and output.exists()
    result = json.loads(report.read_text())
    base = result["base"]["train"]["parts"][TEST.name]["nis_mean_per_dof"]
    tuned = result["tuned"]["train"]["parts"][TEST.name]["nis_mean_per_dof"]
    # the base's figure is the per-message replay's (REPORT.json nis_mean_per_dof)
    replayed = replay_bag(TEST, build_configuration(load_yaml(SHIPPED))).report()
    assert base == pytest.approx(replayed["nis_mean_per_dof"], rel=1e-6)
    assert 0.2 <= base <= 5.0 and tuned < 0.2
    (warning,) = [w for w in result["warnings"] if "NIS is low" in w]
    assert f"{TEST.name} {tuned:.2f}" in warning and "--space" in warning
    assert f"warning: {warning}" in capsys.readouterr().err


# ---- found by a newcomer audit of vse-tune (the cases a team without truth meets)


def test_truth_objective_with_a_test_bag_without_truth_writes_its_outputs(
    tmp_path, cache, stripped, capsys
):
    """The held-out log has no truth: its innovation figures are reported, the test
    score is over the parts that have truth (before: a KeyError once every trial had
    run, and nothing written)."""
    code, output, report = _tune(
        tmp_path, [TEST], SHIPPED, "truth", 2, "--force-delay", "keep",
        "--test", str(stripped[0]), str(TRAIN[1]),
    )  # fmt: skip
    assert code == 0 and output.exists(), capsys.readouterr().err
    result = json.loads(report.read_text())
    test_parts = result["tuned"]["test"]["parts"]
    assert "sideslip_rms_deg" not in test_parts["dlc_75kmh.mcap"]
    assert test_parts["dlc_75kmh.mcap"]["innovation_nll_per_update"] > 0
    assert result["tuned"]["test"]["score"] == pytest.approx(
        test_parts["sine_80kmh.mcap"]["sideslip_rms_deg"]
        + 0.1 * test_parts["sine_80kmh.mcap"]["stiffness_relative_rms_mean"]
    )
    (warning,) = [w for w in result["warnings"] if "without ground truth" in w]
    assert "dlc_75kmh.mcap" in warning and "mean over the other test parts" in warning
    # only test parts without truth: no test score, still the outputs
    code, output, report = _tune(
        tmp_path, [TEST], SHIPPED, "truth", 2, "--force-delay", "keep",
        "--test", str(stripped[0]), name="only",
    )  # fmt: skip
    assert code == 0 and output.exists()
    assert json.loads(report.read_text())["tuned"]["test"]["score"] is None


def _study_of(storage: str) -> object:
    import optuna

    (summary,) = optuna.get_all_study_summaries(st.make_storage(storage))
    return st.open_study(storage, summary.study_name)


def test_a_trial_left_running_by_a_killed_run_does_not_stall_the_rerun(tmp_path, cache):
    """A kill -9 leaves its trial RUNNING in the command's own journal: the rerun records
    it failed and goes on (before: it waited, silently, up to an hour for it)."""
    command = _command(tmp_path, "k", 2)
    assert subprocess.run(command, timeout=600).returncode == 0
    storage = st.default_storage(tmp_path / "k.yaml")
    left = _study_of(storage).ask()  # what the killed process leaves
    done = subprocess.run(
        _command(tmp_path, "k", 4), timeout=300, capture_output=True, text=True
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"trial(s) {left.number} left running by a run that was killed" in done.stderr
    states = {
        t["number"]: t["state"] for t in json.loads((tmp_path / "k.json").read_text())["trials"]
    }
    assert states[left.number] == "FAIL"
    assert list(states.values()).count("COMPLETE") == 4


def _stopped(tmp_path, name: str, signals: list[int], gap_s: float) -> tuple[int, str]:
    storage = f"journal:{tmp_path / f'{name}.log'}"
    command = _command(tmp_path, name, 100_000, "--storage", storage, "--study", name)
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if (tmp_path / f"{name}.log").exists() and len(_completed(storage, name)) >= 2:
            break
        time.sleep(0.2)
    report = tmp_path / f"{name}.json"
    for signum in signals:
        if report.exists() or process.poll() is not None:
            break  # written: the presses after the outputs end the process (a Ctrl-C's job)
        process.send_signal(signum)
        time.sleep(gap_s)
    err = process.communicate(timeout=120)[1]
    return process.returncode, err


def test_sigterm_stops_like_ctrl_c(tmp_path, cache):
    """A CI cancel or ``timeout`` (SIGTERM): the outputs written, status 143 (before: killed
    at once, no report, its trial left running)."""
    code, err = _stopped(tmp_path, "term", [signal.SIGTERM], 0.0)
    assert code == 143, err
    assert "SIGTERM: stopping after the running trial" in err and "Traceback" not in err
    assert (tmp_path / "term.yaml").exists() and (tmp_path / "term.json").exists()


def test_ctrl_c_pressed_again_and_again_still_writes_the_outputs(tmp_path, cache):
    """Ctrl-C every 0.2 s until the report is there: the running trial is aborted and the
    outputs are written (before: a press while they were written, 2-4 s of re-scoring,
    lost them: "interrupted while writing the outputs", nothing written)."""
    code, err = _stopped(tmp_path, "again", [signal.SIGINT] * 30, 0.2)
    assert code == 130, err
    assert "Traceback" not in err and "writing the outputs" in err
    report = json.loads((tmp_path / "again.json").read_text())
    assert report["trials_completed"] >= 2 and (tmp_path / "again.yaml").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--report", "{out}"], "--report {out}: the same file as --output"),
        (["--output", str(SHIPPED)], "the same file as --params"),
        (["--plot", "{tmp}/score.xyz"], "not a format matplotlib writes"),
        (["--storage", "foo://bar"], "--storage foo://bar: cannot be opened"),
        (["--storage", "postgresql://u:pw@127.0.0.1:1/db"], "psycopg2-binary"),
        (["--storage", "sqlite:///"], "an in-memory SQLite database keeps no study"),
        (["--stiffness-weight", "-5"], "--stiffness-weight -5.0: must be a number >= 0"),
        (["--stiffness-weight", "nan"], "must be a number >= 0"),
        (["--space", "q.force=1:10", "--space", "q.force=2:20"], "q.force: given twice"),
    ],
)
def test_bad_outputs_and_options_stop_before_decoding(
    tmp_path, monkeypatch, capsys, extra, message
):
    """Exit 2 with the reason before any bag is decoded (the decode cache stays empty;
    before: after the decoding, minutes on a fleet's logs, or after every trial for the
    plot), nothing is written over."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("VSE_CACHE_DIR", str(cache))
    out = tmp_path / "tuned.yaml"
    extra = [e.format(out=out, tmp=tmp_path) for e in extra]
    if "--output" not in extra:
        extra = ["--output", str(out), *extra]
    if "--report" not in extra:
        extra += ["--report", str(tmp_path / "tuned.json")]
    before = SHIPPED.read_bytes()
    code = main([str(TEST), "--params", str(SHIPPED), "--objective", "truth", "--trials", "2",
                 "--quiet", *extra])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert message.format(out=out) in err and "Traceback" not in err, err
    assert SHIPPED.read_bytes() == before and not out.exists()
    assert not cache.exists() or not any(cache.iterdir())


def test_a_test_bag_that_is_a_training_bag_and_a_tiny_split_are_warned(tmp_path, cache):
    code, _, report = _tune(tmp_path, [TEST], SHIPPED, "innovation", 2, "--test", str(TEST))
    assert code == 0
    (same,) = [w for w in json.loads(report.read_text())["warnings"] if "--test" in w]
    assert "the same log as the training bag" in same
    code, _, report = _tune(tmp_path, [TEST], SHIPPED, "innovation", 2, "--split", "0.9999",
                            name="tiny")  # fmt: skip
    assert code == 0
    (short,) = [w for w in json.loads(report.read_text())["warnings"] if "short" in w]
    assert short.startswith("dlc_80kmh.mcap[0.9999:1]: 0.00 s of steps")


def test_the_mass_the_wheels_carry_is_said_as_vse_replay_says_it(tmp_path, cache):
    """config/four_wheel.yaml's 1530 kg on the sample bags, whose wheels carry the BMW's
    1093 kg: TUNED.yaml keeps vehicle.mass, so the user is told (vse-replay's note)."""
    code, _, report = _tune(
        tmp_path, [TEST], ROOT / "config/four_wheel.yaml", "innovation", 2, "--split", "0.5",
        "--force-delay", "keep",
    )  # fmt: skip
    assert code == 0
    warnings = json.loads(report.read_text())["warnings"]
    notes = [w for w in warnings if "off vehicle.mass" in w]
    assert [n.split(":")[0] for n in notes] == ["dlc_80kmh.mcap[0", "dlc_80kmh.mcap[0.5"]
    # the generic file's CoG is not the BMW's either, and the loads say so (once per bag)
    (cog,) = [w for w in warnings if "front wheels carry" in w]
    assert cog.startswith(f"{TEST}: ") and "vehicle.cog_to_front_axle" in cog
    assert all("-28." in n and "off vehicle.mass 1530" in n for n in notes), notes
    # with those moment arms the yaw balance does not close: no yaw inertia is claimed
    assert not [w for w in warnings if "yaw inertia" in w]


def test_progress_into_a_log_file_is_a_line_per_trial(tmp_path, cache):
    """A CI log (stderr a pipe): plain lines, no carriage-return redraws of a bar."""
    command = [c for c in _command(tmp_path, "log", 3) if c != "--quiet"]
    done = subprocess.run(command, timeout=600, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "\r" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if "/3 trials" in line]
    assert lines[0] == "vse-tune: 0/3 trials" and lines[-1].startswith("vse-tune: 3/3 trials, best")


def test_more_jobs_than_cores_is_warned(tmp_path, cache, monkeypatch):
    from vehicle_state_estimator.tune.cli import _parser, build_setup

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    argv = [str(TEST), "--params", str(SHIPPED), "--objective", "innovation", "--trials", "2",
            "--jobs", "3", "--output", str(tmp_path / "j.yaml"), "--report",
            str(tmp_path / "j.json"), "--force-delay", "keep"]  # fmt: skip
    notes = build_setup(_parser().parse_args(argv)).log_notes
    assert any(n.startswith("--jobs 3 on 2 cores: the workers share them") for n in notes)
    argv[argv.index("--jobs") + 1] = "2"
    assert not any("cores" in n for n in build_setup(_parser().parse_args(argv)).log_notes)


def test_progress_into_a_log_prints_no_line_twice(capsys):
    """Ctrl-C after trial 59 printed '59/200 trials' twice: once drawn, once at close."""
    from types import SimpleNamespace

    from vehicle_state_estimator.tune.cli import _Progress

    progress = _Progress(200)
    best = SimpleNamespace(value=0.1, number=3)
    for n in (0, 1, 59):
        progress.show(n, best if n else None)
    progress.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "vse-tune: 0/200 trials",
        "vse-tune: 1/200 trials, best 0.1 (#3)",
        "vse-tune: 59/200 trials, best 0.1 (#3)",
    ]
    progress = _Progress(2)
    progress.show(2, best)  # the budget's last trial is drawn only at close
    progress.close()
    assert capsys.readouterr().err.splitlines() == ["vse-tune: 2/2 trials, best 0.1 (#3)"]


def test_a_cog_off_the_wheel_loads_is_warned_about(tmp_path, cache, capsys):
    values = load_yaml(SHIPPED)
    lf, lr = float(values["vehicle.cog_to_front_axle"]), float(values["vehicle.cog_to_rear_axle"])
    shift = 0.05 * (lf + lr)
    code, output, report = _tune(
        tmp_path, [TEST], SHIPPED, "innovation", 2,
        "--set", f"vehicle.cog_to_front_axle={lf + shift}",
        "--set", f"vehicle.cog_to_rear_axle={lr - shift}",
    )  # fmt: skip
    assert code == 0 and output.exists()
    (warning,) = [w for w in json.loads(report.read_text())["warnings"] if "front wheels" in w]
    assert "ahead of where vehicle.cog_to_front_axle says" in warning
    assert "tuning on it fits the noise to that error" in warning
    assert f"vse-tune: warning: {warning}" in capsys.readouterr().err
    # the right vehicle block: no such warning
    code, _, report = _tune(tmp_path, [TEST], SHIPPED, "innovation", 2, name="right")
    assert code == 0
    warnings = json.loads(report.read_text())["warnings"]
    assert not [w for w in warnings if "front wheels" in w or "yaw inertia" in w]
