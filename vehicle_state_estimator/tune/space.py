"""The search space of ``vse-tune``: bounded dimensions, all in log scale, declared once.

Two kinds of dimension:

- a *family* factor: one multiplier f on the noise of a group of states (Q) or
  measurement rows (R) of the model, picked by name. Q' = D Q D and R' = E R E
  with D, E diagonal, sqrt(f) on the family's entries and 1 elsewhere, so a
  diagonal entry is scaled by f and a correlation is kept. Default bounds
  [1e-3, 1e3] around the base configuration (factor 1);
- a *parameter*: any numeric filter parameter of the table (``--space
  vehicle.relaxation_length=0.01:1``), sampled as its value in [low, high]. The
  filter's adaptation settings (excitation, adaptive R and its colour factor) are
  searched only when named: in the default space the ``innovation`` objective's
  optimum over them is far from the best sideslip (``test_tune``'s bags: 0.167 deg
  against 0.074 for the shipped configuration, with the excitation settings alone
  too), because they change the innovation covariance S that the likelihood scores
  as well as the estimate.

``--space name=low:high`` adds a parameter or re-bounds a family (also one not in
the default set, e.g. ``q.speed``). Both bounds must be finite and > 0 (log scale)
with low < high, and a parameter's bounds must lie in its range in the table.
Parameters that change how a bag is decoded (topics, limits, steering, timing, the
pipeline's fault policy) cannot be searched: the bags are decoded once. Filter
parameters whose decisions depend on the estimates (``min_speed``, the innovation
gate) can: each trial takes those decisions in its own compiled run.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.parameters import SPECS, Configuration

FAMILY_BOUNDS = (1e-3, 1e3)
"""Default bounds of a family factor (around the base configuration)."""


class SpaceError(ValueError):
    """A search-space declaration is invalid (the message names it)."""


@dataclass(frozen=True)
class Family:
    """A group of Q or R entries scaled by one factor.

    Attributes:
        name: dimension name (``q.*`` process noise, ``r.*`` measurement noise).
        matrix: "process" (Q, by state name) or "measurement" (R, by row name).
        names: state / row names that belong to it.
        prefixes: name prefixes that belong to it.
        default: part of the default search space.
        meaning: one line for the report and ``--help``.
    """

    name: str
    matrix: str
    names: tuple[str, ...] = ()
    prefixes: tuple[str, ...] = ()
    default: bool = True
    meaning: str = ""

    def indices(self, entry_names: Sequence[str]) -> list[int]:
        """Indices of ``entry_names`` in this family."""
        return [
            i
            for i, name in enumerate(entry_names)
            if name in self.names or name.startswith(self.prefixes or ("\0",))
        ]


FAMILIES: tuple[Family, ...] = (
    Family("q.lateral", "process", ("vy", "beta"), meaning="Q of Vy (four-wheel) or beta"),
    Family("q.yaw_rate", "process", ("r",), meaning="Q of the yaw rate"),
    Family("q.force", "process", prefixes=("fy_",), meaning="Q of the tyre-force states"),
    Family("q.stiffness", "process", prefixes=("c_",), meaning="Q of the cornering stiffness"),
    Family("q.speed", "process", ("vx",), default=False, meaning="Q of Vx (four-wheel)"),
    Family("q.friction", "process", ("mu",), default=False, meaning="Q of the road friction mu"),
    Family("r.speed", "measurement", ("vx",), meaning="R of the odometry Vx row"),
    Family("r.yaw_rate", "measurement", ("r",), meaning="R of the gyro yaw-rate row"),
    Family("r.force", "measurement", prefixes=("fy_",), meaning="R of the tyre-force rows"),
    Family("r.velocity", "measurement", ("vy", "beta"), meaning="R of the velocity-sensor row"),
)
FAMILY_BY_NAME: dict[str, Family] = {f.name: f for f in FAMILIES}


@dataclass(frozen=True)
class Dimension:
    """One searched quantity, log-uniform in [low, high].

    Attributes:
        name: family name or parameter name.
        low: lower bound (> 0).
        high: upper bound (> low).
        family: the family it scales, or None for a parameter.
        base: its value in the base configuration (1 for a factor).
    """

    name: str
    low: float
    high: float
    family: Family | None
    base: float

    def as_dict(self) -> dict[str, Any]:
        """The report's description of the dimension."""
        return {
            "name": self.name,
            "low": self.low,
            "high": self.high,
            "log": True,
            "kind": "factor" if self.family is not None else "parameter",
            "base": self.base,
        }


