"""The ``vehicle_state_estimator`` node: live topics -> EstimationPipeline -> output topics.

Wiring only (the estimation is in ``pipeline.py``, the same path as the offline replay)::

    imu/data, vehicle/twist,       ┌──────────────────────┐   ~/sideslip_angle[/with_variance]
    steering/joint_states,  ──────>│  EstimationPipeline  │──>~/cornering_stiffness/<tyre>[/..]
    wheel_forces/<wheel> (x4),     │ (dt from the stamps) │   ~/twist (in base_link)
    [vehicle/velocity_sensor]      └──────────────────────┘
                                      │ statistics
    timer (ROS clock, diagnostics_period) ┴─────────────────────────> /diagnostics
    ~/reset (std_srvs/Trigger) ──> pipeline.reset()
    parameter set ──> validate as a whole (refuse with a reason) ──> pipeline.reconfigure()

Input names are relative: they resolve in the node's namespace (``__ns:=/car1`` ->
/car1/imu/data) and can be remapped (``-r imu/data:=/sensors/imu``).

Run: ros2 run vehicle_state_estimator vehicle_state_estimator --ros-args --params-file
config/bmw_320i.yaml (add -p use_sim_time:=true for bag playback).
"""

from __future__ import annotations

import re
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from functools import partial
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import QoSMessageLostInfo, SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException, ParameterNotDeclaredException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from std_srvs.srv import Trigger

from msg_adapters.outputs import diagnostic_array_message
from vehicle_state_estimator.diagnostics import OK, WARN, DiagnosticsWindow
from vehicle_state_estimator.parameters import (
    SPECS,
    TOPIC_PARAMETERS,
    Configuration,
    build_configuration,
)
from vehicle_state_estimator.pipeline import EstimationPipeline
from vehicle_state_estimator.ros import parameters as ros_parameters
from vehicle_state_estimator.ros.command_line import (
    NODE_NAME,
    exit_now,
    parse_arguments,
    ros_argument_problems,
)
from vehicle_state_estimator.ros.executors import EXECUTORS, spin
from vehicle_state_estimator.ros.frame_checks import FrameChecks
from vehicle_state_estimator.ros.interfaces import INPUT_TYPES, OUTPUT_QOS, OUTPUT_TYPES, input_qos
from vehicle_state_estimator.ros.outputs import EstimatePublishers, KeyedThrottle
from vehicle_state_estimator.signals import Estimate

STATUS_REMINDER_PERIOD = 10.0
"""A diagnostic status that stays the same kind of not-OK is logged again after this, s."""
STATUS_MIN_PERIOD = 1.0
"""Least time between two log lines of one diagnostic status, s."""
_DIGITS = re.compile(r"[-+]?\d[\d.]*(e[-+]?\d+)?")


