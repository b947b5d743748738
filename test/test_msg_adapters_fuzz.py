"""Property-based fuzz of the message adapters: any message gives a valid sample or a refusal.

Messages are attribute trees (as the adapters read them) whose leaves are any kind of
value: floats including NaN, infinities and huge magnitudes, integers beyond int64,
strings, None, lists; whole branches may be missing. 10,000 cases over all readers.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from msg_adapters import inputs, steering
from msg_adapters.inputs import InputLimits, RejectedMessage
from msg_adapters.samples import (
    SpeedSample,
    SteeringSample,
    VelocitySample,
    WheelForceSample,
    YawRateSample,
)

LIMITS = InputLimits()
JOINTS = ("front_left_steer", "front_right_steer", "rear_left_steer", "rear_right_steer")

numbers = st.one_of(
    st.floats(min_value=-1.0, max_value=1.0),
    st.floats(min_value=-5.0e4, max_value=5.0e4),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
)
leaves = st.one_of(
    numbers, st.none(), st.text(max_size=5), st.booleans(), st.lists(numbers, max_size=3)
)


_PRESENT = st.sampled_from([True] * 19 + [False])


def maybe(strategy: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """The value, or (1 in 20) a wrong leaf in its place."""

    @st.composite
    def pick(draw: st.DrawFn) -> Any:
        return draw(strategy) if draw(_PRESENT) else draw(leaves)

    return pick()


def node(**fields: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """An attribute object with ``fields``, some of which may be missing."""

    @st.composite
    def build(draw: st.DrawFn) -> Any:
        present = {}
        for name, strategy in fields.items():
            if draw(_PRESENT):  # 1 in 20: the field is missing
                present[name] = draw(strategy)
        return SimpleNamespace(**present)

    return maybe(build())


stamp = node(
    sec=maybe(
        st.one_of(
            st.integers(min_value=1, max_value=2**31),
            st.integers(min_value=-(2**70), max_value=2**70),
        )
    ),
    nanosec=maybe(st.integers(min_value=-5, max_value=2 * 10**9)),
)
header = node(stamp=stamp, frame_id=maybe(st.text(max_size=8)))
vector = node(x=maybe(numbers), y=maybe(numbers), z=maybe(numbers))
imu = node(header=header, angular_velocity=vector, linear_acceleration=vector)
twist = node(header=header, twist=node(linear=vector, angular=vector))
wrench = node(header=header, wrench=node(force=vector, torque=vector))
names = st.lists(
    st.one_of(st.sampled_from(JOINTS + ("front_steer",)), st.text(max_size=4)), max_size=6
)


@st.composite
def _joint_state(draw: st.DrawFn) -> Any:
    """Mostly one position per name of the real joints (any order), else anything."""
    if not draw(st.sampled_from([True, True, True, False])):
        return draw(node(header=header, name=maybe(names), position=maybe(st.lists(numbers))))
    chosen = draw(st.permutations((*JOINTS, "front_steer")))[: draw(st.integers(2, 5))]
    small = st.floats(min_value=-1.0, max_value=1.0)
    positions = draw(
        st.lists(st.one_of(small, numbers), min_size=len(chosen), max_size=len(chosen))
    )
    return SimpleNamespace(header=draw(header), name=list(chosen), position=positions)


joint_state = _joint_state()

READERS = {
    "imu": (inputs.yaw_rate_reader(LIMITS), imu, YawRateSample),
    "twist": (inputs.speed_reader(LIMITS), twist, SpeedSample),
    "velocity": (inputs.velocity_reader(LIMITS), twist, VelocitySample),
    "wheel": (inputs.wheel_force_reader(2, LIMITS), wrench, WheelForceSample),
    "steering": (steering.joint_steering_reader(JOINTS, LIMITS), joint_state, SteeringSample),
    "ackermann": (
        lambda m: steering.steering_from_ackermann_joint(m, "front_steer", 2.7, 1.5, LIMITS),
        joint_state,
        SteeringSample,
    ),
}


@st.composite
def cases(draw: st.DrawFn) -> tuple[str, Any]:
    kind = draw(st.sampled_from(sorted(READERS)))
    return kind, draw(READERS[kind][1])


def _check_sample(sample: Any) -> None:
    assert isinstance(sample.stamp_ns, int) and sample.stamp_ns > 0
    if isinstance(sample, YawRateSample):
        assert abs(sample.yaw_rate) <= LIMITS.max_yaw_rate
        ay = sample.lateral_acceleration
        assert math.isnan(ay) or abs(ay) <= LIMITS.max_lateral_acceleration
    elif isinstance(sample, SpeedSample):
        assert abs(sample.vx) <= LIMITS.max_speed
    elif isinstance(sample, VelocitySample):
        assert abs(sample.vx) <= LIMITS.max_speed and abs(sample.vy) <= LIMITS.max_speed
    elif isinstance(sample, WheelForceSample):
        assert abs(sample.fx) <= LIMITS.max_force and abs(sample.fy) <= LIMITS.max_force
        assert 0.0 <= sample.fz <= LIMITS.max_vertical_force
    else:
        assert len(sample.angles) == 4
        assert all(abs(a) <= LIMITS.max_steer_angle for a in sample.angles)


@settings(
    max_examples=10_000,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(cases())
def test_any_message_gives_a_valid_sample_or_a_refusal(case: tuple[str, Any]) -> None:
    kind, message = case
    reader, _, sample_type = READERS[kind]
    try:
        sample = reader(message)
    except RejectedMessage as error:
        assert error.reason and error.detail
        return
    assert type(sample) is sample_type
    _check_sample(sample)