@dataclass(frozen=True)
class SearchSpace:
    """The dimensions of a study and how a point becomes parameter values."""

    dimensions: tuple[Dimension, ...]
    state_names: tuple[str, ...]
    measurement_names: tuple[str, ...]
    base_names: tuple[str, ...]

    def names(self) -> tuple[str, ...]:
        """Dimension names in declaration order."""
        return tuple(d.name for d in self.dimensions)

    def base_point(self) -> dict[str, float]:
        """The point of the base configuration (factors 1, parameters as configured).

        ``values(base_point(), config)`` reproduces ``config``'s Q, R and searched
        parameters exactly (a factor of 1 leaves its entries as they are).
        """
        return {d.name: d.base for d in self.dimensions}

    def base_outside(self) -> tuple[Dimension, ...]:
        """The dimensions whose base value lies outside their bounds (``--space``).

        When there is one, the base configuration is not a point of the space and
        cannot be a trial of the study.
        """
        return tuple(d for d in self.dimensions if not d.low <= d.base <= d.high)

    def values(self, point: Mapping[str, float], config: Configuration) -> dict[str, Any]:
        """Parameter values of ``point``: the base values with Q, R and parameters set.

        Q and R are written out explicitly (diagonal when diagonal, else row-major);
        the velocity-sensor row of R goes to ``velocity_measurement_noise``.
        """
        values = dict(config.values)
        q = np.array(config.filter.process_noise, dtype=float)
        r = np.array(config.filter.measurement_noise, dtype=float)
        dq = np.ones(q.shape[0])
        dr = np.ones(r.shape[0])
        for d in self.dimensions:
            if d.family is None:
                values[d.name] = float(point[d.name])
            elif d.family.matrix == "process":
                dq[d.family.indices(self.state_names)] = math.sqrt(point[d.name])
            else:
                dr[d.family.indices(self.measurement_names)] = math.sqrt(point[d.name])
        q = dq[:, None] * q * dq[None, :]
        r = dr[:, None] * r * dr[None, :]
        values["process_noise"] = _matrix_values(q)
        rows = [self.measurement_names.index(name) for name in self.base_names]
        values["measurement_noise"] = _matrix_values(r[np.ix_(rows, rows)])
        extra = [i for i, name in enumerate(self.measurement_names) if name not in self.base_names]
        if extra:
            values["velocity_measurement_noise"] = [float(r[extra[0], extra[0]])]
        return values


def _matrix_values(matrix: np.ndarray) -> list[float]:
    """The parameter form of a covariance: its diagonal if diagonal, else row-major."""
    if np.count_nonzero(matrix - np.diag(np.diag(matrix))) == 0:
        return [float(v) for v in np.diag(matrix)]
    return [float(v) for v in matrix.ravel()]


def parse_bounds(text: str) -> tuple[str, float, float]:
    """``name=low:high`` -> (name, low, high).

    Raises:
        SpaceError: malformed text, a bound that is not a finite number > 0, low >= high.
    """
    name, sep, bounds = text.partition("=")
    low_text, sep2, high_text = bounds.partition(":")
    name = name.strip()
    if not sep or not sep2 or not name:
        raise SpaceError(f"--space {text!r}: expected name=low:high (e.g. q.stiffness=1:1e4)")
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        raise SpaceError(f"--space {text!r}: bounds must be numbers") from None
    for label, value in (("low", low), ("high", high)):
        if not (math.isfinite(value) and value > 0.0):
            raise SpaceError(
                f"--space {name}: {label} bound {value!r} must be finite and > 0 (log scale)"
            )
    if not low < high:
        raise SpaceError(f"--space {name}: low bound {low!r} must be below high bound {high!r}")
    return name, low, high


