"""The rclpy executors the node can run on, and a spin loop that stops on shutdown."""

from __future__ import annotations

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.task import Future

EXECUTORS = {"events": EventsExecutor, "single_threaded": SingleThreadedExecutor}
"""--executor choices: rclpy.experimental.EventsExecutor (default, fastest) or the classic one."""


def spin(executor: Executor, context: Context | None = None) -> None:
    """Run ``executor`` until ``context`` shuts down.

    ``EventsExecutor.spin()`` of the Jazzy PyPI rclpy (7.1.x) never returns to Python:
    its timers do not fire and SIGINT/SIGTERM are ignored. ``spin_until_future_complete``
    with a timeout works with every executor, so spin in slices of it.
    """
    context = context or rclpy.get_default_context()
    never = Future()
    while context.ok():
        try:
            executor.spin_until_future_complete(never, timeout_sec=0.5)
        except RuntimeError:  # the executor's wait cut short by a shutdown (a Ctrl-C)
            if context.ok():
                raise
            return
