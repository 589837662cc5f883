"""Arm kinematics: FK(IK(x)) = x over the reachable workspace, both elbow branches, limits
honoured, unreachable poses named, IK continuous along paths, the Jacobian against finite
differences, the mirrored left arm, damped least squares and straight-line moves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from aharobot.kinematics import Limits, Reason, Trapezoid, Unreachable, arm_kinematics, load, pose
from aharobot.kinematics.arm import PATH_TOLERANCE_M
from aharobot.kinematics.differential import DAMPING_MAX, damping, dls_step, dls_track
from aharobot.kinematics.transforms import (
    MIRROR_Y,
    matrix_rpy,
    pose_error,
    rotation_angle,
    rotation_log,
    rpy_matrix,
)
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from test_protocol_hypothesis import CI as PROTOCOL_CI

CI = settings(PROTOCOL_CI, max_examples=150)  # deterministic: derandomized, no database
POSITION_TOL_M = 1e-4  # 0.1 mm
ANGLE_TOL_RAD = math.radians(0.01)
DESCRIPTION = load()
ARMS = {side: arm_kinematics(side, DESCRIPTION) for side in ("left", "right")}
SIDES = st.sampled_from(sorted(ARMS))


@st.composite
def joint_states(draw, side: str) -> np.ndarray:
    chain = ARMS[side].chain
    return np.array(
        [draw(st.floats(j.lower, j.upper, allow_nan=False)) for j in chain.joints], dtype=float
    )


@st.composite
def side_and_state(draw) -> tuple[str, np.ndarray]:
    side = draw(SIDES)
    return side, draw(joint_states(side))


def assert_same_pose(actual: np.ndarray, expected: np.ndarray) -> None:
    assert np.linalg.norm(actual[:3, 3] - expected[:3, 3]) < POSITION_TOL_M
    assert rotation_angle(actual[:3, :3] @ expected[:3, :3].T) < ANGLE_TOL_RAD


def sigma_min(side: str, q: np.ndarray) -> float:
    return float(np.linalg.svd(ARMS[side].jacobian(q), compute_uv=False)[-1])


# -- transforms -------------------------------------------------------------------------
@settings(CI)
@given(st.tuples(*[st.floats(-3.1, 3.1)] * 3))
def test_rpy_round_trip(rpy) -> None:
    assume(abs(rpy[1]) < 1.5)
    back = matrix_rpy(rpy_matrix(*rpy))
    np.testing.assert_allclose(rpy_matrix(*back), rpy_matrix(*rpy), atol=1e-12)


@settings(CI)
@given(st.tuples(*[st.floats(-1, 1)] * 3), st.floats(0.0, math.pi - 1e-3))
def test_rotation_log_inverts_axis_rotation(axis, angle) -> None:
    from aharobot.kinematics.transforms import axis_rotation

    a = np.array(axis)
    assume(np.linalg.norm(a) > 0.1)
    a = a / np.linalg.norm(a)
    np.testing.assert_allclose(rotation_log(axis_rotation(a, angle)), a * angle, atol=1e-9)


# -- FK(IK(x)) = x --------------------------------------------------------------------------
@settings(CI, max_examples=400)
@given(side_and_state(), st.data())
def test_ik_reproduces_every_reachable_pose(case, data) -> None:
    """Every pose of the joint box (the reachable workspace) solves, from any current state,
    to joint values within the limits whose FK is that pose."""
    side, q = case
    arm = ARMS[side]
    target = arm.fk(q)
    current = data.draw(joint_states(side))
    solution = arm.ik(target, current)
    assert arm.chain.within_limits(solution)
    assert_same_pose(arm.fk(solution), target)


@settings(CI)
@given(side_and_state())
def test_ik_from_the_state_itself_returns_that_state(case) -> None:
    side, q = case
    assume(sigma_min(side, q) > 1e-3)  # away from singularities the nearest is q itself
    np.testing.assert_allclose(ARMS[side].ik(ARMS[side].fk(q), q), q, atol=1e-7)


def test_both_elbow_branches_and_the_nearest_chosen() -> None:
    """The elbow's zero offset leaves both branches within the limits only near the
    stretched arm: the forearm 0.1 rad off the upper arm's line here."""
    arm = ARMS["right"]
    q = np.array([0.3, 0.2, -(arm.solver.offset2 - arm.solver.offset1) + 0.1, 0.3, 0.2, -0.4])
    result = arm.ik_many(arm.fk(q)[None], q)
    feasible = result.candidates[0][result.feasible[0]]
    elbows = {round(float(c[2]), 6) for c in feasible}
    assert len(elbows) == 2  # the elbow on either side of the shoulder-wrist line
    for candidate in feasible:
        assert_same_pose(arm.fk(candidate), arm.fk(q))
        # each branch is the answer when the arm stands on it
        np.testing.assert_allclose(arm.ik(arm.fk(q), candidate), candidate, atol=1e-9)
    np.testing.assert_allclose(result.q[0], q, atol=1e-9)