def build_space(
    config: Configuration, extra: Sequence[str] = (), decoding: Sequence[str] = ()
) -> SearchSpace:
    """The default families of the configuration's model and variant, plus ``extra``.

    Args:
        config: the base configuration.
        extra: ``name=low:high`` texts (``--space``).
        decoding: parameter names that change decoding (refused).

    Raises:
        SpaceError: see ``parse_bounds``; an unknown name, a family the model does
            not have, a parameter that is not a number, cannot be searched, or whose
            bounds leave its range.
    """
    spec = get_model(config.filter.model)
    mv = config.filter.measure_velocity
    states = tuple(spec.state_names)
    rows = tuple(spec.measurement_names(mv))
    base_rows = tuple(spec.measurement_names(False))

    def present(family: Family) -> bool:
        return bool(family.indices(states if family.matrix == "process" else rows))

    chosen: dict[str, Dimension] = {
        f.name: Dimension(f.name, *FAMILY_BOUNDS, f, 1.0)
        for f in FAMILIES
        if f.default and present(f)
    }
    named: set[str] = set()
    for text in extra:
        name, low, high = parse_bounds(text)
        if name in named:
            raise SpaceError(f"--space {name}: given twice (one bound per name)")
        named.add(name)
        if name in FAMILY_BY_NAME:
            family = FAMILY_BY_NAME[name]
            if not present(family):
                if name == "r.velocity" and not mv:
                    raise SpaceError(
                        f"--space {name}: the velocity sensor's R is searched only with "
                        "measure_velocity: true (--set measure_velocity=true, for logs "
                        "with a velocity sensor)"
                    )
                raise SpaceError(
                    f"--space {name}: the {config.filter.model} model"
                    f"{' with measure_velocity' if mv else ''} has no entry of this family"
                )
            chosen[name] = Dimension(name, low, high, family, 1.0)
            continue
        chosen[name] = _parameter_dimension(name, low, high, config, decoding)
    return SearchSpace(tuple(chosen.values()), states, rows, base_rows)


def for_low_passed_forces(
    space: SearchSpace, named: Collection[str]
) -> tuple[SearchSpace, tuple[str, ...]]:
    """The space ``--objective innovation`` searches when the forces are low-passed.

    Low-passed: smooth from step to step (``log_checks.force_smoothness``). Forces
    derived from low-passed accelerations change little from one step to the next, so
    their one-step innovations are much smaller than their error. The innovation
    likelihood then prefers a force R far below the forces' real noise, and process
    noise that lets the states follow the forces, whatever that does to the sideslip.
    On the tuning car's derived-force bags (docs/tuning.md) such optima took a training
    bag from 0.10 to 3.5 deg. So here the process-noise families are not searched (the
    base's Q is kept) and ``r.force`` only from its base value up (factor 1 .. its high
    bound). A family in ``named`` (the ``--space`` names) is left as the user bounded it.

    Returns:
        (the space, the names of the families removed or re-bounded).
    """
    kept: list[Dimension] = []
    changed: list[str] = []
    for d in space.dimensions:
        if d.family is None or d.name in named:
            kept.append(d)
        elif d.family.matrix == "process":
            changed.append(d.name)
        elif d.name == "r.force" and d.low < 1.0:
            kept.append(replace(d, low=1.0))
            changed.append(d.name)
        else:
            kept.append(d)
    return replace(space, dimensions=tuple(kept)), tuple(changed)


def _parameter_dimension(
    name: str, low: float, high: float, config: Configuration, decoding: Sequence[str]
) -> Dimension:
    spec = SPECS.get(name)
    if spec is None:
        families = ", ".join(f.name for f in FAMILIES)
        raise SpaceError(f"--space {name}: not a parameter nor a family ({families})")
    if spec.kind != "double":
        raise SpaceError(f"--space {name}: a {spec.kind} parameter cannot be searched")
    if name in decoding or spec.read_only:
        raise SpaceError(
            f"--space {name}: changes how the bags are decoded (the pipeline's timing, message "
            "and fault checks are taken once per bag); it cannot be searched"
        )
    if spec.minimum is not None and low < spec.minimum:
        raise SpaceError(f"--space {name}: low bound {low!r} is below its minimum {spec.minimum}")
    if spec.maximum is not None and high > spec.maximum:
        raise SpaceError(f"--space {name}: high bound {high!r} is above its maximum {spec.maximum}")
    base = float(config.values[name])
    return Dimension(name, low, high, None, base)
