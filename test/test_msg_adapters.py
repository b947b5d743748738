import math

import numpy as np
import pytest
from msg_factory import imu, joint_state, twist, wrench

from msg_adapters import inputs, steering
from msg_adapters.inputs import InputLimits, RejectedMessage

LIMITS = InputLimits()


def test_imu_yaw_rate_and_stamp():
    sample = inputs.yaw_rate_from_imu(imu(1_700_000_000.123456789, 0.25, 3.5), LIMITS)
    assert sample.yaw_rate == 0.25
    assert sample.lateral_acceleration == 3.5
    assert sample.stamp == pytest.approx(1_700_000_000.123456789, abs=1e-6)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_fields_are_rejected_with_a_reason(bad):
    with pytest.raises(RejectedMessage) as error:
        inputs.yaw_rate_from_imu(imu(10.0, bad), LIMITS)
    assert error.value.reason == "non_finite"
    for make in (lambda: wrench(10.0, bad, 0.0, 4000.0), lambda: wrench(10.0, 0.0, bad, 4000.0)):
        with pytest.raises(RejectedMessage):
            inputs.wheel_force_from_wrench(make(), 0, LIMITS)
    with pytest.raises(RejectedMessage):
        inputs.speed_from_twist(twist(10.0, bad), LIMITS)


def test_absurd_magnitudes_are_rejected():
    with pytest.raises(RejectedMessage, match="exceeds"):
        inputs.yaw_rate_from_imu(imu(10.0, 5.0), LIMITS)
    with pytest.raises(RejectedMessage, match="exceeds"):
        inputs.wheel_force_from_wrench(wrench(10.0, 0.0, 1e6, 4000.0), 0, LIMITS)
    with pytest.raises(RejectedMessage, match="negative"):
        inputs.wheel_force_from_wrench(wrench(10.0, 0.0, 100.0, -10.0), 0, LIMITS)
    with pytest.raises(RejectedMessage, match="exceeds"):
        steering.steering_from_joint_state(
            joint_state(10.0, [1.2, 0.0, 0.0, 0.0]), _joints(), LIMITS
        )


def test_bad_stamp_is_rejected():
    with pytest.raises(RejectedMessage) as error:
        inputs.speed_from_twist(twist(0.0, 20.0), LIMITS)
    assert error.value.reason == "bad_stamp"


def _joints():
    return ("front_left_steer", "front_right_steer", "rear_left_steer", "rear_right_steer")


def test_joint_state_order_by_name_and_absent_rear_joints():
    msg = joint_state(10.0, [0.02, 0.01], names=["front_right_steer", "front_left_steer"])
    sample = steering.steering_from_joint_state(msg, _joints(), LIMITS)
    assert sample.angles == (0.01, 0.02, 0.0, 0.0)
    with pytest.raises(RejectedMessage) as error:
        steering.steering_from_joint_state(joint_state(10.0, [0.1], ["x"]), _joints(), LIMITS)
    assert error.value.reason == "missing_joint"


def test_ackermann_geometry_matches_the_cotangent_relation():
    wheelbase, track = 2.78, 1.55
    left, right, rl, rr = steering.ackermann_angles(0.05, wheelbase, track)
    # Inner (left) wheel steers more in a left turn: cot(d_o) - cot(d_i) = E / L.
    assert left > 0.05 > right > 0
    assert 1 / math.tan(right) - 1 / math.tan(left) == pytest.approx(track / wheelbase)
    assert (rl, rr) == (0.0, 0.0)
    mirrored = steering.ackermann_angles(-0.05, wheelbase, track)
    assert np.allclose(mirrored, (-right, -left, 0.0, 0.0))


@pytest.mark.parametrize(
    ("angles", "names", "reason"),
    [
        ([0.1, 0.1], _joints(), "joint_length_mismatch"),  # 4 names, 2 positions
        ([0.1, 0.1, 0.0, 0.0], _joints()[:2], "joint_length_mismatch"),  # 2 names, 4 positions
        ([0.1, 0.1, 0.0, 0.0], ["front_left_steer"] * 2 + list(_joints()[2:]), "duplicate_joint"),
    ],
)
def test_joint_state_layout_is_checked(angles, names, reason):
    with pytest.raises(RejectedMessage) as error:
        steering.steering_from_joint_state(joint_state(10.0, angles, names), _joints(), LIMITS)
    assert error.value.reason == reason
    assert error.value.stamp_ns == 10_000_000_000  # known, for the receiver's staleness


def test_joint_order_change_within_a_stream_is_refused():
    read = steering.joint_steering_reader(_joints(), LIMITS)
    assert read(joint_state(10.0, [0.1, 0.09, 0.0, 0.0])).angles[:2] == (0.1, 0.09)
    swapped = [_joints()[1], _joints()[0], *_joints()[2:]]
    with pytest.raises(RejectedMessage) as error:
        read(joint_state(10.001, [0.1, 0.09, 0.0, 0.0], swapped))
    assert error.value.reason == "joint_order_changed"
    assert "front_right_steer" in error.value.detail
    # a fresh reader (another stream) takes that order as its own
    other = steering.joint_steering_reader(_joints(), LIMITS)
    assert other(joint_state(10.0, [0.1, 0.09, 0.0, 0.0], swapped)).angles[:2] == (0.09, 0.1)


@pytest.mark.parametrize("message", [object(), "text", None, imu(10.0, 0.1)])
def test_a_message_of_the_wrong_shape_is_refused_as_malformed(message):
    for read in (inputs.speed_reader(LIMITS), inputs.wheel_force_reader(0, LIMITS)):
        with pytest.raises(RejectedMessage) as error:
            read(message)
        assert error.value.reason == "malformed"


def test_ackermann_inner_wheel_beyond_the_limit_is_refused():
    message = joint_state(10.0, [0.75], ["front_steer"])
    with pytest.raises(RejectedMessage, match="inner road-wheel angle"):
        steering.steering_from_ackermann_joint(message, "front_steer", 2.7, 1.5, LIMITS)


def test_a_twist_axis_the_filter_does_not_estimate_gets_the_large_variance() -> None:
    """The bicycle's Vx is the measured speed, its variance in the Estimate 0: the twist
    says 1e6 there (before: 0, a Vx claimed exact, which robot_localization cannot take),
    and keeps the estimated axes' variances and covariances as they are."""
    import numpy as np

    from msg_adapters.outputs import UNESTIMATED_VARIANCE, twist_with_covariance_message
    from vehicle_state_estimator.replay.output_bag import ROSBAGS_TYPES

    bicycle = np.array([[0.0, 0.0, 0.0], [0.0, 1.6e-4, 2e-6], [0.0, 2e-6, 1e-4]])
    message = twist_with_covariance_message(ROSBAGS_TYPES, 1.5, "base_link", (20, 0.1, 0.2),
                                            bicycle)  # fmt: skip
    full = np.asarray(message.twist.covariance).reshape(6, 6)
    assert list(np.diag(full)) == [UNESTIMATED_VARIANCE, 1.6e-4, *[UNESTIMATED_VARIANCE] * 3,
                                   1e-4]  # fmt: skip
    assert full[1, 5] == full[5, 1] == 2e-6 and full[0, 1] == 0.0
    four_wheel = np.diag([1e-3, 1.6e-4, 1e-4])
    message = twist_with_covariance_message(ROSBAGS_TYPES, 1.5, "base_link", (20, 0.1, 0.2),
                                            four_wheel)  # fmt: skip
    assert np.asarray(message.twist.covariance).reshape(6, 6)[0, 0] == 1e-3
