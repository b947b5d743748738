"""The console scripts: a Ctrl-C while one imports or runs is one line, no traceback.

Each script is started as pip writes it (``from vehicle_state_estimator.console
import X; X()``) and given SIGINT 0.5 s in, while Python still imports rclpy, numpy
and the filters (1-3 s), and ``vse-replay`` also 2.5 s in, while it replays.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vehicle_state_estimator import console

ROOT = Path(__file__).resolve().parents[1]
BAGS = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "bags").glob("*.mcap"))


def test_every_console_script_of_setup_py_is_a_console_function() -> None:
    entries = re.findall(
        r'"([\w-]+) = \{package_name\}\.([\w.]+):(\w+)"', (ROOT / "setup.py").read_text()
    )
    assert len(entries) == 7
    for _, module, function in entries:
        assert module == "console" and callable(getattr(console, function))


def _interrupted(function: str, arguments: list[str], after: float) -> tuple[int, str]:
    process = subprocess.Popen(
        [sys.executable, "-c", f"from vehicle_state_estimator.console import {function}; "
         f"{function}()", *arguments],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
    )  # fmt: skip
    time.sleep(after)
    process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=60)
    return process.returncode, output


@pytest.mark.parametrize(
    ("function", "arguments", "after", "status", "said"),
    [
        ("node", ["--ros-args", "--params-file", "config/four_wheel.yaml"], 0.5, 0,
         "vehicle_state_estimator: interrupted while starting"),
        ("replay", ["bags/dlc_80kmh.mcap", "--params", "config/four_wheel.yaml"], 0.5, 130,
         "vse-replay: interrupted"),
        # six bags one after the other (about 9 s): interrupted mid-replay, not at its end
        ("replay", [*BAGS, "--params", "config/four_wheel.yaml", "--jobs", "1"], 2.5, 130,
         "vse-replay: interrupted"),
    ],
)  # fmt: skip
def test_ctrl_c_is_one_line_and_a_status(
    function: str, arguments: list[str], after: float, status: int, said: str
) -> None:
    returncode, output = _interrupted(function, arguments, after)
    assert returncode == status, output
    assert said in output, output
    assert "Traceback" not in output and "KeyboardInterrupt" not in output, output


def test_a_ctrl_c_after_the_command_returned_is_ignored() -> None:
    """Its status stands: a SIGINT while the interpreter exits killed it (status -2)."""
    previous = signal.getsignal(signal.SIGINT)
    try:
        with pytest.raises(SystemExit) as done:
            console._run("vse-x", "builtins", "int")  # int() returns 0
        assert done.value.code == 0
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def test_vse_benchmark_names_its_sections(capsys) -> None:
    from vehicle_state_estimator.benchmark import SECTIONS, main

    with pytest.raises(SystemExit) as stop:
        main(["--sections", "nope"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "unknown section(s): nope (the sections: " in err
    assert all(name in err for name, _ in SECTIONS)


@pytest.mark.parametrize(("function", "command"), [("node", "vehicle_state_estimator"),
                                                   ("play", "vse-play")])  # fmt: skip
def test_without_rclpy_the_ros_commands_say_what_to_install(function: str, command: str) -> None:
    """``pip install .`` with no ROS sourced: one line naming the fix, not a traceback."""
    process = subprocess.run(
        [sys.executable, "-c", "import sys; sys.modules['rclpy'] = None; "
         f"from vehicle_state_estimator.console import {function}; {function}()", "x.mcap"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert process.returncode == 2, process.stderr
    assert "Traceback" not in process.stderr
    (line,) = process.stderr.strip().splitlines()
    assert line.startswith(f"{command}: needs rclpy") and "pip install '.[ros]'" in line


def test_vse_benchmark_prints_nested_figures_one_per_line(capsys) -> None:
    from vehicle_state_estimator.benchmark import _print

    _print({"batch": {"four_wheel": {"model": "four_wheel", "trial_realtime_factor": 101.23456}}})
    out = capsys.readouterr().out.splitlines()
    assert out == [
        "[batch] four_wheel:",
        "    model: four_wheel",
        "    trial_realtime_factor: 101.2",
    ]
    _print({"node": {"events": {"latency_ms": {"p50": 1.74321, "p99": 21.5061}, "dropped": 0}}})
    out = capsys.readouterr().out.splitlines()
    assert out == ["[node] events:", "    latency_ms: p50 1.743, p99 21.51", "    dropped: 0"]
