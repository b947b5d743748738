"""The node's start refuses bad ROS arguments with one line, before rcl sees them.

What a newcomer types wrong: a parameter file path that does not exist, a YAML
file with a syntax error, ``-p name`` without ``:=``, a namespace without its '/',
and a parameter name with a typo (rcl would keep ``vehicle.mas:=1500`` without a
word and leave the mass at its default). Each is one FATAL line naming the file or
the parameter (with the names close to it) and exit status 1, never a traceback.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from vehicle_state_estimator.ros.command_line import ros_argument_problems, ros_arguments

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def typo_file(tmp_path: Path) -> Path:
    path = tmp_path / "typo.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    model: four_wheel_friction\n"
        "    vehicle:\n      mas: 1500.0\n"
    )
    return path


def test_a_shipped_file_and_good_arguments_pass() -> None:
    argv = [
        "vehicle_state_estimator", "--executor", "events", "--ros-args", "--params-file",
        str(ROOT / "config/bmw_320i.yaml"), "-p", "vehicle.mass:=1500.0", "-p",
        "use_sim_time:=true", "-r", "__ns:=/car1", "-r", "__node:=front_estimator",
        "-p", "qos_overrides./diagnostics.publisher.depth:=5",
    ]  # fmt: skip
    assert ros_argument_problems(argv) == []
    args = ros_arguments(argv)
    assert args.node_name_and_namespace() == ("front_estimator", "/car1")


def test_an_unknown_parameter_from_a_file_or_p_is_named_with_its_neighbours(typo_file) -> None:
    (problem,) = ros_argument_problems(["x", "--ros-args", "--params-file", str(typo_file)])
    assert "'vehicle.mas'" in problem and "vehicle.mass" in problem
    (problem,) = ros_argument_problems(["x", "--ros-args", "-p", "min_sped:=2.0"])
    assert "'min_sped'" in problem and "min_speed" in problem
    # a -p for another node is that node's business
    assert ros_argument_problems(["x", "--ros-args", "-p", "other_node:gain:=2.0"]) == []
    # a file section for another node only: nothing applies (the node warns at start)
    other = typo_file.with_name("other.yaml")
    other.write_text("some_other_node:\n  ros__parameters:\n    gain: 2.0\n")
    assert ros_argument_problems(["x", "--ros-args", "--params-file", str(other)]) == []


@pytest.mark.parametrize(
    ("arguments", "said"),
    [
        (["--params-file", "/nonexistent/params.yaml"], "/nonexistent/params.yaml: no such file"),
        (["-p", "vehicle.mass"], "expected name:=value"),
        (["-p"], "-p needs a value"),
        (["-r", "__ns:=car1"], "a namespace starts with '/'"),
        (["-r", "__ns:=/car-1"], "letters, digits and '_'"),
        (["-r", "__node:=9front"], "a node name is letters"),
    ],
)
def test_malformed_arguments_are_named(arguments: list[str], said: str) -> None:
    problems = ros_argument_problems(["x", "--ros-args", *arguments])
    assert len(problems) == 1 and said in problems[0], problems


@pytest.mark.parametrize(
    ("assignment", "said"),
    [
        ("vehicle.mass:=abc", "vehicle.mass must be a number, got 'abc'"),
        ("model:=four_wheels", "model must be one of"),
        ("measure_velocity:=maybe", "measure_velocity must be true or false"),
        ("vehicle.mass:=[1500", "-p vehicle.mass:=[1500: not a YAML value"),
    ],
)
def test_a_p_value_of_the_wrong_kind_is_refused_even_beside_a_file(
    assignment: str, said: str
) -> None:
    """rcl keeps such a value beside the file's and the node is given the file's (the
    mass stayed 1530 kg without a word); without the file rclpy refuses it."""
    for files in ([], ["--params-file", str(ROOT / "config/four_wheel.yaml")]):
        problems = ros_argument_problems(["x", "--ros-args", *files, "-p", assignment])
        assert len(problems) == 1 and said in problems[0], problems
    good = ["vehicle.mass:=1500", "vehicle.mass:=1.5e3", "measure_velocity:=true"]
    for assignment in good:
        assert ros_argument_problems(["x", "--ros-args", "-p", assignment]) == []


def test_a_yaml_syntax_error_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("/**:\n  ros__parameters:\n    model: [four\n")
    (problem,) = ros_argument_problems(["x", "--ros-args", "--params-file", str(path)])
    assert f"parameter file {path}: not valid YAML" in problem and "line 3" in problem


@pytest.mark.parametrize(
    "arguments",
    [
        ["--params-file", "/nonexistent/params.yaml"],
        ["-p", "vehicle.mas:=1500.0"],
        ["-r", "__ns:=car1"],
        ["--params-file", str(ROOT / "config/four_wheel.yaml"), "-p", "vehicle.mass:=abc"],
    ],
)
def test_the_console_entry_refuses_with_one_line_and_status_1(arguments: list[str]) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "vehicle_state_estimator.ros.node", "--ros-args", *arguments],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    output = done.stdout + done.stderr
    assert done.returncode == 1, output
    assert "Traceback" not in output
    fatal = [line for line in output.splitlines() if "[FATAL]" in line]
    assert len(fatal) == 1 and "invalid parameters" in fatal[0], output


def test_ctrl_c_while_the_first_start_compiles_stops_at_once(tmp_path: Path) -> None:
    """SIGINT during the first start's kernel compile (an empty numba cache) ends the
    process within seconds, with one line and no traceback (a KeyboardInterrupt that
    landed in a compiler finaliser was reported and ignored, and the compile went on
    for up to a minute)."""
    import os
    import signal
    import time

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    process = subprocess.Popen(
        [sys.executable, "-m", "vehicle_state_estimator.ros.node", "--ros-args",
         "--params-file", str(ROOT / "config/bmw_320i.yaml")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=env,
    )  # fmt: skip
    assert process.stdout is not None
    lines = []
    for line in process.stdout:  # until the node says it compiles
        lines.append(line)
        if "building the numba UKF kernels" in line:
            break
    time.sleep(1.0)
    sent = time.monotonic()
    process.send_signal(signal.SIGINT)
    rest, _ = process.communicate(timeout=60)
    waited = time.monotonic() - sent
    output = "".join(lines) + rest
    assert process.returncode == 0, output
    assert "interrupted while starting" in output
    assert "Traceback" not in output and "Exception ignored" not in output, output
    assert "numba UKF ready" not in output  # it did not compile to the end first
    assert waited < 10.0, waited  # the compile takes up to a minute


@pytest.mark.parametrize(
    ("text", "kind"), [("hello this is not a bag\n", "text"), ("- 1\n- 2\n", "list")]
)
def test_a_yaml_file_that_is_not_a_parameter_file_is_refused(
    tmp_path: Path, text: str, kind: str
) -> None:
    """Before: rcl took it without a word and the node ran on its defaults (beside a good
    file: not even the 'no parameter came from a parameter file' warning)."""
    path = tmp_path / "notes.yaml"
    path.write_text(text)
    good = str(ROOT / "config/four_wheel.yaml")
    for files in (
        ["--params-file", str(path)],
        ["--params-file", good, "--params-file", str(path)],
    ):
        (problem,) = ros_argument_problems(["x", "--ros-args", *files])
        assert problem == (
            f"parameter file {path}: not a ROS 2 parameter file (its top level is a {kind}, "
            "not node names with ros__parameters, e.g. '/**:')"
        )


def test_an_empty_p_value_is_said_as_empty() -> None:
    """Before: 'vehicle.mass must be a number, got None' for ``-p vehicle.mass:=``."""
    assert ros_argument_problems(["x", "--ros-args", "-p", "vehicle.mass:="]) == [
        "vehicle.mass must be a number, got an empty value"
    ]
