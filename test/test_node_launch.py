"""launch/estimator.launch.py: valid Python everywhere; a LaunchDescription where launch exists."""

from __future__ import annotations

import importlib.util
import py_compile
from pathlib import Path

import pytest

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "estimator.launch.py"


def test_launch_file_compiles() -> None:
    py_compile.compile(str(LAUNCH_FILE), doraise=True)
    text = LAUNCH_FILE.read_text()
    assert "bmw_320i.yaml" in text and 'executable="vehicle_state_estimator"' in text


def test_launch_description() -> None:
    pytest.importorskip("launch")
    pytest.importorskip("launch_ros")
    spec = importlib.util.spec_from_file_location("estimator_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    names = [getattr(a, "name", None) for a in description.entities]
    assert "config" in names and "use_sim_time" in names
