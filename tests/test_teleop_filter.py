"""The pose filter: exponential average of the position, slerp of the rotation."""

from __future__ import annotations

import numpy as np
import pytest
from aharobot.teleop.filter import (
    DEFAULT_ALPHA,
    PoseFilter,
    matrix_from_quat,
    quat_from_matrix,
    rotation_angle,
    slerp,
)
from hypothesis import given
from hypothesis import strategies as st

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
unit = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1
).map(lambda v: np.array(v) / np.linalg.norm(v))  # fmt: skip


def about_z(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def test_a_step_is_smoothed_by_alpha_each_frame() -> None:
    f = PoseFilter()
    f.update(np.zeros(3), IDENTITY)  # the first measurement is taken as it is
    step = np.array([0.1, -0.2, 0.05])
    target = about_z(1.0)
    for n in range(1, 30):
        position, quaternion = f.update(step, target)
        remaining = (1 - DEFAULT_ALPHA) ** n
        np.testing.assert_allclose(position, step * (1 - remaining), rtol=1e-12)
        assert rotation_angle(quaternion, target) == pytest.approx(1.0 * remaining, abs=1e-9)


@pytest.mark.parametrize("alpha", [0.05, 0.1, 0.5, 1.0])
def test_converges_to_a_constant_measurement(alpha: float) -> None:
    f = PoseFilter(alpha)
    f.update(np.array([1.0, 2.0, 3.0]), about_z(-2.5))
    for _ in range(400):
        position, quaternion = f.update(np.zeros(3), about_z(2.0))
    assert np.linalg.norm(position) < 1e-6
    assert rotation_angle(quaternion, about_z(2.0)) < 1e-6


def test_reset_takes_the_next_measurement_as_it_is() -> None:
    f = PoseFilter()
    f.update(np.zeros(3), IDENTITY)
    f.reset()
    position, quaternion = f.update(np.ones(3), about_z(0.3))
    np.testing.assert_allclose(position, np.ones(3))
    assert rotation_angle(quaternion, about_z(0.3)) < 1e-12


@pytest.mark.parametrize("alpha", [0.0, -0.1, 1.5])
def test_alpha_outside_0_1_is_refused(alpha: float) -> None:
    with pytest.raises(ValueError, match="alpha"):
        PoseFilter(alpha)


@given(unit, unit, st.floats(0.0, 1.0))
def test_slerp_stays_unit_and_on_the_shorter_arc(q0, q1, fraction) -> None:
    q = slerp(q0, q1, fraction)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    total = rotation_angle(q0, q1)
    assert rotation_angle(q0, q) == pytest.approx(fraction * total, abs=2e-3)
    assert rotation_angle(q, q1) == pytest.approx((1 - fraction) * total, abs=2e-3)


@given(unit)
def test_quaternion_matrix_round_trip(q) -> None:
    r = matrix_from_quat(q)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert rotation_angle(quat_from_matrix(r), q) < 1e-6
