"""The simulated ODrive's trapezoidal trajectory: it reaches the goal at rest within
its limits, from any start (at rest, moving away, too fast to stop, above the limit)."""

from __future__ import annotations

import pytest
from aharobot.sim.trap_traj import plan
from hypothesis import given
from hypothesis import strategies as st

positions = st.floats(-20.0, 20.0)
limits = st.floats(0.2, 5.0)


@given(positions, positions, st.floats(-8.0, 8.0), limits, limits, limits)
def test_profile_ends_at_the_goal_at_rest_within_limits(
    goal: float, x0: float, v0: float, v_max: float, a_max: float, d_max: float
) -> None:
    trajectory = plan(goal, x0, v0, v_max, a_max, d_max)
    end = trajectory.total_time
    assert trajectory.eval(0.0)[:2] == pytest.approx((x0, v0), abs=1e-9)
    position, velocity, _ = trajectory.eval(end)
    assert position == pytest.approx(goal, abs=1e-6)
    assert velocity == pytest.approx(0.0, abs=1e-6)
    assert all(abs(s.accel) <= max(a_max, d_max) + 1e-9 for s in trajectory.segments)
    peak = max(abs(trajectory.eval(end * k / 200)[1]) for k in range(201))
    assert peak <= max(v_max, abs(v0)) + 1e-6


def test_a_plain_move_is_accelerate_cruise_decelerate() -> None:
    trajectory = plan(10.0, 0.0, 0.0, 2.0, 1.0, 2.0)
    assert [s.accel for s in trajectory.segments] == [1.0, 0.0, -2.0]
    assert trajectory.total_time == pytest.approx(2.0 + 3.5 + 1.0)
    assert trajectory.eval(4.0)[1] == pytest.approx(2.0)
