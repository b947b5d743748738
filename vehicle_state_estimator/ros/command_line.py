"""The node's command line: its own options beside the ROS arguments, and its exit."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

import rclpy

from vehicle_state_estimator import cli_help
from vehicle_state_estimator.ros.executors import EXECUTORS

NODE_NAME = "vehicle_state_estimator"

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


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """Command-line options that are not ROS arguments."""
    parser = cli_help.parser(NODE_NAME, __doc__.splitlines()[0], epilog=NODE_EPILOG)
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
