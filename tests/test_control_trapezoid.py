"""Property tests of the firmware's trapezoid generator (the real C++ through ctypes)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from aharobot.sil.control_core import ControlError, Status, Trapezoid
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

# Deterministic for CI: the same examples on every run, no example database.
CI = settings(
    max_examples=300,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

DTS = [0.005, 0.01, 0.015, 0.02]
EPS32 = float(np.finfo(np.float32).eps)


def f32(x: float) -> float:
    return float(np.float32(x))


def min_time(x0: float, v0: float, xf: float, vmax: float, amax: float) -> float:
    """Minimum time from (x0, v0) to rest at xf under |v| <= vmax (braking at amax when
    already faster), |a| <= amax.

    Independent of the firmware's planner: every profile family (accelerate or brake,
    optional cruise at the limit, decelerate to rest) is tried for both directions of the
    final approach; the shortest feasible one wins.
    """
    dx = xf - x0
    if dx == 0.0 and v0 == 0.0:
        return 0.0
    # Relative to the move's own scale: a 1e-9 rad move plans like any other (no floor).
    tol = 1e-9 * (abs(x0) + abs(xf) + v0 * v0 / amax)
    best = math.inf
    for s in (1.0, -1.0):
        dist = s * dx
        u = s * v0
        if u > vmax:
            cruise = dist - u * u / (2 * amax)
            if cruise >= -tol:
                best = min(best, (u - vmax) / amax + max(cruise, 0.0) / vmax + vmax / amax)
            continue
        peak2 = amax * dist + u * u / 2
        if peak2 >= -tol:
            peak = math.sqrt(max(peak2, 0.0))
            if peak >= max(u, 0.0) - 1e-9 and peak <= vmax:
                best = min(best, (peak - u) / amax + peak / amax)
        cruise = dist - (vmax * vmax - u * u) / (2 * amax) - vmax * vmax / (2 * amax)
        if cruise >= 0.0:
            best = min(best, (vmax - u) / amax + cruise / vmax + vmax / amax)
    assert best < math.inf
    return best


def acceptable_times(q0: float, v0: float, xf: float, vmax: float, amax: float) -> list[float]:
    """The analytic minimum time, plus the pure-stop time when the target lies within
    float32 rounding of the stopping point: there the planner stops in the direction of
    travel instead of braking through by a few nm and returning (which would cost
    2*sqrt(gap/a) more, a discontinuity of the minimum time in the state)."""
    times = [min_time(q0, v0, xf, vmax, amax)]
    gap = (xf - q0) - v0 * abs(v0) / (2 * amax)
    if v0 != 0.0 and abs(gap) <= 8 * EPS32 * (1 + abs(q0) + abs(xf)):
        times.append(abs(v0) / amax)
    return times


def matches(duration: float, times: list[float]) -> bool:
    return any(duration == pytest.approx(t, rel=1e-4, abs=1e-5) for t in times)


def check_samples(
    q: np.ndarray, v: np.ndarray, q0: float, v0: float, vmax: float, amax: float, dt: float
) -> None:
    """Bounds and C1 consistency of a run of samples that starts from (q0, v0)."""
    qs = np.concatenate([[q0], q.astype(np.float64)])
    vs = np.concatenate([[v0], v.astype(np.float64)])
    dv = np.diff(vs)
    dq = np.diff(qs)
    # |a| <= a_max on the samples (float32 rounding allowance).
    assert np.all(np.abs(dv) <= amax * dt * (1 + 1e-4) + 2e-5), np.abs(dv).max() / dt
    # |v| <= v_max, except while braking down from a faster start, which never speeds up.
    vlim = max(vmax, abs(v0)) * (1 + 1e-5) + 1e-6
    assert np.all(np.abs(vs) <= vlim)
    over = np.abs(vs) > vmax * (1 + 1e-5) + 1e-6
    if over.any():
        first_ok = np.argmin(over) if not over.all() else len(over)
        assert not over[first_ok:].any(), "velocity exceeded the limit again after braking"
        assert np.all(np.diff(np.abs(vs[: first_ok + 1])) <= 1e-6)
    # Position is the integral of velocity: the trapezoid rule holds within a*dt^2/2,
    # plus a few float32 ulps of the largest position of the run: each phase is evaluated
    # from its own float32 anchor, so where a long phase hands over to the next (anchored
    # on the target) the sample may step by the rounding of the farthest point of the plan.
    ulps = 8 * EPS32 * float(np.max(np.abs(qs)))
    assert np.all(np.abs(dq - 0.5 * (vs[1:] + vs[:-1]) * dt) <= amax * dt * dt / 2 + 1e-6 + ulps)


states = st.fixed_dictionaries(
    {
        "vmax": st.floats(0.05, 5.0),
        "amax": st.floats(0.2, 50.0),
        "q0": st.floats(-3.0, 3.0),
        # Velocities below 1e-6 * v_max are left out: a plan that short underflows to
        # zero length and the command snaps to rest, which is right but not what the
        # state checks below expect.
        "vfactor": st.one_of(st.just(0.0), st.floats(-2.5, -1e-6), st.floats(1e-6, 2.5)),
        "target": st.one_of(st.floats(-3.0, 3.0), st.just(0.0)),
        "dt": st.sampled_from(DTS),
    }
)


def make(s: dict) -> tuple[Trapezoid, float, float, float, float, float]:
    vmax, amax = f32(s["vmax"]), f32(s["amax"])
    q0, v0 = f32(s["q0"]), f32(s["vfactor"] * s["vmax"])
    target = f32(s["target"])
    t = Trapezoid()
    t.reset(q0, v0)
    t.set_limits(vmax, amax)
    info = t.info()
    assert (info.q, info.v) == (q0, v0)  # neither reset nor set_limits moves the state
    t.set_target(target)
    return t, vmax, amax, q0, v0, target


@CI
@given(states)
@example({"vmax": 1.0, "amax": 1.0, "q0": 1e-9, "vfactor": 0.0, "target": 0.0, "dt": 0.005})
def test_bounds_exact_end_and_optimal_time(s: dict) -> None:
    t, vmax, amax, q0, v0, target = make(s)
    dt = s["dt"]
    times = acceptable_times(q0, v0, target, vmax, amax)
    assert matches(t.duration, times)
    q, v = t.run(dt, 2_000_000)
    assert t.done
    check_samples(q, v, q0, v0, vmax, amax, dt)
    assert q[-1] == target  # exactly, not approximately
    assert v[-1] == 0.0
    # Finishes on the tick that covers the analytic minimum time (within one tick).
    assert any(abs(len(q) - math.ceil(t_min / dt)) <= 1 for t_min in times)


@CI
@given(states)
def test_no_overshoot_when_the_stopping_distance_allows(s: dict) -> None:
    t, _vmax, amax, q0, v0, target = make(s)
    dx = target - q0
    stop = v0 * abs(v0) / (2 * amax)
    q, _ = t.run(s["dt"], 2_000_000)
    qs = q.astype(np.float64)
    if v0 == 0.0 or (math.copysign(1, v0) == math.copysign(1, dx) and abs(stop) <= abs(dx)):
        sgn = 1.0 if dx >= 0 else -1.0
        assert np.all(sgn * (qs - target) <= 1e-6)
    else:
        # Target behind the stopping point: the command turns at (about) that point.
        dt = s["dt"]
        turn = max(qs.max(), q0) if v0 > 0 else min(qs.min(), q0)
        assert turn == pytest.approx(q0 + stop, abs=abs(v0) * dt + amax * dt * dt + 1e-5)


replans = st.lists(
    st.tuples(
        st.integers(0, 120),  # ticks before the next re-plan
        st.floats(-3.0, 3.0),  # new target
        st.one_of(st.none(), st.tuples(st.floats(0.05, 5.0), st.floats(0.2, 50.0))),
    ),
    min_size=1,
    max_size=8,
)


@CI
@given(states, replans)
def test_replans_keep_the_command_c1_and_optimal(s: dict, plan: list) -> None:
    t, vmax, amax, q0, v0, _ = make(s)
    dt = s["dt"]
    prev_q, prev_v = q0, v0
    for ticks, target, limits in plan:
        if ticks:
            q, v = t.run(dt, ticks)
            check_samples(q, v, prev_q, prev_v, vmax, amax, dt)
            prev_q, prev_v = float(q[-1]), float(v[-1])
        if limits is not None:
            vmax, amax = f32(limits[0]), f32(limits[1])
            t.set_limits(vmax, amax)
        t.set_target(f32(target))
        info = t.info()
        assert (info.q, info.v) == (prev_q, prev_v)  # re-planning never moves the command
        assert matches(info.duration, acceptable_times(prev_q, prev_v, f32(target), vmax, amax))
    # Bounds apply from the state of the last re-plan, with the limits then in force.
    q, v = t.run(dt, 2_000_000)
    check_samples(q, v, prev_q, prev_v, vmax, amax, dt)
    assert t.done
    assert q[-1] == f32(plan[-1][1])


@CI
@given(st.floats(0.05, 5.0), st.floats(0.2, 50.0), st.floats(-3.0, 3.0), st.floats(0, 1))
def test_fresh_plan_is_sampled_one_tick_ahead(vmax: float, amax: float, q0: float,
                                              frac: float) -> None:
    t = Trapezoid()
    t.reset(f32(q0), 0.0)
    t.set_limits(f32(vmax), f32(amax))
    t.set_target(f32(q0) + 1.0)
    q, v = t.advance(0.015)
    assert v > 0.0
    assert q > f32(q0) or 0.5 * amax * 0.015**2 < 1e-6 * (1 + abs(q0))
    # A repeated identical target re-plans from the moving state and keeps moving.
    t.set_target(f32(q0) + 1.0)
    q2, v2 = t.advance(0.015)
    assert q2 >= q
    assert v2 >= v - 1e-6


@CI
@given(states)
def test_replanning_every_tick_tracks_the_single_plan(s: dict) -> None:
    """The upstream use: the host streams the same reference and every tick re-plans."""
    t, vmax, amax, q0, v0, target = make(s)
    dt = s["dt"]
    ref, _ = make(s)[0].run(dt, 2_000_000)
    qs, vs = [], []
    while len(qs) < len(ref) + 5:
        t.set_target(target)
        q, v = t.advance(dt)
        qs.append(q)
        vs.append(v)
        if t.done:
            break
    assert t.done
    assert qs[-1] == target
    assert abs(len(qs) - len(ref)) <= 1
    # Each re-plan restarts from a float32-rounded state, so the two runs may drift
    # apart by a few ulps per tick, never more.
    n = min(len(qs), len(ref))
    scale = float(np.max(np.abs(ref))) + abs(q0) + 1.0
    drift = np.abs(np.asarray(qs[:n], np.float64) - ref[:n])
    assert np.all(drift <= 4 * EPS32 * scale * (1 + np.arange(n)))
    check_samples(np.asarray(qs, np.float32), np.asarray(vs, np.float32), q0, v0, vmax, amax,
                  dt)
    # Never a spurious reversal: the velocity changes sign at most once (the planned
    # brake-through), and after the last sign change it points at the target.
    v_arr = np.asarray(vs, np.float64)
    signs = np.sign(v_arr[v_arr != 0.0])
    if v0 != 0.0:
        signs = np.concatenate([[math.copysign(1.0, v0)], signs])
    assert np.count_nonzero(np.diff(signs)) <= 1
    q_arr = np.asarray(qs, np.float64)
    if len(signs):
        final = signs[-1]
        last_flip = np.nonzero(np.sign(v_arr) == -final)[0]
        start = last_flip[-1] + 1 if len(last_flip) else 0
        assert np.all(final * (q_arr[start:] - target) <= 1e-6)


def test_huge_move_runs_to_the_end() -> None:
    t = Trapezoid()
    t.reset(-Trapezoid.MAX_ABS_POSITION, 0.0)
    t.set_limits(20.0, 5.0)
    t.set_target(Trapezoid.MAX_ABS_POSITION)
    expect = min_time(-1e4, 0.0, 1e4, 20.0, 5.0)
    q, v = t.run(0.015, 3_000_000)
    assert t.done
    assert q[-1] == Trapezoid.MAX_ABS_POSITION
    assert abs(len(q) - math.ceil(expect / 0.015)) <= 1
    assert np.max(np.abs(v)) <= 20.0 * (1 + 1e-5)


bad_floats = st.sampled_from([math.nan, math.inf, -math.inf])


@CI
@given(
    st.sampled_from(["v", "a"]),
    st.one_of(
        bad_floats.map(lambda x: (x, Status.NOT_FINITE)),
        st.floats(-1e6, 0.0).map(lambda x: (x, Status.NOT_POSITIVE)),
        st.floats(1.1e6, 1e30).map(lambda x: (x, Status.OUT_OF_RANGE)),
        st.floats(1e-30, 9e-5).map(lambda x: (x, Status.OUT_OF_RANGE)),
    ),
)
def test_set_limits_rejects_bad_input_and_keeps_state(which: str, bad: tuple) -> None:
    value, status = bad
    t = Trapezoid()
    t.set_target(1.0)
    t.advance(0.015)
    before = bytes(t.info())
    args = (value, 4.0) if which == "v" else (1.0, value)
    with pytest.raises(ControlError) as err:
        t.set_limits(*args)
    assert err.value.status == status
    assert err.value.status_name == {
        Status.NOT_FINITE: "NotFinite", Status.NOT_POSITIVE: "NotPositive",
        Status.OUT_OF_RANGE: "OutOfRange",
    }[status]
    assert bytes(t.info()) == before


@CI
@given(
    st.one_of(
        bad_floats.map(lambda x: (x, Status.NOT_FINITE)),
        st.floats(1.0001e4, 1e30).map(lambda x: (x, Status.OUT_OF_RANGE)),
        st.floats(-1e30, -1.0001e4).map(lambda x: (x, Status.OUT_OF_RANGE)),
    ),
    st.booleans(),
)
def test_set_target_and_reset_reject_bad_input_and_keep_state(bad: tuple, use_reset: bool
                                                              ) -> None:
    value, status = bad
    t = Trapezoid()
    t.set_target(0.5)
    t.advance(0.015)
    before = bytes(t.info())
    with pytest.raises(ControlError) as err:
        if use_reset:
            t.reset(value, 0.0)
        else:
            t.set_target(value)
    assert err.value.status == status
    assert bytes(t.info()) == before
    if use_reset:
        with pytest.raises(ControlError) as err2:
            t.reset(0.0, value)
        assert err2.value.status == status
        assert bytes(t.info()) == before



SMALLEST_SUBNORMAL = float(np.finfo(np.float32).smallest_subnormal)
TINY = f32(1e-20)


@CI
@given(
    st.floats(-TINY, TINY, allow_subnormal=True, width=32).filter(bool),
    st.floats(f32(Trapezoid.MIN_VELOCITY), 5.0, width=32),
    st.floats(f32(Trapezoid.MIN_ACCEL), Trapezoid.MAX_ACCEL, width=32),
)
@example(SMALLEST_SUBNORMAL, 1.0, 4.0)
@example(SMALLEST_SUBNORMAL, 1.0, 0.2)
@example(-SMALLEST_SUBNORMAL, 1.0, f32(Trapezoid.MIN_ACCEL))
@example(f32(1e-40), 1.0, Trapezoid.MAX_ACCEL)
@example(f32(1e-30), 0.5, 0.2)
def test_tiny_and_subnormal_moves_plan_like_any_other(target: float, vmax: float,
                                                      amax: float) -> None:
    t = Trapezoid()
    t.set_limits(vmax, amax)
    t.set_target(target)
    # A plan of the analytic length, a triangle from rest (the peak sqrt(a*d) is far below
    # any v_max): the command does not jump at set_target.
    assert not t.done
    assert t.position == 0.0
    assert t.duration == pytest.approx(2.0 * math.sqrt(abs(target) / amax), rel=1e-5)
    assert t.advance(0.015) == (target, 0.0)
    assert t.done
