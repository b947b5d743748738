"""The node's command line: its options and ROS arguments checked before start, its exit.

rcl parses the ROS arguments itself, but says "Couldn't parse params file ... Error
opening YAML file" or "Expected lexeme type 19, got 18" with a traceback, and it
keeps a parameter that no node declares without a word (``vehicle.mas:=1500`` leaves
the mass at its default). ``ros_argument_problems`` reads what the node needs of
them (parameter files, ``-p``, the node name and namespace remaps) first, so that
the node refuses a bad start with one line naming the file or parameter.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

import rclpy
import yaml

from vehicle_state_estimator import cli_help
from vehicle_state_estimator.parameters import (
    SPECS,
    NotAParameterFile,
    check_value,
    load_yaml,
    unknown_name_message,
    yaml_value,
)
from vehicle_state_estimator.ros.executors import EXECUTORS

NODE_NAME = "vehicle_state_estimator"
NODE_DESCRIPTION = (
    "ROS 2 node: sideslip and tyre cornering stiffness from yaw rate, steering, speed and "
    "the wheel forces (Unscented Kalman Filter)."
)

NODE_EPILOG = """ROS arguments follow --ros-args, e.g.:
  --params-file config/bmw_320i.yaml   parameter file (section keyed /**: or the node name)
  -p vehicle.mass:=1200                one parameter; names are dotted (YAML nesting)
  -p use_sim_time:=true                run on /clock (bag playback)
  -r __ns:=/car1                       namespace: inputs /car1/imu/data ..., outputs
                                       /car1/vehicle_state_estimator/...
  -r __node:=front_estimator           another node name
  -r imu/data:=/sensors/imu            remap one input
  --log-level debug                    logger level
"""


NOT_OURS = ("use_sim_time", "start_type_description_service")
"""Parameters that rclpy declares on every node (not in the node's table)."""


@dataclass
class RosArguments:
    """What the node reads of its ROS arguments (every ``--ros-args`` ... ``--`` section)."""

    params_files: list[str] = field(default_factory=list)
    assignments: list[tuple[str, str]] = field(default_factory=list)
    """``-p`` / ``--param`` as (name, value text); a node-targeted ``node:name`` kept whole."""
    remaps: list[tuple[str, str]] = field(default_factory=list)
    """``-r`` / ``--remap`` as (from, to)."""
    problems: list[str] = field(default_factory=list)
    """Arguments that cannot be read (a ``-p`` without ``:=``, a flag without its value)."""

    def node_name_and_namespace(self) -> tuple[str, str]:
        """The node's name and namespace after the ``__node`` / ``__ns`` remaps."""
        name, namespace = NODE_NAME, "/"
        for source, target in self.remaps:
            key = source.rsplit(":", 1)[-1]  # "vehicle_state_estimator:__ns" targets a node
            if key == "__node":
                name = target
            elif key == "__ns":
                namespace = target
        return name, namespace


_NAME_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
"""One token of a ROS 2 name (node name, namespace part)."""

_VALUE_FLAGS = {
    "--params-file": "params_files",
    "-p": "assignments",
    "--param": "assignments",
    "-r": "remaps",
    "--remap": "remaps",
}


def ros_arguments(argv: Sequence[str]) -> RosArguments:
    """The parameter files, ``-p`` and ``-r`` of ``argv``'s ROS argument sections."""
    out = RosArguments()
    inside = False
    args = list(argv)
    k = 0
    while k < len(args):
        arg = args[k]
        k += 1
        if arg == "--ros-args":
            inside = True
            continue
        if arg == "--":
            inside = False
            continue
        if not inside or arg not in _VALUE_FLAGS:
            continue
        if k >= len(args) or args[k].startswith("--"):
            out.problems.append(f"{arg} needs a value")
            continue
        value = args[k]
        k += 1
        kind = _VALUE_FLAGS[arg]
        if kind == "params_files":
            out.params_files.append(value)
        elif ":=" not in value:
            example = "vehicle.mass:=1200" if kind == "assignments" else "__ns:=/car1"
            out.problems.append(f"{arg} {value}: expected name:=value (e.g. {arg} {example})")
        else:
            source, target = value.split(":=", 1)
            getattr(out, kind).append((source, target))
    return out


def _node_targets(name: str, node_name: str) -> tuple[bool, str]:
    """(applies to the node, parameter name) of a ``-p`` name, ``node:param`` or ``param``."""
    if ":" in name:
        target, parameter = name.split(":", 1)
        return target == node_name, parameter
    return True, name


def ros_argument_problems(argv: Sequence[str]) -> list[str]:
    """Why the node cannot start with ``argv``'s ROS arguments ([] when it can).

    A parameter file that is missing or is not YAML, a ``-p`` or ``-r`` without
    ``:=``, a namespace that is not absolute, and a parameter (from a file section that
    applies to the node, or from ``-p``) that the node does not have, with the names
    close to it. A file with no section for the node is not a problem here (the node
    warns that no parameter came from a file).
    """
    args = ros_arguments(argv)
    problems = list(args.problems)
    node_name, namespace = args.node_name_and_namespace()
    if not namespace.startswith("/"):
        problems.append(f"-r __ns:={namespace}: a namespace starts with '/' (e.g. /car1)")
        namespace = "/" + namespace
    tokens = [t for t in namespace.split("/") if t]
    if not all(_NAME_TOKEN.match(t) for t in tokens):
        problems.append(
            f"-r __ns:={namespace}: a namespace is /-separated names of letters, digits and "
            "'_', each not starting with a digit (e.g. /car_1)"
        )
    if not _NAME_TOKEN.match(node_name):
        problems.append(
            f"-r __node:={node_name}: a node name is letters, digits and '_', not starting "
            "with a digit (e.g. front_estimator)"
        )
    given: list[str] = []
    for path in args.params_files:
        if not Path(path).is_file():
            problems.append(f"parameter file {path}: no such file")
            continue
        try:
            given += list(load_yaml(path, node_name, namespace))
        except yaml.YAMLError as error:
            problems.append(f"parameter file {path}: not valid YAML ({error})".replace("\n", " "))
        except NotAParameterFile as error:
            problems.append(f"parameter file {error}")
        except (OSError, ValueError):
            continue  # unreadable is caught by rcl; no section for this node: warned later
    for name, text in args.assignments:
        applies, parameter = _node_targets(name, node_name)
        if applies:
            given.append(parameter)
            problems += _assignment_problems(parameter, text)
    unknown = sorted(
        {
            n
            for n in given
            if n not in SPECS and n not in NOT_OURS and not n.startswith("qos_overrides.")
        }
    )
    problems += [unknown_name_message(name) for name in unknown]
    return problems


def _assignment_problems(name: str, text: str) -> list[str]:
    """Why ``-p name:=text`` is not a value of the node's parameter ``name`` ([] if it is).

    Checked here because rcl keeps a ``-p`` value of another type than a parameter
    file's value for the same name beside it and the node is then given the file's:
    ``-p vehicle.mass:=abc`` with a file that sets the mass was dropped without a word.
    """
    spec = SPECS.get(name)
    if spec is None:
        return []  # an unknown name is said once, with the names close to it
    try:
        check_value(spec, yaml_value(text))
    except yaml.YAMLError:
        return [f"-p {name}:={text}: not a YAML value"]
    except ValueError as error:
        return [str(error)]
    return []


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """Command-line options that are not ROS arguments."""
    parser = cli_help.parser(NODE_NAME, NODE_DESCRIPTION, epilog=NODE_EPILOG)
    parser.add_argument(
        "--executor",
        choices=sorted(EXECUTORS),
        default="events",
        help="rclpy executor: events (rclpy.experimental.EventsExecutor, keeps up with "
        "1 kHz inputs) or single_threaded",
    )
    return parser.parse_args(list(argv)[1:])


def exit_now(code: int) -> NoReturn:
    """End the process with ``code`` once the node is gone: no interpreter teardown.

    The rcl context is destroyed first (the middleware participant leaves the graph,
    so other nodes see the node go at once) and the standard streams are flushed.
    Tearing down the loaded kernels and libraries took 1-3 s more on a loaded machine,
    so a node given SIGINT had stopped at once but its process lingered.
    """
    context = rclpy.get_default_context()
    if not context.ok():
        context.destroy()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
