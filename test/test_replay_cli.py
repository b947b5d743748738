"""vse-replay end to end: outputs, report fields, and the errors a user meets."""

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest
from bag_edits import rewrite
from mcap.reader import make_reader

from vehicle_state_estimator.bag_writer import TYPESTORE, BagWriter
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.cli import main, results_table, setup_note
from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags/dlc_80kmh.mcap"
PARAMS = ROOT / "config/bmw_320i.yaml"


def test_replay_writes_report_plot_and_output_bag(tmp_path, capsys):
    out, report, plot = tmp_path / "out.mcap", tmp_path / "report.json", tmp_path / "plot.png"
    code = main(
        [
            str(BAG),
            "--params",
            str(PARAMS),
            "--output",
            str(out),
            "--report",
            str(report),
            "--plot",
            str(plot),
        ]
    )
    assert code == 0
    entry = json.loads(report.read_text())["bags"][0]
    for key in (
        "sideslip_rms_deg",
        "sideslip_max_abs_deg",
        "sideslip_truth_rms_deg",
        "steps",
        "wall_s",
        "realtime_factor",
        "setup_s",
        "processing_realtime_factor",
    ):
        assert key in entry
    assert 0 < entry["setup_s"] < entry["wall_s"]
    assert entry["processing_realtime_factor"] > entry["realtime_factor"] > 0
    assert set(entry["cornering_stiffness"]) == {
        "front_left",
        "front_right",
        "rear_left",
        "rear_right",
    }
    assert entry["sideslip_max_abs_deg"] >= entry["sideslip_rms_deg"] > 0
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:4] == b"\x89PNG"
    with open(out, "rb") as stream:
        reader = make_reader(stream)
        topics = {channel.topic for channel in reader.get_summary().channels.values()}
        counts = reader.get_summary().statistics.channel_message_counts
    assert "/vehicle_state_estimator/sideslip_angle" in topics
    assert "/vehicle_state_estimator/twist" in topics
    assert "/vehicle_state_estimator/cornering_stiffness/rear_right" in topics
    assert set(counts.values()) == {entry["steps"]}
    # config/bmw_320i.yaml
    assert "| dlc_80kmh.mcap | four_wheel_friction |" in capsys.readouterr().out


def test_replay_model_override_and_several_bags(tmp_path):
    bags = [str(BAG), str(ROOT / "bags/sine_80kmh.mcap")]
    report = tmp_path / "r.json"
    code = main(
        [
            *bags,
            "--params",
            str(PARAMS),
            "--model",
            "bicycle",
            "--report",
            str(report),
            "--quiet",
            "--jobs",
            "2",
        ]
    )
    assert code == 0
    entries = json.loads(report.read_text())["bags"]
    assert [Path(e["bag"]).name for e in entries] == ["dlc_80kmh.mcap", "sine_80kmh.mcap"]
    assert all(set(e["cornering_stiffness"]) == {"front", "rear"} for e in entries)


def test_missing_bag_is_a_clear_error(tmp_path, capsys):
    assert main([str(tmp_path / "nope.mcap"), "--params", str(PARAMS), "--quiet"]) == 2
    assert "nope.mcap: no such bag" in capsys.readouterr().err


def test_corrupt_bag_is_a_clear_error(tmp_path, capsys):
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(BAG.read_bytes()[:5000])
    assert main([str(broken), "--params", str(PARAMS), "--quiet"]) == 2
    assert "broken.mcap" in capsys.readouterr().err


