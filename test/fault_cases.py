"""Fault injection into a sample bag's input messages, run through EstimationPipeline.

A fault is a function of the bag's ``(input name, message)`` list (log order) and the
fault window [start, end) in bag seconds; it returns the faulted list. Faulted
messages are built with ``msg_factory`` from the values of the originals.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from msg_factory import JOINTS, imu, joint_state, twist, wrench

from vehicle_state_estimator.parameters import Configuration, build_configuration, load_yaml
from vehicle_state_estimator.pipeline import VALID, EstimationPipeline, expected_inputs
from vehicle_state_estimator.replay.bag_source import read_contents
from vehicle_state_estimator.replay.run import INPUT_TYPES
from vehicle_state_estimator.step_assembler import IMU, STEERING, TWIST, WHEEL_INPUTS

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "dlc_80kmh.mcap"
CONFIGS = {
    "four_wheel": ROOT / "config" / "bmw_320i.yaml",
    "bicycle": ROOT / "config" / "bmw_320i_bicycle.yaml",
}
FL, FR, RL, RR = WHEEL_INPUTS

Items = list[tuple[str, object]]


def stamp_ns(message: object) -> int:
    t = message.header.stamp  # type: ignore[attr-defined]
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def configuration(model: str) -> Configuration:
    return build_configuration(load_yaml(CONFIGS[model]))


def bag_items(config: Configuration, bag: Path | None = None) -> Items:
    """The filter's input messages of ``bag`` (default ``BAG``) as (input name, message)."""
    topic_to_input = {config.topics[name]: name for name in expected_inputs(config)}
    required = {topic: INPUT_TYPES[name] for topic, name in topic_to_input.items()}
    contents = read_contents(BAG if bag is None else bag, required, {})
    return [(topic_to_input[topic], message) for topic, message in contents.messages]


def diagnostic_ticks(
    model: str, items: Items, period_s: float = 1.0, config: Configuration | None = None
) -> list[list[tuple]]:
    """``DiagnosticsWindow.statuses`` at every ``period_s`` of message time, ``items`` fed
    through EstimationPipeline as the node feeds it (its sim-time clock in a playback);
    ``config`` defaults to ``configuration(model)``."""
    from vehicle_state_estimator.diagnostics import DiagnosticsWindow

    config = configuration(model) if config is None else config
    pipeline = EstimationPipeline(config, recent_log_checks=True)  # as the node builds it
    window = DiagnosticsWindow(pipeline.robustness.rate_window)
    ticks: list[list[tuple]] = []
    next_tick = None
    for name, message in items:
        pipeline.ingest(name, message)
        try:
            now = stamp_ns(message) * 1e-9
        except AttributeError:
            continue
        if next_tick is None:
            next_tick = now + period_s
        if now >= next_tick:
            next_tick += period_s
            ticks.append(
                window.statuses(
                    pipeline.statistics,
                    now,
                    pipeline.inputs(),
                    config.topics,
                    config.timing.sensor_timeout,
                    pipeline.robustness,
                    "vse",
                    "vse_hw",
                )  # fmt: skip
            )
    return ticks


# ------------------------------------------------------------------ message rebuilding
def _seconds(ns: int) -> float:
    return ns * 1e-9


def rebuilt(name: str, message: object, stamp: int | None = None, **values: float) -> object:
    """A msg_factory copy of ``message`` with its stamp and some values replaced."""
    m = message
    t = _seconds(stamp_ns(m) if stamp is None else stamp)
    if name == IMU:
        return imu(
            t,
            values.get("yaw_rate", m.angular_velocity.z),  # type: ignore[attr-defined]
            values.get("ay", m.linear_acceleration.y),  # type: ignore[attr-defined]
        )
    if name == TWIST:
        return twist(t, values.get("vx", m.twist.linear.x))  # type: ignore[attr-defined]
    if name in WHEEL_INPUTS:
        f = m.wrench.force  # type: ignore[attr-defined]
        return wrench(t, values.get("fx", f.x), values.get("fy", f.y), values.get("fz", f.z))
    if name == STEERING:
        angles = np.asarray(m.position, dtype=float) + values.get("offset", 0.0)  # type: ignore[attr-defined]
        return joint_state(t, angles, list(m.name))  # type: ignore[attr-defined]
    raise ValueError(name)


