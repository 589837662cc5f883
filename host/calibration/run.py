"""run_calibration: the steps in order on one joint; the board is put back after."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from aharobot.bench.catalogue import SQUARE_KP

from ..errors import UsageError
from ..units import COUNTS_PER_REV, RAD_PER_COUNT
from .backlash import measure_backlash
from .bias import measure_bias
from .limits import NOISE_REST_TICKS, STEPS, Limits
from .result import Calibration, MotorResult
from .rig import JointRig
from .signs import measure_offsets, measure_signs
from .stiction import measure_stiction

if TYPE_CHECKING:
    from aharobot.bench.session import Session


def run_calibration(
    session: Session,
    joint: str,
    steps: Sequence[str] = STEPS,
    *,
    limits: Limits | None = None,
    zero_here: bool = False,
    square_kp_pwm_per_count: float | None = SQUARE_KP,
    progress: Callable[[str], None] | None = None,
) -> Calibration:
    """Run the steps in order on the joint; the board is left as it was found (torque off,
    configuration restored). Raises CalibrationError when a step stops."""
    unknown = [s for s in steps if s not in STEPS]
    if unknown:
        raise UsageError(f"unknown calibration step(s) {unknown}; steps are {', '.join(STEPS)}")
    limits = limits or Limits()
    rig = JointRig(session, joint, limits, progress)
    board = session.board
    cfg = rig.config
    cpr = cfg.ratio / RAD_PER_COUNT
    result = Calibration(
        joint,
        cfg,
        [
            MotorResult(
                mc.servo_id, int(mc.mount), round(mc.offset / RAD_PER_COUNT) % COUNTS_PER_REV
            )
            for mc in cfg.motors
        ],
    )
    board.disable(joint)
    try:
        with (
            board.link.queue(("telemetry", "log"), maxsize=100000) as stream,
            board.telemetry_on(None),
        ):
            rig.release(stream, 3)
            if "bias" in steps:
                result.noise_counts = rig.rest_noise(stream, NOISE_REST_TICKS)
            for step in STEPS:
                if step not in steps:
                    continue
                if step != "bias":
                    rig.progress(f"{joint}: {step}")
                if step == "signs":
                    measure_signs(rig, stream, result)
                elif step == "offsets":
                    measure_offsets(rig, stream, result, zero_here)
                elif step == "stiction":
                    measure_stiction(rig, stream, result)
                elif step == "backlash":
                    measure_backlash(rig, stream, result)
                if step != "bias":
                    result.steps_run.append(step)
            rig.release(stream, 2)
        if "bias" in steps:
            rig.progress(f"{joint}: bias")
            measure_bias(session, rig, result, square_kp_pwm_per_count)
            result.steps_run.append("bias")
    finally:
        try:
            board.motor_drive(joint, [0] * rig.n, 0.0)
            board.disable(joint)
        finally:
            session.restore()
    lo, hi = cfg.q_min * cpr, cfg.q_max * cpr
    result.wrap_margin_counts = 2048 - max(abs(lo), abs(hi))
    if result.wrap_margin_counts <= 0:
        result.notes.append(
            f"the joint's limits reach {max(abs(lo), abs(hi)):.0f} counts from zero: more than "
            "half "
            "a turn, the measurement wraps; narrow q_min..q_max"
        )
    return result