# -- limits and reasons -------------------------------------------------------------------
@settings(CI, max_examples=200)
@given(
    SIDES,
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-0.5, 2.0)),
    st.tuples(*[st.floats(-math.pi, math.pi)] * 3),
)
def test_any_pose_solves_within_limits_or_names_its_reason(side, xyz, rpy) -> None:
    arm = ARMS[side]
    target = pose(xyz, rpy)
    result = arm.ik_many(target[None])
    reason = Reason(int(result.reason[0]))
    solver = arm.solver
    if reason == Reason.OK:
        assert arm.chain.within_limits(result.q[0])
        assert_same_pose(arm.fk(result.q[0]), target)
        return
    with pytest.raises(Unreachable) as caught:
        arm.ik(target)
    assert caught.value.reason == reason
    assert "\n" not in str(caught.value)
    if reason == Reason.LIFT_RANGE:
        lift = arm.chain.joints[0]
        assert not lift.lower <= result.lift_needed[0] <= lift.upper
    elif reason == Reason.BEYOND_REACH:
        assert result.wrist_distance[0] > solver.reach_max
    elif reason == Reason.JOINT_LIMIT:
        assert not result.feasible[0].any()
        for candidate in result.candidates[0]:  # each one a real solution, beyond a limit
            assert_same_pose(arm.fk(candidate), target)


def test_unreachable_reasons_name_the_cause() -> None:
    arm = ARMS["right"]
    shoulder = arm.solver.shoulder0
    height = arm.solver.wrist_height0 + 0.3
    tool = arm.chain.tool()
    cases = {
        Reason.BEYOND_REACH: (shoulder[0] + 0.7, shoulder[1], height),
        Reason.LIFT_RANGE: (0.45, -0.40, 2.5),
        Reason.INSIDE_REACH: (shoulder[0] + 0.01, shoulder[1], height),
    }
    for reason, wrist_point in cases.items():
        target = pose(wrist_point) @ tool  # the wrist point where the case puts it
        with pytest.raises(Unreachable) as caught:
            arm.ik(target)
        assert caught.value.reason == reason, str(caught.value)
    # pitch 2 rad: the wrist's other solution needs roll turned by pi, beyond its limits too
    beyond_pitch = arm.fk(np.array([0.3, 0.2, 0.6, 0.0, 2.0, 0.0]))
    with pytest.raises(Unreachable, match=r"beyond a joint limit.*wrist_") as caught:
        arm.ik(beyond_pitch)
    assert caught.value.reason == Reason.JOINT_LIMIT


def test_batched_solution_equals_the_single_one() -> None:
    arm = ARMS["left"]
    rng = np.random.default_rng(7)
    states = rng.uniform(arm.chain.lower, arm.chain.upper, (50, 6))
    targets = np.stack([arm.fk(q) for q in states])
    batch = arm.ik_many(targets)
    for i, target in enumerate(targets):
        np.testing.assert_allclose(batch.q[i], arm.ik(target), atol=1e-12)


# -- continuity -------------------------------------------------------------------------
@settings(CI, max_examples=100)
@given(side_and_state(), st.tuples(*[st.floats(-1.0, 1.0)] * 6))
def test_ik_is_continuous_along_a_path(case, direction) -> None:
    """Poses along a smooth path, each solved nearest the previous solution, give the path's
    own joint values back (no branch jumps), away from singularities."""
    side, q0 = case
    arm = ARMS[side]
    step = np.array(direction) * np.array([0.002, 0.01, 0.01, 0.01, 0.01, 0.01])
    path = [q0 + k * step for k in range(40)]
    assume(all(arm.chain.within_limits(q) and sigma_min(side, q) > 0.02 for q in path))
    current = q0
    for q in path:
        current = arm.ik(arm.fk(q), current)
        np.testing.assert_allclose(current, q, atol=1e-6)