def _in(message: object, t0: int, start: float, end: float) -> bool:
    return t0 + start * 1e9 <= stamp_ns(message) < t0 + end * 1e9


# ------------------------------------------------------------------ fault kinds
FaultFn = Callable[[Items, int, float, float], Items]


def drop(*names: str) -> FaultFn:
    def fault(items: Items, t0: int, start: float, end: float) -> Items:
        return [(n, m) for n, m in items if not (n in names and _in(m, t0, start, end))]

    return fault


def edit(name: str, **values: float) -> FaultFn:
    def fault(items: Items, t0: int, start: float, end: float) -> Items:
        return [
            (n, rebuilt(n, m, **values)) if n == name and _in(m, t0, start, end) else (n, m)
            for n, m in items
        ]

    return fault


def edit_each(names: tuple[str, ...], **values: float) -> FaultFn:
    """``edit`` of several inputs at once (e.g. every wheel)."""

    def fault(items: Items, t0: int, start: float, end: float) -> Items:
        return [
            (n, rebuilt(n, m, **values)) if n in names and _in(m, t0, start, end) else (n, m)
            for n, m in items
        ]

    return fault


def frozen(name: str) -> FaultFn:
    """A stuck sensor: every message of ``name`` in the window repeats the first one's values."""

    def fault(items: Items, t0: int, start: float, end: float) -> Items:
        held: object | None = None
        out = []
        for n, m in items:
            if n == name and _in(m, t0, start, end):
                held = m if held is None else held
                if name == IMU:
                    yaw, ay = held.angular_velocity.z, held.linear_acceleration.y  # type: ignore[attr-defined]
                    m = rebuilt(n, m, yaw_rate=yaw, ay=ay)
                else:
                    f = held.wrench.force  # type: ignore[attr-defined]
                    m = rebuilt(n, m, fx=f.x, fy=f.y, fz=f.z)
            out.append((n, m))
        return out

    return fault


def speed_zero_then_reverse(items: Items, t0: int, start: float, end: float) -> Items:
    middle = 0.5 * (start + end)
    out = []
    for n, m in items:
        if n == TWIST and _in(m, t0, start, end):
            m = rebuilt(n, m, vx=0.0 if _in(m, t0, start, middle) else -5.0)
        out.append((n, m))
    return out


def one_stamp_off(name: str, offset_s: float) -> FaultFn:
    """The first message of ``name`` in the window stamped ``offset_s`` off."""

    def fault(items: Items, t0: int, start: float, end: float) -> Items:
        out, done = [], False
        for n, m in items:
            if not done and n == name and _in(m, t0, start, end):
                m = rebuilt(n, m, stamp=stamp_ns(m) + round(offset_s * 1e9))
                done = True
            out.append((n, m))
        return out

    return fault


def burst(name: str, count: int, spacing_ns: int) -> FaultFn:
    """``count`` copies of the first message of ``name`` in the window, ``spacing_ns`` apart."""

    def fault(items: Items, t0: int, start: float, end: float) -> Items:
        out, done = [], False
        for n, m in items:
            out.append((n, m))
            if not done and n == name and _in(m, t0, start, end):
                base = stamp_ns(m)
                out += [(n, rebuilt(n, m, stamp=base + spacing_ns * (i + 1))) for i in range(count)]
                done = True
        return out

    return fault


def inserted_after(
    select: Callable[[str, object], bool], extra: Callable[[str, object], Items]
) -> FaultFn:
    """A fault keeping every message, with ``extra(name, message)`` after the selected ones.

    Selected: a message in the window for which ``select(name, message)`` holds.
    """

    def fault(items: Items, t0: int, start: float, end: float) -> Items:
        out = []
        for n, m in items:
            out.append((n, m))
            if select(n, m) and _in(m, t0, start, end):
                out.extend(extra(n, m))
        return out

    return fault


duplicate_all = inserted_after(lambda n, m: True, lambda n, m: [(n, m)])


