"""Packaging: setup.py and the requirement files agree, every import is declared (pip
and rosdep), package.xml's keys resolve on Ubuntu 24.04, and the package installs with
pip into an empty location where every console script's --help runs cleanly."""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"

IMPORT_TO_DISTRIBUTION = {
    "numpy": "numpy",
    "scipy": "scipy",
    "yaml": "pyyaml",
    "filterpy": "filterpy",
    "numba": "numba",
    "mcap": "mcap",
    "zstandard": "zstandard",
    "lz4": "lz4",
    "rosbags": "rosbags",
    "matplotlib": "matplotlib",
    "tqdm": "tqdm",
    "optuna": "optuna",
    "cmaes": "cmaes",
    "vehiclemodels": "commonroad-vehicle-models",
}
"""Top-level module -> the PyPI distribution that provides it."""

DISTRIBUTION_TO_ROSDEP = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "pyyaml": "python3-yaml",
    "filterpy": "python3-filterpy-pip",
    "numba": "python3-numba-pip",
    "mcap": "python3-mcap-pip",
    "zstandard": "python3-zstandard-pip",
    "lz4": "python3-lz4-pip",
    "optuna": "python3-optuna-pip",
    "cmaes": "python3-cmaes-pip",
    "rosbags": "python3-rosbags-pip",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
}
"""Runtime distribution -> its rosdep key in package.xml (the simulator's extra has none)."""

ROS_MODULES = {
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "ament_index_python",
    "std_msgs",
    "std_srvs",
    "sensor_msgs",
    "geometry_msgs",
    "diagnostic_msgs",
    "rosgraph_msgs",
    "launch",
    "launch_ros",
}
"""Modules that come from ROS 2 packages (package.xml exec_depend of the same name)."""


def setup_lists() -> tuple[list[str], dict[str, list[str]]]:
    tree = ast.parse((ROOT / "setup.py").read_text())
    found = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            if node.targets[0].id in ("INSTALL_REQUIRES", "EXTRAS_REQUIRE"):
                found[node.targets[0].id] = ast.literal_eval(node.value)
    return found["INSTALL_REQUIRES"], found["EXTRAS_REQUIRE"]


def requirement_lines(path: Path) -> list[tuple[str, str]]:
    """(section, requirement) per line; a '# [name]' comment opens section name."""
    section, out = "", []
    for raw in path.read_text().splitlines():
        line = raw.strip()
        marker = re.match(r"#\s*\[(\w+)\]", line)
        if marker:
            section = marker.group(1)
        elif line and not line.startswith("#"):
            out.append((section, line))
    return out


def name_of(requirement: str) -> str:
    return re.split(r"[\[<>=!~ ;]", requirement, maxsplit=1)[0].lower()


def package_xml_keys(tag: str) -> set[str]:
    root = ET.parse(ROOT / "package.xml").getroot()
    return {e.text.strip() for e in root.iter(tag)}


def third_party_imports() -> dict[str, set[str]]:
    """Top-level module -> files importing it, over the installed packages and launch/."""
    own = {"vehicle_state_estimator", "msg_adapters"}
    found: dict[str, set[str]] = {}
    files = [*ROOT.glob("vehicle_state_estimator/**/*.py"), *ROOT.glob("msg_adapters/*.py")]
    files += list(ROOT.glob("launch/*.py"))
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module.split(".")[0]]
            else:
                continue
            for name in names:
                if name not in sys.stdlib_module_names and name not in own:
                    found.setdefault(name, set()).add(str(path.relative_to(ROOT)))
    return found


def test_setup_and_requirement_files_agree() -> None:
    install, extras = setup_lists()
    python = requirement_lines(ROOT / "requirements-python.txt")
    assert [r for s, r in python if s == ""] == install
    assert [r for s, r in python if s == "sim"] == extras["sim"]
    assert {s for s, _ in python} == {"", "sim"}
    full = requirement_lines(ROOT / "requirements.txt")
    assert [r for s, r in full if s == "ros"] == extras["ros"]
    assert [r for s, r in full if s == "python"] == ["-r requirements-python.txt"]
    assert [r for s, r in full if s == "test"] == extras["test"]


def test_every_import_is_declared() -> None:
    install, extras = setup_lists()
    installed = {name_of(r) for r in install}
    exec_depends = package_xml_keys("exec_depend")
    for module, files in third_party_imports().items():
        if module in ROS_MODULES:
            assert module in exec_depends, f"{module} (imported by {files}) not in package.xml"
            continue
        assert module in IMPORT_TO_DISTRIBUTION, f"undeclared import {module} in {files}"
        distribution = IMPORT_TO_DISTRIBUTION[module]
        if distribution in {name_of(r) for r in extras["sim"]}:
            # optional: only the simulator imports it
            assert all(f.startswith("vehicle_state_estimator/simulation/") for f in files), files
            continue
        assert distribution in installed, f"{distribution} missing from install_requires"
        assert DISTRIBUTION_TO_ROSDEP[distribution] in exec_depends, distribution
    # and nothing declared that is not used
    used = {IMPORT_TO_DISTRIBUTION.get(m) for m in third_party_imports()}
    assert installed <= used | {"setuptools"}


