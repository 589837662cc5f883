"""Closed-form inverse kinematics of an arm built as lift + SCARA pair + spherical wrist.

The solver reads its geometry from the arm's chain (robot description) and checks the
structure it relies on: a lift along base z, shoulder and elbow axes parallel to it, and
three wrist axes through one point. Per pose it finds up to four solutions (elbow left or
right of the shoulder-wrist line, times the two wrist solutions), keeps those within the
joint limits and returns the one nearest the current joint state. A pose no solution
reaches raises `Unreachable` with the first reason met: the lift's range, the arm's reach,
the wrist, or a joint limit.

Every step is vectorised over a batch of poses (`solve_many`); `solve` is a batch of one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ..errors import UsageError
from .description import Chain, DescriptionError
from .transforms import TWO_PI, Array, axis_rotations, inverse, skew

PARALLEL_TOL = 1e-6  # |sin| between axes taken as parallel (the description's pi is 3.1416)
REACH_TOL = 1e-9  # m: a wrist point this far beyond the reach counts as on its edge
SINGULAR_TOL = 1e-9  # |projection| below which a wrist axis pair is aligned (yaw + roll coupled)
ARM_JOINTS = 6  # lift, shoulder, elbow, three wrist joints
Z_AXIS = np.array([0.0, 0.0, 1.0])


class Reason(IntEnum):
    """Why a pose has no solution, in the order the solver checks."""

    OK = 0
    LIFT_RANGE = 1
    BEYOND_REACH = 2
    INSIDE_REACH = 3
    WRIST = 4
    JOINT_LIMIT = 5


class Unreachable(UsageError):
    """A pose the arm cannot take; `reason` is a `Reason`, str() one line for the user."""

    def __init__(self, reason: Reason, text: str):
        self.reason = reason
        super().__init__(text)


@dataclass(frozen=True)
class Solutions:
    """Closed-form results for N poses: every candidate and the chosen one."""

    candidates: Array  # (N, 4, 6): elbow branch x wrist branch
    feasible: Array  # (N, 4) bool: within every joint limit
    q: Array  # (N, 6): the feasible candidate nearest the current state (NaN where none)
    reason: Array  # (N,) Reason values
    lift_needed: Array  # (N,) m
    wrist_distance: Array  # (N,) m: wrist point from the shoulder axis

    @property
    def ok(self) -> Array:
        return self.reason == Reason.OK


def _unit(v: Array) -> Array:
    return v / np.linalg.norm(v)


def _parallel(a: Array, b: Array) -> bool:
    return bool(np.linalg.norm(np.cross(a, b)) < PARALLEL_TOL)


def _angle_about(axis: Array, axis_cross: Array, start: Array, end: Array) -> Array:
    """Angle (rad) turning `start` to `end` about the unit `axis` (rows are batches;
    `axis_cross` = skew(axis)): the sine is axis . (start x end), the cosine the dot product
    of their parts normal to the axis."""
    sine = (end * (start @ axis_cross.T)).sum(axis=-1)
    cosine = (start * end).sum(axis=-1) - (start @ axis) * (end @ axis)
    return np.arctan2(sine, cosine)


class ArmSolver:
    """Closed-form IK for one arm's chain and tool point (see the module's docstring)."""

    def __init__(self, chain: Chain, tool: str | None = None):
        self.chain = chain
        self.tool_name = tool or chain.default_tool
        self.tool = chain.tool(tool)
        self.tool_inverse = inverse(self.tool)
        self.lower = chain.lower
        self.upper = chain.upper
        self.revolute = np.array([j.revolute for j in chain.joints])
        self._read_structure(chain)

    def _fail(self, reason: str) -> DescriptionError:
        return DescriptionError(
            "description", None, f"arms.{self.chain.name}", f"closed-form IK: {reason}"
        )

    def _read_structure(self, chain: Chain) -> None:
        kinds = [j.kind for j in chain.joints]
        if kinds != ["prismatic"] + ["revolute"] * 5:
            raise self._fail("needs a lift then five revolute joints, got " + ", ".join(kinds))
        lift, shoulder, elbow, wrist1, wrist2, wrist3 = chain.joints
        z = np.array([0.0, 0.0, 1.0])
        r0 = lift.origin[:3, :3]
        lift_axis = r0 @ lift.axis
        if not _parallel(lift_axis, z):
            raise self._fail("the lift must move along base z")
        self.lift_sign = float(np.sign(lift_axis[2]))
        a1 = r0 @ shoulder.origin[:3, :3]  # shoulder frame in the base at q = 0
        w1 = a1 @ shoulder.axis
        w2 = a1 @ elbow.origin[:3, :3] @ elbow.axis
        if not (_parallel(w1, z) and _parallel(w2, z)):
            raise self._fail("the shoulder and elbow axes must be parallel to the lift")
        if (
            np.linalg.norm(wrist2.origin[:3, 3]) > 1e-12
            or np.linalg.norm(wrist3.origin[:3, 3]) > 1e-12
        ):
            raise self._fail("the three wrist axes must meet in one point (a spherical wrist)")
        self.sign1 = float(np.sign(w1[2]))
        self.sign2 = float(np.sign(w2[2]))
        # Shoulder point at lift 0, then the upper arm and forearm vectors at zero.
        self.shoulder0 = lift.origin[:3, 3] + r0 @ shoulder.origin[:3, 3]
        u1 = a1 @ elbow.origin[:3, 3]
        u2 = a1 @ elbow.origin[:3, :3] @ wrist1.origin[:3, 3]
        self.length1 = float(np.hypot(*u1[:2]))
        self.length2 = float(np.hypot(*u2[:2]))
        if self.length1 < 1e-6 or self.length2 < 1e-6:
            raise self._fail("the upper arm and the forearm need a length across the axes")
        self.offset1 = math.atan2(u1[1], u1[0])
        self.offset2 = math.atan2(u2[1], u2[0])
        self.wrist_height0 = float(self.shoulder0[2] + u1[2] + u2[2])
        self.reach_max = self.length1 + self.length2
        self.reach_min = abs(self.length1 - self.length2)
        # Wrist frame at q_yaw = 0 relative to the elbow's turn: K; its three axes.
        self.k_wrist = a1 @ elbow.origin[:3, :3] @ wrist1.origin[:3, :3]
        m4, m5 = wrist2.origin[:3, :3], wrist3.origin[:3, :3]
        self.a3 = _unit(wrist1.axis)
        self.b4 = _unit(m4 @ wrist2.axis)
        self.b5 = _unit(m4 @ m5 @ wrist3.axis)
        self.c_wrist = m4 @ m5
        if _parallel(self.a3, self.b4) or _parallel(self.b4, self.b5):
            raise self._fail("neighbouring wrist axes must not be parallel")
        self.a3_cross, self.b4_cross, self.b5_cross = skew(self.a3), skew(self.b4), skew(self.b5)
        self.k34 = float(self.a3 @ self.b4)
        self.n34 = np.cross(self.a3, self.b4)
        self.b45 = float(self.b4 @ self.b5)
        helper = np.eye(3)[np.argmin(np.abs(self.b5))]
        self.x5 = _unit(np.cross(self.b5, helper))  # a unit vector normal to the roll axis

    # -- the solution -----------------------------------------------------------------
    def solve_many(self, targets: Array, current: Array | None = None) -> Solutions:
        """Closed-form solutions of N tool poses (N, 4, 4); `current` (6,) or (N, 6) picks
        the branch (default: the zero pose) and the split of yaw and roll at the wrist's
        singularity."""
        targets = np.asarray(targets, dtype=float).reshape(-1, 4, 4)
        n = targets.shape[0]
        cur = (
            np.zeros((n, ARM_JOINTS))
            if current is None
            else np.broadcast_to(np.asarray(current, dtype=float), (n, ARM_JOINTS))
        )
        wrist = targets @ self.tool_inverse  # the last wrist frame
        centre = wrist[:, :3, 3]
        lift = self.lift_sign * (centre[:, 2] - self.wrist_height0)
        planar = centre[:, :2] - self.shoulder0[:2]
        distance = np.hypot(planar[:, 0], planar[:, 1])
        l1, l2 = self.length1, self.length2
        cos_gamma = (distance**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
        edge = REACH_TOL * (distance + l1 + l2) / (l1 * l2)
        beyond = cos_gamma > 1.0 + edge
        inside = cos_gamma < -1.0 - edge
        gamma = np.arccos(np.clip(cos_gamma, -1.0, 1.0))

        # Both elbow branches (+-gamma) of every pose, then both wrist solutions of each:
        # candidate 2 * branch + flip, all in one pass of array operations.
        g = np.stack([gamma, -gamma], axis=1)
        heading = np.arctan2(planar[:, 1], planar[:, 0])[:, None]
        theta1 = heading - np.arctan2(l2 * np.sin(g), l1 + l2 * np.cos(g)) - self.offset1
        theta2 = g - self.offset2 + self.offset1
        forearm = axis_rotations(Z_AXIS, (theta1 + theta2).ravel()) @ self.k_wrist
        local = np.swapaxes(forearm, 1, 2) @ np.repeat(wrist[:, :3, :3], 2, axis=0)
        local = np.repeat(local @ self.c_wrist.T, 2, axis=0)
        signs = np.tile([1.0, -1.0], 2 * n)
        q_wrist, wrist_bad = self._wrist(local, signs, np.repeat(cur[:, 3], 4))
        candidates = np.empty((n, 4, ARM_JOINTS))
        candidates[:, :, 0] = lift[:, None]
        candidates[:, :, 1] = self.sign1 * np.repeat(theta1, 2, axis=1)
        candidates[:, :, 2] = self.sign2 * np.repeat(theta2, 2, axis=1)
        candidates[:, :, 3:] = q_wrist.reshape(n, 4, 3)
        wrist_bad = wrist_bad.reshape(n, 4)  # no wrist angles make that orientation
        candidates = self._nearest_alias(candidates, cur)
        candidates[wrist_bad] = np.nan
        feasible = np.all(
            (candidates >= self.lower - 1e-12) & (candidates <= self.upper + 1e-12), axis=2
        ) & ~np.isnan(candidates).any(axis=2)
        cost = np.where(feasible, np.sum((candidates - cur[:, None, :]) ** 2, axis=2), np.inf)
        best = np.argmin(cost, axis=1)
        # within the limits up to rounding: put exactly inside them
        chosen = np.clip(candidates[np.arange(n), best], self.lower, self.upper)
        reason = np.full(n, Reason.OK, dtype=int)
        reason[~feasible.any(axis=1)] = Reason.JOINT_LIMIT
        reason[wrist_bad.all(axis=1)] = Reason.WRIST
        reason[inside] = Reason.INSIDE_REACH
        reason[beyond] = Reason.BEYOND_REACH
        reason[(lift < self.lower[0] - 1e-12) | (lift > self.upper[0] + 1e-12)] = Reason.LIFT_RANGE
        chosen[reason != Reason.OK] = np.nan
        return Solutions(candidates, feasible, chosen, reason, lift, distance)

    def _wrist(self, local: Array, sign: Array, yaw_now: Array) -> tuple[Array, Array]:
        """Wrist angles with Rot(a3, q3) Rot(b4, q4) Rot(b5, q5) = local (Paden-Kahan: the
        roll axis' image fixes yaw and pitch, the remainder gives roll)."""
        v = local @ self.b5
        av = v @ self.a3
        denom = 1.0 - self.k34**2
        alpha = (av - self.k34 * self.b45) / denom
        beta = (self.b45 - self.k34 * av) / denom
        rest = (1.0 - alpha**2 - beta**2 - 2.0 * alpha * beta * self.k34) / (self.n34 @ self.n34)
        bad = rest < -1e-9
        gamma = sign * np.sqrt(np.clip(rest, 0.0, None))
        c = alpha[:, None] * self.a3 + beta[:, None] * self.b4 + gamma[:, None] * self.n34
        q4 = _angle_about(self.b4, self.b4_cross, np.broadcast_to(self.b5, c.shape), c)
        c_perp = c - (c @ self.a3)[:, None] * self.a3
        singular = np.linalg.norm(c_perp, axis=1) < SINGULAR_TOL
        q3 = np.where(singular, yaw_now, _angle_about(self.a3, self.a3_cross, c, v))
        remainder = (
            np.swapaxes(axis_rotations(self.b4, q4), 1, 2)
            @ np.swapaxes(axis_rotations(self.a3, q3), 1, 2)
            @ local
        )
        q5 = _angle_about(
            self.b5, self.b5_cross, np.broadcast_to(self.x5, c.shape), remainder @ self.x5
        )
        return np.stack([q3, q4, q5], axis=1), bad

    def _nearest_alias(self, candidates: Array, current: Array) -> Array:
        """Each revolute value moved by whole turns to the alias nearest the current state,
        preferring one within the limits."""
        cur = current[:, None, :]
        near = candidates + TWO_PI * np.rint((cur - candidates) / TWO_PI)
        best = np.where(self.revolute, near, candidates)
        for turn in (0.0, TWO_PI, -TWO_PI):
            trial = np.where(self.revolute, near + turn, candidates)
            inside_now = (best >= self.lower) & (best <= self.upper)
            inside_trial = (trial >= self.lower) & (trial <= self.upper)
            best = np.where(~inside_now & inside_trial, trial, best)
        return best

    def solve(self, target: Array, current: Array | None = None) -> Array:
        """Joint values (6,) of one tool pose (4x4), nearest `current`; `Unreachable` if none."""
        result = self.solve_many(np.asarray(target, dtype=float)[None], current)
        if result.reason[0] != Reason.OK:
            raise Unreachable(Reason(int(result.reason[0])), self.explain(result, 0))
        return result.q[0]

    def explain(self, result: Solutions, index: int) -> str:
        """One line: why pose `index` of `result` has no solution."""
        reason = Reason(int(result.reason[index]))
        lift = self.chain.joints[0]
        if reason == Reason.LIFT_RANGE:
            return (
                f"needs the lift at {result.lift_needed[index]:.3f} m, beyond its range "
                f"{lift.lower:g}..{lift.upper:g} m"
            )
        distance = 1000.0 * result.wrist_distance[index]
        if reason == Reason.BEYOND_REACH:
            return (
                f"the wrist point is {distance:.1f} mm from the shoulder axis, beyond the arm's "
                f"reach of {1000.0 * self.reach_max:.1f} mm"
            )
        if reason == Reason.INSIDE_REACH:
            return (
                f"the wrist point is {distance:.1f} mm from the shoulder axis, closer than the "
                f"folded arm's {1000.0 * self.reach_min:.1f} mm"
            )
        if reason == Reason.WRIST:
            return "the wrist cannot turn the tool to that orientation"
        if reason == Reason.JOINT_LIMIT:
            return self._limit_text(result.candidates[index])
        return "reachable"

    def _limit_text(self, candidates: Array) -> str:
        """The candidate closest to its limits, and the joint it needs beyond them."""
        over = np.maximum(self.lower - candidates, candidates - self.upper)
        over = np.where(np.isnan(over), np.inf, over)
        pick = int(np.argmin(over.max(axis=1)))
        joint_index = int(np.argmax(over[pick]))
        joint = self.chain.joints[joint_index]
        value = candidates[pick, joint_index]
        if joint.revolute:
            need = f"{math.degrees(value):.1f} deg"
            span = f"{math.degrees(joint.lower):.1f}..{math.degrees(joint.upper):.1f} deg"
        else:
            need, span = f"{value:.3f} m", f"{joint.lower:g}..{joint.upper:g} m"
        return (
            f"every solution is beyond a joint limit: the nearest needs {joint.name} at {need} "
            f"(limits {span})"
        )
