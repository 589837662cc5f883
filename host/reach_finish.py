"""The end of a reach: the arm's lone servos brought to rest on their targets.

A lone servo (one motor, no counter-drive: the wrist joints) stops where its P slope falls
below the gear train's breakaway friction, several counts short of its target, and its
lightly damped link then coasts on inside the gear gap for a second or two (simulated, left
wrist yaw after a reach: up to 8 counts off when the board reports it settled, then up to
5.5 counts of drift; ~0.3 mm at the tool per count). Its reading is the shaft's (the
encoder sits on the output shaft), within a count. So `finish` waits until those joints are
still, and while the tool (forward kinematics of the readings) is farther than the goal
from the target, moves each lone servo's command by half its remaining error: an integral
action of one step per rest, which creeps the command out until the gear breaks away
(gently, so that the link coasts little past where the gear stops).

Bounded: at most `max_corrections` steps; it stops when the tool error has not improved for
`patience` steps, when no lone joint is more than a count off, or when the joints do not
come to rest (a lone servo hunting across a wide gear gap: nothing to correct). Never
fights a joint: a command stays within the joint's limits and so close to the reading that
the P term asks at most CORRECTION_EFFORT_FRACTION of the joint's stall threshold (the
board's stall watch never trips on a correction).
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from .board import Board
from .units import RAD_PER_COUNT, REVOLUTE

STILL_WINDOW_S = 0.6  # readings over this long: still when its halves' means agree ...
STILL_DRIFT_COUNTS = 0.5  # ... within this (noise-robust: each half is a mean of 20 ticks)
STILL_SPREAD_COUNTS = 1.5  # ... and its quarters' means span at most this (a swing across
# the gear gap; means, not single readings: encoder noise of a count would span ~4 counts)
STILL_TIMEOUT_S = 5.0  # of board time: not still by then, no correction
MAX_CORRECTIONS = 12
PATIENCE = 6  # corrections without a better tool error: stop
# Each correction adds this part of the error: the command creeps out to just beyond the
# breakaway band, so the gear breaks away gently and the link coasts less far past it.
STEP_GAIN = 0.5
MIN_ERROR_COUNTS = 1.0  # a joint closer than this is left alone (the encoder's count)
CORRECTION_EFFORT_FRACTION = 0.8  # of stall_pwm (u_max when the stall watch is off)


@dataclass(frozen=True)
class FinishResult:
    corrections: int  # commands sent
    error_m: float  # the tool's distance from the target at the readings, at the end
    stop: str  # why: "goal", "settled", "no progress", "limit", "not still", "cancelled"
    readings: dict[str, float]  # the board's joints at rest (means over the still window)


def lone_joints(board: Board, joints: Sequence[str]) -> list[str]:
    """The revolute joints among `joints` whose motors do not counter-drive each other
    (and which the board's own PID drives: a P gain to correct through)."""
    out = []
    for name in joints:
        config = board.joint_config(name)
        if board.joint(name).kind == REVOLUTE and not config.counter_drive_enable \
                and config.kp > 0:
            out.append(name)
    return out


def wait_still(board: Board, watched: Sequence[str], *, window_s: float = STILL_WINDOW_S,
               timeout_s: float = STILL_TIMEOUT_S) -> dict[str, float] | None:
    """Every joint of the board, averaged over the newer half of a window in which the
    `watched` joints' trajectories are done, the means of its quarters span at most
    STILL_SPREAD_COUNTS and those of its halves differ by at most STILL_DRIFT_COUNTS; None
    if that does not happen within `timeout_s` of board time."""
    period = board.info.tick_period_s
    size = max(4, round(window_s / period))
    names = [j.name for j in board.info.joints]
    window: deque[dict[str, float]] = deque(maxlen=size)
    count = {j: RAD_PER_COUNT / float(board.joint_config(j).ratio) for j in watched}
    with contextlib.ExitStack() as stack:
        stream = stack.enter_context(board.link.queue("telemetry", maxsize=256))
        if not board.telemetry_divider:
            stack.enter_context(board.telemetry_on(rate_hz=None))  # every tick
        for _ in range(max(size, round(timeout_s / period))):
            states = board.joint_states(board.next_telemetry(stream))
            if any(states[j].moving for j in watched):
                window.clear()
                continue
            window.append({j: states[j].q for j in names})
            if len(window) < size:
                continue
            quarters = _part_means(window, watched, 4)
            if any(max(p[j] for p in quarters) - min(p[j] for p in quarters)
                   > STILL_SPREAD_COUNTS * count[j] for j in watched):
                continue
            older, newer = _part_means(window, names, 2)
            if all(abs(newer[j] - older[j]) <= STILL_DRIFT_COUNTS * count[j] for j in watched):
                return newer
    return None


def _part_means(window: deque[dict[str, float]], names: Sequence[str], parts: int
                ) -> list[dict[str, float]]:  # fmt: skip
    """The mean reading of each joint over each of `parts` equal spans of the window."""
    rows = list(window)
    edges = [round(k * len(rows) / parts) for k in range(parts + 1)]
    return [{j: math.fsum(r[j] for r in rows[a:b]) / (b - a) for j in names}
            for a, b in itertools.pairwise(edges)]


def finish(
    board: Board,
    goals: Mapping[str, float],
    tool_error: Callable[[Mapping[str, float]], float],
    goal_m: float,
    *,
    max_corrections: int = MAX_CORRECTIONS,
    patience: int = PATIENCE,
    cancelled: Callable[[], bool] = lambda: False,
) -> FinishResult:
    """Bring the lone servos among `goals` (board joint: target, rad) to rest on their
    targets, until `tool_error(readings)` (m, from every joint of the board at rest) is at
    most `goal_m`. The board holds the last command sent (a one-shot target); nothing more
    is sent once `cancelled()` (an e-stop)."""
    lone = lone_joints(board, list(goals))
    readings = wait_still(board, lone)
    if readings is None:
        return FinishResult(0, math.nan, "not still", {})
    error = best = tool_error(readings)
    offsets = dict.fromkeys(lone, 0.0)
    corrections = stale = 0
    while True:
        if error <= goal_m:
            return FinishResult(corrections, error, "goal", readings)
        if corrections >= max_corrections:
            return FinishResult(corrections, error, "limit", readings)
        if stale >= patience:
            return FinishResult(corrections, error, "no progress", readings)
        if cancelled():
            return FinishResult(corrections, error, "cancelled", readings)
        commands = _corrected(board, lone, goals, readings, offsets)
        if not commands:
            return FinishResult(corrections, error, "settled", readings)
        board.set_targets(commands)
        corrections += 1
        still = wait_still(board, lone)
        if still is None:
            return FinishResult(corrections, error, "not still", readings)
        readings = still
        error = tool_error(readings)
        stale = 0 if error < best else stale + 1
        best = min(best, error)


def _corrected(board: Board, lone: Sequence[str], goals: Mapping[str, float],
               readings: Mapping[str, float], offsets: dict[str, float]) -> dict[str, float]:
    """The next command of each lone joint still more than a count off (updating its
    offset from the target), within its limits and its effort bound."""
    commands = {}
    for joint in lone:
        config = board.joint_config(joint)
        count = RAD_PER_COUNT / float(config.ratio)
        error = goals[joint] - readings[joint]
        if abs(error) < MIN_ERROR_COUNTS * count:
            continue
        offsets[joint] += STEP_GAIN * error
        effort = config.stall_pwm if config.stall_pwm > 0 else config.u_max
        reach = CORRECTION_EFFORT_FRACTION * effort / float(config.kp)  # rad from the reading
        command = min(max(goals[joint] + offsets[joint], readings[joint] - reach),
                      readings[joint] + reach)
        command = min(max(command, float(config.q_min)), float(config.q_max))
        offsets[joint] = command - goals[joint]  # no wind-up beyond what was sent
        commands[joint] = command
    return commands