# -- Jacobian ---------------------------------------------------------------------------
@settings(CI)
@given(side_and_state())
def test_jacobian_equals_finite_differences(case) -> None:
    side, q = case
    arm = ARMS[side]
    h = 1e-6
    numeric = np.empty((6, 6))
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        plus, minus = arm.fk(q + dq), arm.fk(q - dq)
        numeric[:3, i] = (plus[:3, 3] - minus[:3, 3]) / (2 * h)
        numeric[3:, i] = rotation_log(plus[:3, :3] @ minus[:3, :3].T) / (2 * h)
    np.testing.assert_allclose(arm.jacobian(q), numeric, atol=1e-6)


# -- the mirrored arm -------------------------------------------------------------------
@settings(CI)
@given(joint_states("right"))
def test_left_arm_mirrors_the_right_in_y(q) -> None:
    signs = np.array(DESCRIPTION_TABLE_SIGNS)
    left = ARMS["left"].fk(signs * q)
    np.testing.assert_allclose(left, MIRROR_Y @ ARMS["right"].fk(q) @ MIRROR_Y, atol=1e-12)


def _signs_from_file() -> list[float]:
    import tomllib

    from aharobot.kinematics import DEFAULT_DESCRIPTION

    return tomllib.loads(DEFAULT_DESCRIPTION.read_text())["arms"]["left"]["joint_signs"]


DESCRIPTION_TABLE_SIGNS = _signs_from_file()


# -- damped least squares ---------------------------------------------------------------
def test_damping_only_near_a_singularity_and_the_step_stays_bounded() -> None:
    arm = ARMS["right"]
    q_regular = np.array([0.3, 0.2, 0.6, 0.3, 0.2, -0.4])
    assert damping(arm.jacobian(q_regular)) == 0.0
    # next to the stretched arm: the forearm 0.01 rad off the upper arm's line
    q_straight = q_regular.copy()
    q_straight[2] = -(arm.solver.offset2 - arm.solver.offset1) * arm.solver.sign2 + 0.01
    jac = arm.jacobian(q_straight)
    lam = damping(jac)
    assert 0.5 * DAMPING_MAX < lam <= DAMPING_MAX
    error = 0.05 * np.linalg.svd(jac)[0][:, -1]  # along the direction the arm cannot move
    step = dls_step(jac, error)
    assert np.linalg.norm(step) <= np.linalg.norm(error) / (2 * lam) + 1e-12
    assert np.linalg.norm(np.linalg.pinv(jac) @ error) > 10 * np.linalg.norm(step)


def test_dls_track_converges_to_a_reachable_pose_within_limits() -> None:
    arm = ARMS["right"]
    q = np.array([0.4, -0.3, 0.8, 0.5, -0.6, 0.2])
    result = dls_track(arm.chain, arm.fk(q), q + 0.05, tool=arm.tool, iterations=50)
    assert arm.chain.within_limits(result.q)
    assert result.position_error < 1e-6 and result.angle_error < 1e-6
    assert np.linalg.norm(pose_error(arm.fk(q), arm.fk(result.q))) < 1e-6


# -- straight-line moves ----------------------------------------------------------------
def test_trapezoid_is_rest_to_rest_and_within_its_limits() -> None:
    for length in (0.0, 0.01, 1.0):
        profile = Trapezoid(length, v_max=0.5, a_max=2.0)
        t = np.linspace(0.0, profile.duration, 2001)
        s = profile.position(t)
        assert s[0] == 0.0 and s[-1] == pytest.approx(length, abs=1e-12)
        if length:
            v = np.diff(s) / np.diff(t)
            assert v.max() <= 0.5 + 1e-9 and np.all(v >= -1e-12)
            assert np.abs(np.diff(v) / np.diff(t)[1:]).max() <= 2.0 * 1.01


def test_linear_move_follows_the_line_within_its_speed() -> None:
    arm = ARMS["left"]
    start_q = np.array([0.2, 0.1, 0.5, -0.2, 0.1, 0.0])
    start = arm.fk(start_q)
    target = arm.fk(start_q + np.array([0.15, 0.2, -0.2, 0.2, 0.2, 0.1]))
    limits = Limits(speed=0.2, acceleration=0.5, turn_rate=1.0, turn_acceleration=2.0)
    stream = arm.linear_move(start_q, target, limits, sample_period=0.01)
    assert_same_pose(arm.fk(stream.q[-1]), target)
    np.testing.assert_allclose(stream.q[0], start_q, atol=1e-9)
    line = target[:3, 3] - start[:3, 3]
    unit = line / np.linalg.norm(line)
    tips = np.stack([arm.fk(q)[:3, 3] for q in stream.q]) - start[:3, 3]
    off_line = np.linalg.norm(tips - np.outer(tips @ unit, unit), axis=1)
    assert off_line.max() < 1e-6
    speeds = np.linalg.norm(np.diff(tips, axis=0), axis=1) / np.diff(stream.t)
    assert speeds.max() <= limits.speed * (1 + 1e-6)
    assert np.abs(np.diff(stream.q, axis=0)).max() < 0.05  # a continuous joint stream
    assert stream.by_board(0)["left_arm"]["elbow"] == pytest.approx(start_q[2])
    assert stream.by_board(0)["lift"]["lift_left"] == pytest.approx(start_q[0])


