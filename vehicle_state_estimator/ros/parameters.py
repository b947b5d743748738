"""parameters.PARAMETERS -> declared ROS parameters (with descriptors) and back to plain values.

The table in ``parameters.py`` is the only list of parameters; this module only
translates it: each ``ParameterSpec`` becomes a ``ParameterDescriptor`` (description
with units, floating-point / integer range, read-only flag, allowed choices in
``additional_constraints``), and the node's current ``rclpy.parameter.Parameter``
values become the plain ``name -> value`` mapping ``build_configuration`` validates.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from vehicle_state_estimator.parameters import (
    PARAMETERS,
    SPECS,
    ParameterSpec,
    build_configuration,
    read_only_changes,
)
from vehicle_state_estimator.robustness import check_configuration

ROS_TYPES: dict[str, Parameter.Type] = {
    "double": Parameter.Type.DOUBLE,
    "integer": Parameter.Type.INTEGER,
    "bool": Parameter.Type.BOOL,
    "string": Parameter.Type.STRING,
    "double_array": Parameter.Type.DOUBLE_ARRAY,
    "string_array": Parameter.Type.STRING_ARRAY,
}
"""ParameterSpec.kind -> ROS parameter type."""

_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ROS descriptor of one parameter (type, description with units, range, read-only)."""
    units = f" [{spec.units}]" if spec.units else ""
    constraints = []
    if spec.choices:
        constraints.append("one of: " + ", ".join(spec.choices))
    if spec.kind == "double_array" and (spec.minimum is not None or spec.maximum is not None):
        low = "-inf" if spec.minimum is None else f"{spec.minimum:g}"
        high = "inf" if spec.maximum is None else f"{spec.maximum:g}"
        constraints.append(f"every element in [{low}, {high}]")
    result = ParameterDescriptor(
        name=spec.name,
        type=ROS_TYPES[spec.kind].value,
        description=spec.description + units,
        additional_constraints="; ".join(constraints),
        read_only=spec.read_only,
    )
    if spec.kind == "double" and (spec.minimum is not None or spec.maximum is not None):
        result.floating_point_range = [
            FloatingPointRange(
                from_value=-math.inf if spec.minimum is None else float(spec.minimum),
                to_value=math.inf if spec.maximum is None else float(spec.maximum),
                step=0.0,
            )
        ]
    elif spec.kind == "integer" and (spec.minimum is not None or spec.maximum is not None):
        result.integer_range = [
            IntegerRange(
                from_value=_INT64_MIN if spec.minimum is None else int(spec.minimum),
                to_value=_INT64_MAX if spec.maximum is None else int(spec.maximum),
                step=1,
            )
        ]
    return result


def _coerce(spec: ParameterSpec, value: Any) -> Any:
    """An integer given for a double (``mass: 1530`` in a YAML) becomes a float; else unchanged."""
    if spec.kind == "double" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if spec.kind == "double_array" and isinstance(value, list | tuple):
        if all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            return [float(v) for v in value]
    return value


def _override(node: Node, name: str) -> Any:
    """The value given for ``name`` by --params-file / -p / parameter_overrides, or None.

    Public rclpy only: a dynamically typed declaration with no default takes whatever
    override exists (of any type) and is NOT_SET otherwise; it is undeclared again at once.
    """
    probe = node.declare_parameter(name, None, ParameterDescriptor(dynamic_typing=True))
    node.undeclare_parameter(name)
    return None if probe.type_ == Parameter.Type.NOT_SET else probe.value


def declare_all(node: Node) -> list[str]:
    """Declare every parameter of ``PARAMETERS`` on ``node`` (overrides from --params-file apply).

    An override of the wrong numeric kind (an integer for a double) is converted, as a
    YAML author means it; any other type mismatch or out-of-range override raises the
    rclpy exception (the node cannot start with it).

    Returns:
        Names of the table's parameters that took an override (a parameter file keyed
        for this node, ``-p``, or ``parameter_overrides``); [] means none applied.
    """
    overridden: list[str] = []
    for spec in PARAMETERS:
        given = _override(node, spec.name)
        if given is not None:
            overridden.append(spec.name)
            node.declare_parameter(
                spec.name, _coerce(spec, plain(given)), descriptor(spec), ignore_override=True
            )
        elif isinstance(spec.default, list) and not spec.default:
            # [] cannot tell rclpy its type: declare by type, then set the empty default.
            node.declare_parameter(spec.name, ROS_TYPES[spec.kind], descriptor(spec))
            node.set_parameters([Parameter(spec.name, ROS_TYPES[spec.kind], [])])
        else:
            node.declare_parameter(spec.name, spec.default, descriptor(spec))
    return overridden


def plain(value: Any) -> Any:
    """A parameter value as plain Python (arrays -> list)."""
    if isinstance(value, str | bytes):
        return value
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, list | tuple):
        return list(value)
    return value


def current_values(node: Node) -> dict[str, Any]:
    """``name -> value`` of every parameter of the table, as the node holds them now."""
    return {spec.name: plain(node.get_parameter(spec.name).value) for spec in PARAMETERS}


def merged_values(current: Mapping[str, Any], changes: Iterable[Parameter]) -> dict[str, Any]:
    """``current`` with the table parameters among ``changes`` applied (others ignored)."""
    merged = dict(current)
    for parameter in changes:
        if parameter.name in SPECS:
            merged[parameter.name] = plain(parameter.value)
    return merged


def coerce_changes(parameters: list[Parameter]) -> list[Parameter]:
    """Pre-set callback: an integer given live for a double (``vehicle.mass:=1500``) -> float.

    rclpy refuses a type change ("Wrong parameter type") before any on-set callback
    runs, although the same integer is accepted from a YAML file (``declare_all``).
    """
    out = []
    for parameter in parameters:
        spec = SPECS.get(parameter.name)
        if spec is not None and spec.kind in ("double", "double_array"):
            if parameter.type_ in (Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY):
                coerced = _coerce(spec, plain(parameter.value))
                parameter = Parameter(parameter.name, ROS_TYPES[spec.kind], coerced)
        out.append(parameter)
    return out


def undeclared_names(node: Node, parameters: Iterable[Parameter]) -> list[str]:
    """Names among ``parameters`` that ``node`` has not declared (sorted, no repeats).

    rclpy 7.1 builds its ``ParameterNotDeclaredException`` from an exhausted generator,
    so its reason reads "undeclared parameter(s): []"; the node raises it with these.
    """
    return sorted({p.name for p in parameters if not node.has_parameter(p.name)})


def change_refusal(node: Node, in_force: Mapping[str, Any], changes: list[Parameter]) -> str:
    """Why a live change of ``node``'s parameters must be refused ("" when it may apply).

    The merged set of values (the node's current ones with ``changes``) is judged as a
    whole: no read-only parameter may change (``in_force``: the values of the
    configuration in force), and the set must pass ``build_configuration`` and the
    whole-set ``check_configuration``.
    """
    merged = merged_values(current_values(node), changes)
    frozen = read_only_changes(in_force, merged)
    if frozen:
        return f"read-only parameter(s): {', '.join(frozen)}"
    try:
        check_configuration(build_configuration(merged))
    except ValueError as error:
        return str(error)
    return ""