def steering_layout(kind: str) -> FaultFn:
    def fault(items: Items, t0: int, start: float, end: float) -> Items:
        out = []
        for n, m in items:
            if n == STEERING and _in(m, t0, start, end):
                t = _seconds(stamp_ns(m))
                p = list(np.asarray(m.position, dtype=float))  # type: ignore[attr-defined]
                if kind == "names4_positions2":
                    m = joint_state(t, p[:2], JOINTS)
                elif kind == "names2_positions4":
                    m = joint_state(t, p, JOINTS[:2])
                elif kind == "swapped":
                    m = joint_state(t, p, [JOINTS[1], JOINTS[0], *JOINTS[2:]])
                elif kind == "duplicate":
                    m = joint_state(t, p, [JOINTS[0], JOINTS[0], *JOINTS[2:]])
            out.append((n, m))
        return out

    return fault


malformed = inserted_after(
    lambda n, m: n == FL, lambda n, m: [(FL, object()), (IMU, "not a message")]
)


@dataclass(frozen=True)
class Fault:
    """One fault kind: its injection, its window and what a run must show."""

    name: str
    inject: FaultFn
    start: float = 3.0
    duration: float = 0.1
    detect: str = "status"
    """"status": a step within ``detect_steps`` of the fault start is not VALID;
    "refused": the faulty messages are refused (counted) and the estimate unaffected."""
    detect_steps: int = 1


FAULTS: tuple[Fault, ...] = (
    Fault("wheel_fy_nan", edit(FL, fy=math.nan), duration=1.0),
    Fault("wheel_silent", drop(FR), duration=1.0, detect_steps=6),
    Fault("two_wheels_silent", drop(RL, RR), duration=0.5, detect_steps=6),
    Fault("speed_zero_then_reverse", speed_zero_then_reverse, duration=1.0),
    Fault("twist_silent", drop(TWIST), duration=0.5, detect_steps=6),
    Fault("steering_silent_short", drop(STEERING), duration=0.1, detect_steps=6),
    Fault("steering_silent_long", drop(STEERING), duration=0.5, detect_steps=6),
    Fault("imu_silent", drop(IMU), duration=0.3, detect="gap"),
    Fault("imu_stamp_ahead_0.4s", one_stamp_off(IMU, 0.4), detect="refused"),
    Fault("imu_stamp_ahead_1h", one_stamp_off(IMU, 3600.0), detect="refused"),
    Fault("imu_stamp_back_1h", one_stamp_off(IMU, -3600.0), detect="refused"),
    Fault("wheel_stamp_ahead_0.4s", one_stamp_off(FL, 0.4), detect="refused"),
    Fault("imu_burst_40ns", burst(IMU, 2000, 40), detect="refused"),
    Fault("duplicated_messages", duplicate_all, duration=0.2, detect="refused"),
    Fault("wheel_fy_beyond_limit", edit(FL, fy=4.0e4)),
    Fault("yaw_rate_inf", edit(IMU, yaw_rate=math.inf), detect="refused"),
    Fault("joints_4_names_2_positions", steering_layout("names4_positions2"), detect_steps=6),
    Fault("joints_2_names_4_positions", steering_layout("names2_positions4"), detect_steps=6),
    Fault("joints_swapped", steering_layout("swapped"), duration=0.2, detect_steps=6),
    Fault("joints_duplicate", steering_layout("duplicate"), detect_steps=6),
    Fault("malformed_messages", malformed, duration=0.2, detect="refused"),
    # a logger that stops filling Fz: static loads stand in (robustness.implausible_loads)
    Fault("wheel_loads_zero", edit_each(WHEEL_INPUTS, fz=0.0), duration=1.0),
    # a stuck sensor repeating its last values: refused after frozen_input_time (0.1 s)
    Fault("wheel_frozen", frozen(FL), duration=1.0, detect_steps=105),
    Fault("imu_frozen", frozen(IMU), duration=0.5, detect="refused"),
)