def test_linear_move_through_the_wrist_singularity_uses_damped_steps() -> None:
    """A line next to the wrist's singularity (pitch 1.55 rad, yaw and roll nearly one axis)
    keeps to the line; a line past the arm's reach fails with its reason before any sample."""
    arm = ARMS["right"]
    start_q = np.array([0.3, -0.2, 0.7, 0.2, 1.55, 0.3])  # pitch next to +-90 deg: yaw ~ roll
    start = arm.fk(start_q)
    target = pose(start[:3, 3] + np.array([0.03, 0.0, 0.0]), matrix_rpy(start[:3, :3]))
    stream = arm.linear_move(start_q, target, sample_period=0.01)
    assert stream.deviation <= PATH_TOLERANCE_M
    assert_same_pose(arm.fk(stream.q[-1]), target)
    far = pose(start[:3, 3] + np.array([2.0, 0.0, 0.0]))
    with pytest.raises(Unreachable, match="beyond the arm's reach"):
        arm.linear_move(start_q, far)


def test_linear_move_grazing_a_limit_takes_damped_steps_and_stays_continuous() -> None:
    """A line whose middle needs the shoulder a little past its limit: damped steps held at
    the limit stand in for the closed form there, within the path tolerance."""
    arm = ARMS["right"]
    start_q = np.array([0.5, 1.07424232, 0.76617992, 1.96666828, 1.00523659, -0.77320869])
    end_q = np.array([0.5, -0.4938694, -0.74815746, 0.44934394, -0.5718382, 0.37258155])
    stream = arm.linear_move(start_q, arm.fk(end_q), sample_period=0.03)
    assert stream.damped_samples > 0
    assert 0.0 < stream.deviation <= PATH_TOLERANCE_M
    assert all(arm.chain.within_limits(q) for q in stream.q)
    assert np.abs(np.diff(stream.q, axis=0)).max() < 0.1
    assert_same_pose(arm.fk(stream.q[-1]), arm.fk(end_q))


def test_linear_move_past_a_limit_names_the_joint_and_where() -> None:
    arm = ARMS["right"]
    start_q = np.array([0.5, 0.27254751, 0.74681065, 2.86535836, -0.67760835, 0.46643823])
    end_q = np.array([0.5, -0.65085685, -1.56532114, 2.97333053, -0.63302016, -0.58408395])
    with pytest.raises(Unreachable, match=r"at \d+ % of its length: .*needs shoulder at"):
        arm.linear_move(start_q, arm.fk(end_q), sample_period=0.03)


def test_a_skewed_wrist_still_solves_and_names_orientations_it_cannot_make(tmp_path) -> None:
    """The wrist solution is general (any three axes through one point, neighbours not
    parallel): with the pitch axis tilted off the plane normal to the yaw axis, poses of the
    joint box still solve, and an orientation no wrist angles make is the wrist's reason."""
    from aharobot.kinematics import DEFAULT_DESCRIPTION

    text = DEFAULT_DESCRIPTION.read_text()
    old = "origin.rpy = [1.5708, -1.5708, 0.0]\naxis = [0.0, 0.0, 1.0]\nlimits = [-1.57, 1.57]"
    assert old in text
    path = tmp_path / "skewed.toml"
    path.write_text(
        text.replace(old, old.replace("[1.5708, -1.5708, 0.0]", "[1.0708, -1.0708, 0.0]"), 1)
    )
    arm = arm_kinematics("right", load(path))
    rng = np.random.default_rng(11)
    for q in rng.uniform(arm.chain.lower, arm.chain.upper, (200, 6)):
        assert_same_pose(arm.fk(arm.ik(arm.fk(q), q)), arm.fk(q))
    reasons = {
        int(r)
        for r in arm.ik_many(
            np.stack([pose((0.45, -0.40, 0.3), rng.uniform(-np.pi, np.pi, 3)) for _ in range(200)])
        ).reason
    }
    assert Reason.WRIST in reasons