class VehicleStateEstimatorNode(Node):
    """Subscribes to the inputs, runs the pipeline, publishes estimates and diagnostics."""

    def __init__(self, **node_kwargs: Any) -> None:
        """Declare the parameters, build the pipeline and create every ROS interface.

        Args:
            node_kwargs: passed to ``rclpy.node.Node`` (context, parameter_overrides, ...).

        Raises:
            ValueError: the parameters (e.g. from --params-file) are invalid as a whole.
        """
        super().__init__(NODE_NAME, **node_kwargs)
        overridden = ros_parameters.declare_all(self)
        self._config: Configuration = build_configuration(ros_parameters.current_values(self))
        self._ros_clock = self.get_clock()
        self._lock = threading.Lock()
        self._throttle = KeyedThrottle(period_s=1.0)
        self._status_logged: dict[str, tuple[str, float]] = {}
        """Diagnostic status name -> (kind of its last logged line, "" once OK; its time)."""
        self.warnings: deque[str] = deque(maxlen=200)
        """Recent warning lines, newest last (also logged, throttled per reason)."""

        config = self._config
        self._status_changed = False
        self._pipeline = EstimationPipeline(
            config, on_reject=self._on_reject, on_notice=self._on_notice, recent_log_checks=True
        )
        robust = self._pipeline.robustness
        self._window = DiagnosticsWindow(robust.rate_window)
        self._hardware_id = robust.hardware_id or self.get_fully_qualified_name()
        # Status names carry the namespace ("car1/vehicle_state_estimator: filter"), so
        # the estimators of two cars on one /diagnostics stay apart.
        self._status_prefix = self.get_fully_qualified_name().lstrip("/")
        self._diagnostics_sent = time.monotonic()
        self._diagnostics_due = self._diagnostics_sent + 1.5 * config.diagnostics_period
        self._outputs = EstimatePublishers(
            self,
            config.filter.model,
            config.frame_id,
            config.publish_decimation,
            config.values["frames.cog_x"],
        )
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", OUTPUT_QOS)
        qos = input_qos(config.input_qos)
        self._inputs = [
            self.create_subscription(
                INPUT_TYPES[name],
                config.values[TOPIC_PARAMETERS[name]],
                partial(self._on_input, name),
                qos,
                event_callbacks=SubscriptionEventCallbacks(
                    message_lost=partial(self._on_lost, name)
                ),
            )
            for name in self._pipeline.inputs()
        ]
        self._topics: dict[str, str] = {
            name: subscription.topic_name
            for name, subscription in zip(self._pipeline.inputs(), self._inputs, strict=True)
        }
        """Input name -> resolved topic (namespace and remappings applied)."""
        self._frames = FrameChecks(config, robust.rate_window, self._warn_once)
        self.frame_mismatches = self._frames.mismatches
        """Input name -> messages whose header.frame_id differs from its frames.* parameter."""
        self._diagnostics_timer = self.create_timer(
            config.diagnostics_period, self._diagnostics_tick
        )
        self._reset_service = self.create_service(Trigger, "~/reset", self._on_reset)
        self.add_pre_set_parameters_callback(ros_parameters.coerce_changes)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f"started: model {config.filter.model}"
            f"{' + velocity sensor' if config.filter.measure_velocity else ''}, "
            f"backend {config.filter.backend}, inputs " + ", ".join(self._topics.values())
        )
        if not overridden:
            self._warn_once(
                f"no parameter came from a parameter file or -p for node "
                f"{self.get_fully_qualified_name()}: every value is a built-in default. "
                "Key the file's section '/**:' (any node name and namespace) or with "
                "this node's name."
            )

    # ------------------------------------------------------------------ accessors (tests, tools)
    @property
    def pipeline(self) -> EstimationPipeline:
        """The estimation pipeline (read its ``statistics``; feed it only via the topics)."""
        return self._pipeline

    @property
    def outputs(self) -> EstimatePublishers:
        """The output publishers and their counters."""
        return self._outputs

    @property
    def config(self) -> Configuration:
        """The configuration in force."""
        return self._config

    def summary(self) -> str:
        """One line of what the node did (logged at shutdown)."""
        stats = self._pipeline.statistics
        received = sum(s.received for s in stats.inputs.values())
        return (
            f"stopped: {received} message(s) received, {stats.total_rejected()} refused, "
            f"{stats.steps} filter step(s), {self._outputs.statistics.published} estimate(s) "
            f"published ({stats.invalid_steps} withheld as invalid)"
        )

    # ------------------------------------------------------------------ data path
    @property
    def topics(self) -> dict[str, str]:
        """Input name -> resolved topic name of its subscription."""
        return dict(self._topics)

    def _on_input(self, name: str, msg: Any) -> None:
        # Without sim time the ROS clock is the system clock: read it without the Time object.
        clock = self._ros_clock
        now_ns = clock.now().nanoseconds if clock.ros_time_is_active else time.time_ns()
        expected = self._frames.expected.get(name)
        if expected is not None and msg.header.frame_id != expected:
            self._frames.mismatch(name, msg.header.frame_id, expected, self._topics.get(name, name))
        try:
            with self._lock:
                for estimate in self._pipeline.ingest(name, msg, now_ns):
                    self._report_health(estimate)
                    if not self._outputs.publish(estimate):
                        self._warn(
                            "non_finite_output", "estimate with a NaN/Inf field not published"
                        )
            # A validity change is shown at once; a flood of callbacks must not starve the timer.
            now = time.monotonic()
            if now > self._diagnostics_due or (
                self._status_changed and now > self._diagnostics_sent + 0.05
            ):
                self._publish_diagnostics()
        except RuntimeError:  # rcl's RCLError: a publish after a Ctrl-C shut the context down
            if self.context.ok():
                raise

    def _on_lost(self, name: str, info: QoSMessageLostInfo) -> None:
        with self._lock:
            self._pipeline.report_lost(name, int(info.total_count_change))

    def _on_notice(self, level: str, key: str, text: str) -> None:
        """Pipeline events: validity changes, resets, time jumps (logged, throttled per key)."""
        if key == "status":
            self._status_changed = True
        if level == "info":
            self.get_logger().info(text)
        elif self._throttle.allow(key):
            suppressed = self._throttle.suppressed.pop(key, 0)
            line = f"{text} (+{suppressed} more)" if suppressed else text
            self.warnings.append(line)
            if level == "error":
                self.get_logger().error(line)
            else:
                self.get_logger().warning(line)

    def _report_health(self, estimate: Estimate) -> None:
        health = estimate.health
        if health.held:
            self._warn(f"held.{health.hold_reason}", f"filter holding: {health.hold_reason}")
        if health.reset:
            self._warn("filter_reset", "filter re-initialised itself (numerical health)")
        if health.covariance_repaired:
            self._warn("covariance_repaired", "covariance lost positive definiteness: repaired")

    def _warn_once(self, line: str) -> None:
        """Log a warning that is given once (not throttled)."""
        self.warnings.append(line)
        self.get_logger().warning(line)

    def _on_reject(self, name: str, reason: str, detail: str) -> None:
        self._warn(f"reject.{name}.{reason}", f"{name} message rejected ({reason}): {detail}")

    def _warn(self, key: str, text: str) -> None:
        """Log ``text`` at most once a second per ``key`` (counting is the pipeline's job)."""
        if self._throttle.allow(key):
            suppressed = self._throttle.suppressed.pop(key, 0)
            line = f"{text} (+{suppressed} more)" if suppressed else text
            self.warnings.append(line)
            self.get_logger().warning(line)

    # ------------------------------------------------------------------ diagnostics
    def _diagnostics_tick(self) -> None:
        """The diagnostics timer: publish them, unless a Ctrl-C shut the context down."""
        try:
            self._publish_diagnostics()
        except RuntimeError:  # rcl's RCLError of a publish on a context shut down
            if self.context.ok():
                raise

    def _publish_diagnostics(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        with self._lock:
            self._status_changed = False
            self._diagnostics_sent = time.monotonic()
            self._diagnostics_due = self._diagnostics_sent + 1.5 * self._config.diagnostics_period
            config = self._config
            statuses = self._window.statuses(
                self._pipeline.statistics,
                now,
                self._pipeline.inputs(),
                self._topics,
                config.timing.sensor_timeout,
                self._pipeline.robustness,
                self._status_prefix,
                self._hardware_id,
            )
            skipped = self._outputs.statistics.skipped_non_finite
            name = self._status_prefix
            statuses.append(
                (
                    WARN if skipped else OK,
                    f"{name}: outputs",
                    f"{skipped} non-finite estimate(s) not published" if skipped else "ok",
                    self._hardware_id,
                    self._outputs.status_values(),
                )
            )
            statuses.append(self._frames.status(name, self._hardware_id))
        for level, name, message, _, _ in statuses:
            self._log_status(level, name, message)
        self._diagnostics.publish(diagnostic_array_message(OUTPUT_TYPES, now, statuses))

    def _log_status(self, level: int, name: str, message: str) -> None:
        """A status that is not OK is logged when its kind changes, else every 10 s.

        The kind is the message without its numbers ("stale: last message # s ago"), so
        a node started before its inputs says "no message yet" once per input, not
        once a second; the diagnostics topic carries every period's figures. Two lines
        of one status are at least a second apart, so a status that flaps between OK
        and a problem is logged at most once a second, as before.
        """
        now = time.monotonic()
        kind = "" if level == OK else _DIGITS.sub("#", message)
        last = self._status_logged.get(name)
        if last is not None:
            last_kind, last_time = last
            if level == OK:
                self._status_logged[name] = ("", last_time)
                return
            wait = STATUS_REMINDER_PERIOD if kind == last_kind else STATUS_MIN_PERIOD
            if now - last_time < wait:
                return
        elif level == OK:
            return
        self._status_logged[name] = (kind, now)
        # The logger names the node already: "[car1.vehicle_state_estimator]: filter: ..."
        line = f"{name.removeprefix(self._status_prefix + ': ')}: {message}"
        self.warnings.append(line)
        self.get_logger().warning(line)

    # ------------------------------------------------------------------ reset service
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            self._pipeline.reset()
        self.get_logger().info("filter reset by ~/reset")
        response.success = True
        response.message = "filter re-initialised"
        return response

    # ------------------------------------------------------------------ parameters
    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Accept a change only if the merged set of values is valid as a whole."""
        if not any(p.name in SPECS for p in parameters):
            return SetParametersResult(successful=True)
        reason = ros_parameters.change_refusal(self, self._config.values, parameters)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """rclpy's, raising ParameterNotDeclaredException with the undeclared names.

        Every refusal is logged with its reason, rclpy's own (a range, a type, a
        read-only parameter) as well as this node's (``_validate_parameters``).
        """
        self._refuse_undeclared(parameter_list)
        results = super().set_parameters(parameter_list)
        for parameter, result in zip(parameter_list, results, strict=True):
            self._log_refusal([parameter], result)
        return results

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """The parameter service's path: rclpy's, its refusals logged as in ``set_parameters``."""
        self._refuse_undeclared(parameter_list)
        result = super().set_parameters_atomically(parameter_list)
        self._log_refusal(parameter_list, result)
        return result

    def _log_refusal(self, parameters: list[Parameter], result: SetParametersResult) -> None:
        if not result.successful:
            names = ", ".join(p.name for p in parameters)
            self.get_logger().warning(f"parameter change refused ({names}): {result.reason}")

    def _refuse_undeclared(self, parameters: list[Parameter]) -> None:
        names = ros_parameters.undeclared_names(self, parameters)
        if names:
            self.get_logger().warning(f"parameter change refused: undeclared {', '.join(names)}")
            raise ParameterNotDeclaredException(names)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        """Put an accepted change in force; the next filter step uses it."""
        if not any(p.name in SPECS for p in parameters):
            return
        config = build_configuration(ros_parameters.current_values(self))
        with self._lock:
            self._pipeline.reconfigure(config)
            self._outputs.frame_id = config.frame_id
            self._outputs.decimation = config.publish_decimation
            self._outputs.cog_x = config.values["frames.cog_x"]
            self._frames.reconfigure(config)
            if config.diagnostics_period != self._config.diagnostics_period:
                self.destroy_timer(self._diagnostics_timer)
                self._diagnostics_timer = self.create_timer(
                    config.diagnostics_period, self._diagnostics_tick
                )
            self._config = config
            robust = self._pipeline.robustness
            self._window.size = robust.rate_window
            self._hardware_id = robust.hardware_id or self.get_fully_qualified_name()
        self.get_logger().info("parameters applied: " + ", ".join(p.name for p in parameters))


def main(args: Sequence[str] | None = None) -> int:
    """Run the node until Ctrl-C or shutdown; 1 when the parameters are invalid.

    Called without ``args`` (the console script, ``python -m``), the process ends as
    soon as the node is destroyed and rclpy shut down (``exit_now``).
    """
    if args is None:
        exit_now(_run(sys.argv, stop_at_once_while_starting=True))
    return _run(list(args))


class _StopWhileStarting:
    """SIGINT handler of the console script: while the node starts, end the process at once.

    The first start of an install compiles the kernels for up to a minute, and a
    KeyboardInterrupt raised there can land in a finaliser of the compiler, which
    Python only reports ("Exception ignored in ... __del__"): the Ctrl-C was lost
    and the node went on compiling. Installed before ``rclpy.init``, whose handler
    runs first and then this one; once the node has started, rclpy's handler alone
    stops it (the context shut down ends the spin loop).
    """

    def __init__(self, logger: Any) -> None:
        self.starting = True
        self._logger = logger

    def __call__(self, signum: int, frame: object) -> None:
        if not self.starting:
            # rclpy's own handler has shut the context down: the spin loop ends within
            # its slice. A KeyboardInterrupt raised here would land in whatever callback
            # runs (an input's), which the executor reports as that callback's failure.
            return
        self.log_interrupted()
        exit_now(0)

    def log_interrupted(self) -> None:
        """The line of a stop before the node started."""
        self._logger.info("interrupted while starting")


def _run(argv: list[str], stop_at_once_while_starting: bool = False) -> int:
    logger = rclpy.logging.get_logger(NODE_NAME)
    # not the node's own logger, whose /rosout publisher a Ctrl-C has already shut down
    stop = _StopWhileStarting(rclpy.logging.get_logger(f"{NODE_NAME}.start"))
    if stop_at_once_while_starting:
        signal.signal(signal.SIGINT, stop)
    problems = ros_argument_problems(argv)
    for problem in problems:
        logger.fatal(f"invalid parameters: {problem}")
    if problems:
        return 1
    try:
        options = parse_arguments(remove_ros_args(argv))
        rclpy.init(args=argv)
    except RuntimeError as error:  # rcl's own refusal of an argument (RCLError family)
        logger.fatal(f"invalid ROS arguments: {error} (the forms rcl accepts: --help)")
        return 1
    try:
        node = VehicleStateEstimatorNode()
    except (ValueError, ParameterException) as error:
        logger.fatal(f"invalid parameters: {error}")
        rclpy.try_shutdown()
        return 1
    except (KeyboardInterrupt, ExternalShutdownException, RuntimeError) as error:
        # SIGINT while the node was being built (the first start compiles the kernels
        # for up to a minute): Python raised KeyboardInterrupt, or rclpy's handler shut the
        # context down so that the next rcl call of the constructor failed. A stop.
        if not isinstance(error, KeyboardInterrupt) and rclpy.ok():
            raise
        stop.log_interrupted()
        rclpy.try_shutdown()
        return 0
    stop.starting = False
    executor = EXECUTORS[options.executor]()
    try:
        executor.add_node(node)
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        summary, logger_name = node.summary(), node.get_logger().name
        node.destroy_node()
        # after the node: its logger no longer publishes to /rosout, whose context a
        # Ctrl-C has already shut down (rcl would print "publisher's context is invalid")
        rclpy.logging.get_logger(f"{logger_name}.shutdown").info(summary)
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    main()