def test_a_broken_metadata_yaml_is_one_line(tmp_path, capsys):
    """Before: the YAML parser's five-line caret dump (exit 2 all the same)."""
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: [\n")
    assert main([str(bag), "--params", str(PARAMS), "--quiet"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"vse-replay: error: {bag}: cannot be read as a rosbag2 bag (")
    assert "(line 3, column 1))" in line


def test_empty_bag_is_a_clear_error(tmp_path, capsys):
    empty = tmp_path / "empty.mcap"
    with BagWriter(empty):
        pass
    assert main([str(empty), "--params", str(PARAMS), "--quiet"]) == 2
    assert "empty.mcap" in capsys.readouterr().err


def test_bag_without_a_needed_topic_names_it(tmp_path, capsys):
    only_truth = tmp_path / "truth_only.mcap"
    with BagWriter(only_truth) as writer:
        writer.write(
            SIDESLIP_TOPIC,
            1_700_000_000_000_000_000,
            TYPESTORE.types["std_msgs/msg/Float64"](data=0.0),
        )
    assert main([str(only_truth), "--params", str(PARAMS), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "truth_only.mcap" in err and "/imu/data" in err
    # none of the inputs: the error says what the bag holds (before: only what it lacks)
    assert f"its topics: {SIDESLIP_TOPIC} (std_msgs/msg/Float64)" in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_bad_parameter_override_is_refused(capsys):
    assert main([str(BAG), "--params", str(PARAMS), "--set", "vehicle.mass=-5", "--quiet"]) == 2
    assert "vehicle.mass" in capsys.readouterr().err


@pytest.mark.parametrize("storage", ["sqlite3"])
def test_sqlite3_bag_replays_like_mcap(tmp_path, storage):
    """The same messages in a rosbag2 sqlite3 directory give the same estimates."""
    from rosbags.rosbag2 import Reader

    target = tmp_path / "dlc_db3"
    with Reader(BAG) as reader, BagWriter(target, storage) as writer:
        for connection, log_time, raw in reader.messages():
            writer.write(
                connection.topic, log_time, TYPESTORE.deserialize_cdr(raw, connection.msgtype)
            )
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main([str(BAG), "--params", str(PARAMS), "--report", str(a), "--quiet"]) == 0
    assert main([str(target), "--params", str(PARAMS), "--report", str(b), "--quiet"]) == 0
    ra, rb = (json.loads(p.read_text())["bags"][0] for p in (a, b))
    assert ra["sideslip_rms_deg"] == rb["sideslip_rms_deg"]
    shutil.rmtree(target)


@pytest.mark.parametrize(
    "extra",
    [
        ["--set", "process_noise=[1,2"],
        ["--set", "no_equals_sign"],
        ["--set", "process_noise=[" + ", ".join(["1e300"] * 11) + "]"],
        ["--set", "measurement_noise=[1e-300, 1e-300, 1e-300, 1e-300, 1e-300, 1e-300]"],
        ["--params", str(ROOT / "README.md")],
        ["--params", str(ROOT / "bags" / "dlc_80kmh.mcap")],
        ["--params", str(ROOT / "no_such.yaml")],
    ],
)
def test_bad_parameters_give_one_line_and_status_2(extra, capsys):
    args = [str(BAG), "--quiet", *extra]
    if "--params" not in extra:
        args += ["--params", str(PARAMS)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("vse-replay: error: ") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_existing_output_file_with_several_bags_is_refused(tmp_path, capsys):
    existing = tmp_path / "out.mcap"
    existing.write_bytes(b"x")
    bags = [str(BAG), str(ROOT / "bags/sine_80kmh.mcap")]
    assert main([*bags, "--params", str(PARAMS), "--output", str(existing), "--quiet"]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err


def test_an_empty_bag_among_good_ones_reports_the_good_ones(tmp_path, capsys):
    empty = tmp_path / "empty.mcap"
    with BagWriter(empty):
        pass
    report = tmp_path / "r.json"
    bags = [str(BAG), str(empty), str(ROOT / "bags/sine_80kmh.mcap")]
    args = [*bags, "--params", str(PARAMS), "--set", "vehicle.mass=1093", "--report", str(report)]
    assert main([*args, "--quiet", "--jobs", "2"]) == 2
    assert "empty.mcap" in capsys.readouterr().err
    document = json.loads(report.read_text())
    assert [Path(e["bag"]).name for e in document["bags"]] == ["dlc_80kmh.mcap", "sine_80kmh.mcap"]
    assert [Path(e["bag"]).name for e in document["failed"]] == ["empty.mcap"]
    run = document["run"]
    assert run["params"] == str(PARAMS) and run["set"] == ["vehicle.mass=1093"]
    assert run["model"] == "four_wheel_friction" and run["backend"] == "numba"
    assert run["package_version"] not in ("", None)
    assert all(not e["diverged"] and e["invalid_steps"] == 0 for e in document["bags"])


def test_a_diverged_run_exits_1_naming_the_bag(tmp_path, capsys):
    """Fy noise variance 1 N^2 (the sensors' is 6346): the NIS is thousands of times too high."""
    report = tmp_path / "r.json"
    args = [str(BAG), "--params", str(PARAMS), "--report", str(report), "--quiet"]
    wrong_r = ["--set", "measurement_noise=[1e-3, 1e-3, 1, 1, 1, 1]"]
    # with R fixed and every row taken: the adaptive R of the BMW config would raise R to the
    # innovations, and its innovation gate would refuse the rows that show the error
    fixed = ["--set", "adaptive_noise_time_constant=0", "--set", "innovation_gate=0"]
    assert main([*args, *wrong_r, *fixed]) == 1
    err = capsys.readouterr().err
    assert "dlc_80kmh.mcap: diverged: " in err and "NIS inconsistent" in err
    entry = json.loads(report.read_text())["bags"][0]
    assert entry["diverged"] and entry["nis_mean_per_dof"] > 100


def test_a_noise_larger_than_the_data_need_is_a_note_not_a_divergence(tmp_path, capsys):
    """R x30 (what a tuning may choose): the NIS far below its band, the estimate still
    good (0.115 deg, 0.088 with the shipped R): a note and exit 0, not 'diverged'."""
    values = load_yaml(PARAMS)
    r = [30.0 * x for x in values["measurement_noise"]]
    report = tmp_path / "r.json"
    args = [str(BAG), "--params", str(PARAMS), "--report", str(report), "--quiet"]
    assert main([*args, "--set", f"measurement_noise={r}"]) == 0
    err = capsys.readouterr().err
    assert "diverged" not in err and "dlc_80kmh.mcap: NIS low: mean per dof 0.03" in err
    entry = json.loads(report.read_text())["bags"][0]
    assert not entry["diverged"] and entry["nis_mean_per_dof"] < 0.2
    assert entry["sideslip_rms_deg"] < 0.15


def _without_truth(topic: str, t: float, message: Any) -> tuple[int, Any] | None:
    """``bag_edits.Change`` that drops the /ground_truth/* topics and keeps the rest."""
    return None if topic.startswith("/ground_truth/") else (0, message)


@pytest.fixture(scope="module")
def short_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The first 3 s of the sample lane change, with (``truth``) and without (``notruth``)."""
    folder = tmp_path_factory.mktemp("short")
    bags = {"truth": folder / "truth.mcap", "notruth": folder / "notruth.mcap"}
    rewrite(BAG, bags["truth"], 3.0, lambda topic, t, message: (0, message))
    rewrite(BAG, bags["notruth"], 3.0, _without_truth)
    return bags


def _row(table: str, bag: str) -> list[str]:
    """The cells of the table row of ``bag``."""
    (line,) = [line for line in table.splitlines() if line.startswith(f"| {bag} |")]
    return [cell.strip() for cell in line.strip("|").split("|")]


def test_a_bag_without_truth_reads_no_truth_not_nan(
    short_bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    report = tmp_path / "r.json"
    args = [str(short_bags["notruth"]), "--params", str(PARAMS), "--report", str(report)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "nan" not in out.lower()
    cells = _row(out, "notruth.mcap")
    entry = json.loads(report.read_text())["bags"][0]
    estimate = f"{entry['sideslip_estimate_rms_deg']:.3f}"
    assert cells[2:7] == [f"no truth (estimate RMS {estimate})", "-", "-", "-", "-"]
    assert float(cells[7]) > 0  # the realtime factor is still there
    assert "sideslip_rms_deg" not in entry and "cornering_stiffness" not in entry


def test_a_figure_that_cannot_be_computed_reads_a_dash() -> None:
    """Straight driving: truth RMS 0, so the ratio is NaN; a zero-length run: no realtime."""
    report = {
        "bag": "straight.mcap",
        "model": "bicycle",
        "sideslip_rms_deg": 0.01,
        "sideslip_max_abs_deg": 0.02,
        "sideslip_truth_rms_deg": 0.0,
        "sideslip_rms_ratio": math.nan,
        "cornering_stiffness": {"front": {"relative_rms": math.nan}},
        "realtime_factor": math.nan,
    }
    table = results_table([report])
    assert "nan" not in table.lower()
    assert _row(table, "straight.mcap")[2:] == ["0.010", "0.020", "0.000", "-", "front: -", "-"]


def test_the_first_run_of_an_install_is_not_read_as_a_slow_filter() -> None:
    """A replay that spent 62 s of its 62.7 s compiling: the table shows the 7 s bag's
    processing speed (7 / 0.7 = 10x), not 0.1x, and a note says where the minute went."""
    first = {
        "bag": "dlc_80kmh.mcap",
        "model": "four_wheel_friction",
        "backend": "numba",
        "sideslip_rms_deg": 0.088,
        "duration_s": 7.0,
        "wall_s": 62.7,
        "setup_s": 62.0,
        "realtime_factor": 7.0 / 62.7,
        "processing_realtime_factor": 7.0 / 0.7,
    }
    assert _row(results_table([first]), "dlc_80kmh.mcap")[-1] == "10.0"
    note = setup_note(first)
    assert note.startswith("dlc_80kmh.mcap: 62 s of this run built the numba UKF kernels")
    assert "realtime_factor counts it" in note
    assert "the first replay of a bag already decoded" in note  # a second replay's build
    later = {**first, "wall_s": 0.75, "setup_s": 0.05, "realtime_factor": 7.0 / 0.75}
    assert setup_note(later) == ""


def test_a_directory_without_metadata_names_the_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    assert main([str(empty), "--params", str(PARAMS), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"vse-replay: error: {empty}: not a rosbag2 directory (no metadata.yaml) and not an "
        ".mcap/.db3 file\n"
    )
    holding = tmp_path / "holding"
    holding.mkdir()
    shutil.copy(BAG, holding / "dlc_80kmh.mcap")
    assert main([str(holding), "--params", str(PARAMS), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "(no metadata.yaml)" in err and "it holds dlc_80kmh.mcap: pass that file" in err
    assert len(err.splitlines()) == 1


def test_without_params_a_note_names_the_shipped_files(
    short_bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    bag = str(short_bags["truth"])
    main([bag, "--quiet"])  # 0 or 1: the defaults may diverge on this car
    notes = [line for line in capsys.readouterr().err.splitlines() if "built-in defaults" in line]
    assert len(notes) == 1
    assert notes[0].startswith("vse-replay: note: no --params: running on the built-in defaults")
    assert "--params config/four_wheel.yaml" in notes[0]
    assert "--params config/bmw_320i.yaml" in notes[0]
    assert main([bag, "--params", str(PARAMS), "--quiet"]) == 0
    assert "built-in defaults" not in capsys.readouterr().err


def test_output_names_of_several_bags_never_collide() -> None:
    """Before: ``name.split('.')[0]``, so drive.2024.05.01 and drive.2024.05.02 both
    wrote drive.mcap, and sim/sine2 and sim2/sine2 one sine2.mcap (the second bag's)."""
    from vehicle_state_estimator.replay.cli import output_names

    bags = [Path("logs/drive.2024.05.01.mcap"), Path("logs/drive.2024.05.02.mcap"),
            Path("sim/sine2.mcap"), Path("sim2/sine2.mcap"), Path("sim/sine2.mcap"),
            Path("rosbag2_2024_05_01"), Path("old/run.db3")]  # fmt: skip
    assert output_names(bags) == [
        "drive.2024.05.01", "drive.2024.05.02", "sim_sine2", "sim2_sine2", "sim_sine2_2",
        "rosbag2_2024_05_01", "run",
    ]  # fmt: skip


def test_bags_of_one_name_from_two_directories_each_get_their_outputs(tmp_path, capsys):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        shutil.copy(ROOT / "bags/sine_80kmh.mcap", tmp_path / folder / "run.1.mcap")
    out = tmp_path / "out"
    code = main([str(tmp_path / "a/run.1.mcap"), str(tmp_path / "b/run.1.mcap"), "--params",
                 str(PARAMS), "--output", str(out), "--jobs", "1"])  # fmt: skip
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["a_run.1.mcap", "b_run.1.mcap"]
    table = capsys.readouterr().out
    assert (
        f"| {tmp_path / 'a/run.1.mcap'} |" in table and f"| {tmp_path / 'b/run.1.mcap'} |" in table
    )


@pytest.mark.parametrize(
    ("several", "option", "name", "said"),
    [
        (False, "--output", "out.db3", "an MCAP bag is written: name it with .mcap"),
        (False, "--output", "noext", "an MCAP bag is written: name it with .mcap"),
        (False, "--plot", "plot.xyz", "not a format matplotlib writes"),
        (True, "--plot", "multi.png", "with several bags it names a directory"),
        (True, "--output", "all.mcap", "with several bags it names a directory"),
    ],
)
def test_output_names_that_would_be_unreadable_are_refused(
    tmp_path, capsys, several, option, name, said
):
    """Before: MCAP bytes in a .db3 (vse-play then called it a damaged SQLite file), a bag
    without a suffix that nothing reads back, a directory named multi.png."""
    bags = [str(BAG), str(ROOT / "bags/sine_80kmh.mcap")] if several else [str(BAG)]
    target = tmp_path / name
    assert main([*bags, "--params", str(PARAMS), option, str(target), "--quiet"]) == 2
    assert said in capsys.readouterr().err and not target.exists()


@pytest.mark.parametrize(
    ("arguments", "said"),
    [
        (["--params", "config/nope.yaml"], "--params config/nope.yaml: no such file"),
        (["--params", "{typo}"], "unknown parameter 'vehicle.mas'; did you mean vehicle.mass"),
        (["--params", str(PARAMS), "--set", "model=bicycle"], "chosen with --model bicycle"),
    ],
)
def test_the_message_names_the_option_and_the_way_out(tmp_path, capsys, arguments, said):
    """Before: "[Errno 2] No such file or directory", "unknown parameter(s): vehicle.mas"
    (no suggestion, as --set gives), "initial_state has 12 values; needs 4"."""
    typo = tmp_path / "typo.yaml"
    typo.write_text("/**:\n  ros__parameters:\n    vehicle:\n      mas: 1500.0\n")
    arguments = [a.format(typo=typo) for a in arguments]
    assert main([str(BAG), *arguments, "--quiet"]) == 2
    assert said in capsys.readouterr().err


def test_the_plot_of_a_bag_without_truth_says_so(tmp_path, monkeypatch):
    """The error panel of a log without ground truth was an empty set of axes."""
    import matplotlib.figure

    from vehicle_state_estimator.replay import plot as plot_module
    from vehicle_state_estimator.replay.run import replay_bag
    from vehicle_state_estimator.replay.truth import TruthCollector

    result = replay_bag(BAG, build_configuration(load_yaml(PARAMS)))
    result.truth = TruthCollector()  # as a log without /ground_truth/* replays
    titles: list[str] = []
    texts: list[str] = []

    def keep(fig: matplotlib.figure.Figure, *args: Any, **kwargs: Any) -> None:
        for ax in fig.axes:
            titles.append(ax.get_title())
            texts.extend(t.get_text() for t in ax.texts)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    plot_module.plot_replay(result, tmp_path / "p.png")
    assert "sideslip (no truth in the bag)" in titles
    assert "sideslip error (no truth in the bag)" in titles
    assert "no ground truth to score against" in texts


def test_a_file_keyed_by_one_node_replays_as_that_node(tmp_path, capsys):
    from vehicle_state_estimator.replay.cli import _parser, configuration_from_args

    text = PARAMS.read_text(encoding="utf-8")
    assert text.count("\n/**:") + text.startswith("/**:") == 1
    keyed = tmp_path / "car1.yaml"
    keyed.write_text(text.replace("/**:", "/car1/vehicle_state_estimator:"), encoding="utf-8")
    plain = configuration_from_args(_parser().parse_args(["b.mcap", "--params", str(PARAMS)]))
    assert capsys.readouterr().err == ""
    read = configuration_from_args(_parser().parse_args(["b.mcap", "--params", str(keyed)]))
    assert read.values == plain.values
    assert "read the section of node /car1/vehicle_state_estimator" in capsys.readouterr().err


def test_a_file_of_several_nodes_needs_node(tmp_path, capsys):
    from vehicle_state_estimator.replay.cli import _parser, configuration_from_args

    two = tmp_path / "fleet.yaml"
    two.write_text(
        "/car1/vehicle_state_estimator:\n  ros__parameters:\n    vehicle.mass: 1200.0\n"
        "/car2/vehicle_state_estimator:\n  ros__parameters:\n    vehicle.mass: 1300.0\n",
        encoding="utf-8",
    )
    with pytest.raises(ValueError, match=r"its sections: /car1/vehicle_state_estimator, /car2/"):
        configuration_from_args(_parser().parse_args(["b.mcap", "--params", str(two)]))
    args = ["b.mcap", "--params", str(two), "--node", "/car2/vehicle_state_estimator"]
    assert configuration_from_args(_parser().parse_args(args)).values["vehicle.mass"] == 1300.0
    assert main(["b.mcap", "--params", str(two), "--node", "/car3/vehicle_state_estimator"]) == 2
    assert "applies to node /car3/vehicle_state_estimator" in capsys.readouterr().err