# ------------------------------------------------------------------ running
@dataclass
class Run:
    """Estimates and per-step validity of one run."""

    stamps: np.ndarray
    sideslip: np.ndarray
    values: np.ndarray
    """Every published float (velocity, stiffness, variances), per estimate."""
    levels: list[tuple[float, str]] = field(default_factory=list)
    """(stamp s of the latest step, validity) after every message that ran steps."""
    rejected: int = 0
    divergences: int = 0


def run(config: Configuration, items: Items) -> Run:
    levels: list[tuple[float, str]] = []
    pipeline = EstimationPipeline(config)
    stats = pipeline.statistics
    stamps, sideslip, values = [], [], []
    steps_seen = 0
    for name, message in items:
        for estimate in pipeline.ingest(name, message):
            stamps.append(estimate.stamp_ns)
            sideslip.append(estimate.sideslip)
            values.append(
                [
                    *estimate.velocity,
                    estimate.sideslip_variance,
                    *estimate.velocity_covariance.ravel(),
                    *estimate.cornering_stiffness.values(),
                    *estimate.cornering_stiffness_variance.values(),
                ]
            )
        if stats.steps != steps_seen:
            steps_seen = stats.steps
            levels.append((stats.last_stamp, stats.status.level))
    return Run(
        np.array(stamps, dtype=np.int64),
        np.array(sideslip),
        np.array(values),
        levels,
        stats.total_rejected(),
        stats.divergences,
    )


@dataclass(frozen=True)
class Outcome:
    """What a fault run measured against the fault-free run."""

    fault: str
    model: str
    published: int
    absurd: bool
    detected_after_steps: int | None
    max_error_during_deg: float
    error_1s_after_deg: float
    rejected: int


def compare(
    fault: Fault, model: str, clean: Run, faulty: Run, t0: int, max_speed: float
) -> Outcome:
    end_ns = t0 + round((fault.start + fault.duration) * 1e9)
    start_ns = t0 + round(fault.start * 1e9)
    absurd = not (
        np.all(np.isfinite(faulty.values))
        and np.all(np.abs(faulty.sideslip) < 0.5)
        and np.all(np.abs(faulty.values[:, :2]) <= max_speed)
    )
    index = {s: i for i, s in enumerate(clean.stamps)}
    common = [(i, index[s]) for i, s in enumerate(faulty.stamps) if s in index]
    diff = np.array([abs(faulty.sideslip[i] - clean.sideslip[j]) for i, j in common])
    stamps = np.array([faulty.stamps[i] for i, _ in common])
    during = diff[(stamps >= start_ns) & (stamps < end_ns + 1_000_000_000)]
    after = diff[stamps >= end_ns + 1_000_000_000]
    detected = None
    # "not VALID at a step at or after the start" (steps counted from the start)
    after_start = [(s, lvl) for s, lvl in faulty.levels if s >= start_ns * 1e-9 - 1e-7]
    for k, (_, lvl) in enumerate(after_start):
        if lvl != VALID:
            detected = k + 1
            break
    return Outcome(
        fault.name,
        model,
        len(faulty.stamps),
        bool(absurd),
        detected,
        math.degrees(float(during.max())) if during.size else 0.0,
        math.degrees(float(after.max())) if after.size else math.nan,
        faulty.rejected,
    )


def main() -> None:
    """Print every fault's measured outcome for both models (``python test/fault_cases.py``)."""
    for model in ("four_wheel", "bicycle"):
        config = configuration(model)
        items = bag_items(config)
        t0 = stamp_ns(items[0][1])
        clean = run(config, items)
        for fault in FAULTS:
            faulty = run(config, fault.inject(items, t0, fault.start, fault.start + fault.duration))
            o = compare(fault, model, clean, faulty, t0, config.limits.max_speed)
            print(
                f"{model:10s} {fault.name:27s} published {o.published:4d}/{len(clean.stamps)} "
                f"absurd {o.absurd!s:5s} not-valid-after-steps {o.detected_after_steps!s:4s} "
                f"refused {o.rejected:5d} max|dbeta| during+1s {o.max_error_during_deg:.3f} deg, "
                f"from 1 s after {o.error_1s_after_deg:.4f} deg"
            )


if __name__ == "__main__":
    main()
