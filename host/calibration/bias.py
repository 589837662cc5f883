"""The bias step: the smallest counter-drive u_b that removes the limit cycle."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from aharobot.bench import experiments

from .limits import CalibrationError, bias_limit_counts
from .result import Calibration
from .rig import JointRig

if TYPE_CHECKING:
    from aharobot.bench.session import Session


def measure_bias(session: Session, rig: JointRig, result: Calibration, kp: float | None) -> None:
    """Closed loop with the signs, offsets and u_s found, on a short square wave: the
    smallest u_b whose limit cycle stays within 2 counts (more by the reading's noise at
    rest, at most 2 more: limits.bias_limit_counts), then 25 % more, re-checked."""
    if rig.n == 1:
        result.notes.append("bias: one motor, no counter-drive")
        return
    board = session.board
    candidate = result.proposed_config()
    cfg = rig.config
    exp = experiments.square(
        amplitude=96.0, period_s=2.0, cycles=2, kp_pwm_per_count=kp, tick_s=board.info.tick_period_s
    )

    def limit_cycle(u_b: int) -> float:
        changes = dict(exp.config)
        changes.update(u_b=u_b, counter_drive_enable=u_b > 0)
        config = dataclasses.replace(candidate, **changes)
        session.configure(rig.joint)  # remember the original for restore()
        board.disable(rig.joint)
        board.set_joint_config(config)
        # A joint driven with wrong configured signs has latched encoder_disagree; these
        # are the signs found.
        board.clear_fault(rig.joint)
        try:
            trace = session.run(rig.joint, exp.offsets)
        finally:
            board.disable(rig.joint)
        pp = float(exp.evaluate(trace)["limit_cycle_pp_max_counts"])
        result.bias_trials.append((u_b, pp))
        rig.progress(f"{rig.joint}: u_b {u_b}: limit cycle {pp:.0f} counts p-p")
        return pp

    limit = bias_limit_counts(result.noise_counts)
    result.bias_limit_counts = limit
    ceiling = cfg.u_max // 2
    ladder = [0, 10, 20, 30, 40, 60, 80, 100, 130, 160, 200, 250, 300, 400]
    found = None
    for u_b in (b for b in ladder if b <= ceiling):
        if limit_cycle(u_b) <= limit:
            found = u_b
            break
    if found is None:
        raise CalibrationError(
            f"{rig.joint}: no bias up to {ceiling} PWM kept the limit cycle within "
            f"{limit:.2f} counts ({result.bias_trials})"
        )
    proposed = min(math.ceil(max(found, 10) * 1.25), ceiling)
    if limit_cycle(proposed) > limit:
        raise CalibrationError(
            f"{rig.joint}: u_b {proposed} failed the re-check (limit {limit:.2f} counts; "
            f"{result.bias_trials})"
        )
    result.u_b_found = found
    result.u_b = proposed
    result.headroom_pwm = int(cfg.u_max - proposed - (result.u_s or candidate.u_s))
    if result.headroom_pwm < cfg.u_max // 2:
        result.notes.append(
            f"bias: only {result.headroom_pwm} PWM of u_max {cfg.u_max} left for the PID after "
            "u_b and u_s"
        )