def _rosdep_checker():
    spec = importlib.util.spec_from_file_location(
        "check_rosdep_keys", SCRIPTS / "check_rosdep_keys.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_rosdep_keys_resolve_on_noble() -> None:
    check = _rosdep_checker()
    snapshot = ROOT / "test" / "data" / "rosdistro_snapshot.yaml"
    extra = sorted((ROOT / "rosdep").glob("*.yaml"))
    assert check.unresolved(ROOT / "package.xml", snapshot, extra) == {}
    # Without this repository's rules exactly the pip-only keys stay unresolved:
    # README "ROS 2 workspace" registers rosdep/vehicle_state_estimator.yaml for them.
    assert set(check.unresolved(ROOT / "package.xml", snapshot, [])) == {
        "python3-numba-pip",
        "python3-mcap-pip",
        "python3-rosbags-pip",
        "python3-zstandard-pip",
        "python3-lz4-pip",
        "python3-optuna-pip",
        "python3-cmaes-pip",
    }
    assert check.resolve({"ubuntu": {"bionic": ["python3-numba"], "focal": ["x"]}}) is None
    assert check.resolve({"ubuntu": {"*": ["python3-tqdm"], "xenial": None}}) == "apt: python3-tqdm"
    assert check.resolve({"ubuntu": {"pip": {"packages": ["mcap"]}}}) == "pip: mcap"


COMMANDS = (
    "vehicle_state_estimator",
    "vse-replay",
    "vse-play",
    "vse-benchmark",
    "vse-tune",
    "vse-simulate",
    "vse-make-sample-bags",
)


def test_pip_install_and_every_help(tmp_path) -> None:
    """One pip install (offline: --no-deps --no-index --no-build-isolation, the dependencies
    are this venv's) into an empty --target; then each console script of the install, run
    from outside the repository, prints a clean --help. The Requires-Dist of the built
    metadata must be setup.py's lists, so `pip install .[sim,test]` pulls everything."""
    source = tmp_path / "src"
    ignore = shutil.ignore_patterns(
        ".venv", ".git", "bags", "out", "build", "*.egg-info", "__pycache__"
    )
    shutil.copytree(ROOT, source, ignore=ignore)
    target = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index",
         "--no-build-isolation", "--target", str(target), str(source)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (target / "vehicle_state_estimator" / "ros" / "node.py").is_file()
    assert (target / "msg_adapters" / "inputs.py").is_file()
    (metadata,) = target.glob("vehicle_state_estimator-*.dist-info/METADATA")
    requires = [
        line.split(":", 1)[1].strip()
        for line in metadata.read_text().splitlines()
        if line.startswith("Requires-Dist:")
    ]
    install, extras = setup_lists()
    plain = {r for r in requires if "extra ==" not in r}
    assert {name_of(r) for r in plain} == {name_of(r) for r in install} | {"setuptools"}
    for extra, listed in extras.items():
        tagged = {name_of(r) for r in requires if f'extra == "{extra}"' in r}
        assert tagged == {name_of(r) for r in listed}, extra
    env = dict(os.environ, PYTHONPATH=str(target))
    for command in COMMANDS:
        script = target / "bin" / command
        assert script.is_file(), command
        result = subprocess.run(
            [sys.executable, str(script), "--help"],
            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert result.returncode == 0, (command, result.stderr)
        text = result.stdout
        assert "``" not in text and "usage:" in text, command
        assert "(default: " in text, command  # defaults are shown
        assert "Traceback" not in result.stderr, command
    where = subprocess.run(
        [sys.executable, "-c", "import vehicle_state_estimator as v; print(v.__file__)"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert where.stdout.strip().startswith(str(target))  # the installed copy ran


@pytest.mark.parametrize(
    "module",
    [
        "vehicle_state_estimator.config_file",
        "vehicle_state_estimator.ros.benchmark_node",
    ],
)
def test_module_help_is_clean(module) -> None:
    result = subprocess.run(
        [sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0 and "``" not in result.stdout and "default:" in result.stdout


def test_check_script_help_and_default_shown() -> None:
    result = subprocess.run(
        [sys.executable, str(SCRIPTS / "check_rosdep_keys.py"), "--help"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 0 and "default:" in result.stdout


def test_simulator_entry_without_the_extra(capsys, monkeypatch) -> None:
    from vehicle_state_estimator import sim_entry

    monkeypatch.setitem(sys.modules, "vehiclemodels", None)  # import now raises ImportError
    assert sim_entry.simulate(["--help"]) == 2
    assert "pip install 'vehicle_state_estimator[sim]'" in capsys.readouterr().err


def test_readme_and_docs_stand_alone() -> None:
    texts = {p: p.read_text() for p in [ROOT / "README.md", *ROOT.glob("docs/*.md")]}
    texts.update({p: p.read_text() for p in ROOT.glob("config/*.yaml")})
    for path, text in texts.items():
        assert "../shared" not in text and "SPEC.md" not in text, path
        assert not re.search(r"\bissue \d+", text, re.I), path
        assert not re.search(r"\bSPEC\b", text), path
    readme = texts[ROOT / "README.md"]
    for link in re.findall(r"\((docs/[\w.]+\.md)\)", readme):
        assert (ROOT / link).is_file(), link
    for name in ("models.md", "frames.md"):
        assert f"docs/{name}" in readme


def test_no_private_rclpy_state_is_used() -> None:
    """The ROS edge declares parameters through public rclpy calls only."""
    for path in ROOT.glob("vehicle_state_estimator/**/*.py"):
        assert "_parameter_overrides" not in path.read_text(), path
