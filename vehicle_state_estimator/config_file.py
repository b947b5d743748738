"""Render a parameter YAML (``ros__parameters``) with every parameter commented.

Like robot_localization's configs: each parameter is preceded by its meaning,
units, range and default, taken from the one table in ``parameters.py``. Used to
write the files under ``config/`` (``python -m vehicle_state_estimator.config_file``);
tuned values are then edited in the file itself.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from vehicle_state_estimator import cli_help
from vehicle_state_estimator import settings as core
from vehicle_state_estimator.models import model_names
from vehicle_state_estimator.parameters import PARAMETERS, ParameterSpec, defaults


def _literal(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        # "1e-13" is a string to YAML 1.1 readers: always write a mantissa with a dot.
        return text.replace("e", ".0e") if "e" in text and "." not in text else text
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    return str(value)


def _comment(spec: ParameterSpec) -> list[str]:
    parts = [spec.description]
    if spec.units:
        parts.append(f"Units: {spec.units}.")
    if spec.choices:
        parts.append(f"One of: {', '.join(spec.choices)}.")
    elif spec.minimum is not None or spec.maximum is not None:
        parts.append(f"Range: [{spec.minimum}, {spec.maximum}].")
    parts.append(f"Default: {_literal(spec.default)}.")
    parts.append("Read-only (set at start-up)." if spec.read_only else "Can be changed live.")
    words, lines, line = " ".join(parts).split(), [], ""
    for word in words:
        if len(line) + len(word) > 84:
            lines.append(line)
            line = ""
        line = f"{line} {word}" if line else word
    return [*lines, line]


def model_defaults(model: str, measure_velocity: bool) -> dict[str, Any]:
    """The explicit Q, R, x0 and P0 (diagonals) of a model, for writing them out."""
    base = core.default_settings(model, measure_velocity=measure_velocity)  # type: ignore[arg-type]
    return {
        "process_noise": [float(v) for v in np.diag(base.process_noise)],
        "measurement_noise": [float(v) for v in np.diag(base.measurement_noise)],
        "initial_state": [float(v) for v in base.initial_state],
        "initial_covariance": [float(v) for v in np.diag(base.initial_covariance)],
    }


def render(values: Mapping[str, Any], title: Sequence[str], node: str = "/**") -> str:
    """YAML text for ``values`` (unset names take their defaults), nested by dotted name.

    The section is keyed ``node``: by default ``/**``, which applies to the node whatever
    its name and namespace (``__ns:=/car1``, ``__node:=...``, a launch ``namespace``);
    a key with the exact node name would be silently ignored once the node is renamed.
    """
    merged = {**defaults(), **values}
    out = [f"# {line}" if line else "#" for line in title]
    out += [f"{node}:", "  ros__parameters:"]
    open_groups: list[str] = []
    for spec in PARAMETERS:
        *groups, leaf = spec.name.split(".")
        common = 0
        while common < min(len(groups), len(open_groups)) and groups[common] == open_groups[common]:
            common += 1
        open_groups = open_groups[:common]
        for group in groups[common:]:
            out.append("")
            out.append(f"{'  ' * (2 + len(open_groups))}{group}:")
            open_groups.append(group)
        indent = "  " * (2 + len(open_groups))
        out.append("")
        out += [f"{indent}# {line}" for line in _comment(spec)]
        out.append(f"{indent}{leaf}: {_literal(merged[spec.name])}")
    return "\n".join(out) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Print a commented YAML for a model, with its explicit defaults."""
    parser = cli_help.parser("python -m vehicle_state_estimator.config_file", __doc__)
    parser.add_argument(
        "--model",
        default="four_wheel",
        choices=model_names(),
        help="model whose explicit Q, R, x0 and P0 are written",
    )
    parser.add_argument(
        "--measure-velocity", action="store_true", help="the variant with the velocity sensor"
    )
    args = parser.parse_args(argv)
    values = {"model": args.model, "measure_velocity": args.measure_velocity}
    values.update(model_defaults(args.model, args.measure_velocity))
    print(render(values, ["vehicle_state_estimator parameters (generated defaults)."]), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
