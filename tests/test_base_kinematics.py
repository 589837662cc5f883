"""Differential-drive kinematics and wheel odometry of the base."""

from __future__ import annotations

import math

import pytest
from aharobot.base.diff_drive import (
    AHA_WHEELBASE_M,
    DiffDriveGeometry,
    Pose,
    WheelOdometry,
    advance,
    scale_to_limit,
)
from hypothesis import given
from hypothesis import strategies as st

GEOMETRY = DiffDriveGeometry()
speeds = st.floats(-2.0, 2.0)


@given(speeds, st.floats(-6.0, 6.0))
def test_body_twist_inverts_wheel_speeds(v: float, w: float) -> None:
    back = GEOMETRY.body_twist(*GEOMETRY.wheel_speeds(v, w))
    assert back == pytest.approx((v, w), abs=1e-9)


def test_turning_in_place_spins_the_wheels_apart() -> None:
    left, right = GEOMETRY.wheel_speeds(0.0, 1.0)
    assert left == pytest.approx(-right)
    # A full turn in place rolls each wheel the circle of diameter `wheelbase`.
    assert right * 2 * math.pi == pytest.approx(AHA_WHEELBASE_M / GEOMETRY.wheel_diameter_m)


@given(speeds, speeds, st.floats(0.1, 3.0))
def test_speed_limit_keeps_the_curvature(left: float, right: float, limit: float) -> None:
    scaled = scale_to_limit(left, right, limit)
    assert max(abs(s) for s in scaled) <= limit + 1e-12
    assert scaled[0] * right == pytest.approx(scaled[1] * left, abs=1e-12)


def test_odometry_follows_an_arc_exactly() -> None:
    radius, angle = 1.0, math.pi / 2
    odometry = WheelOdometry(GEOMETRY)
    half = GEOMETRY.wheelbase_m / 2
    odometry.update(0.0, 0.0)
    steps = 7  # coarse samples: the arc step is exact, not an approximation
    for k in range(1, steps + 1):
        turned = angle * k / steps
        odometry.update((radius - half) * turned / GEOMETRY.circumference_m,
                        (radius + half) * turned / GEOMETRY.circumference_m)
    assert odometry.pose.x == pytest.approx(radius, abs=1e-12)
    assert odometry.pose.y == pytest.approx(radius, abs=1e-12)
    assert odometry.pose.theta == pytest.approx(angle)
    assert odometry.distance_m == pytest.approx(radius * angle)


def test_a_nearly_straight_step_joins_the_straight_one() -> None:
    straight = advance(Pose(theta=0.3), 0.5, 0.5, GEOMETRY.wheelbase_m)
    bent = advance(Pose(theta=0.3), 0.5, 0.5 + 1e-7, GEOMETRY.wheelbase_m)
    assert (bent.x, bent.y) == pytest.approx((straight.x, straight.y), abs=1e-7)


def test_geometry_must_be_positive() -> None:
    with pytest.raises(ValueError):
        DiffDriveGeometry(wheelbase_m=0.0)
