"""A calibration's result as the TOML file `aha config load` reads, with what was
measured as comments on top."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..config_file import dump_config
from .result import Calibration

if TYPE_CHECKING:
    from aharobot.bench.session import Session


def result_toml(session: Session, result: Calibration) -> str:
    """The proposed joint configuration, with what was measured as comments on top."""
    lines = [f"# Calibration of {result.joint}: steps {', '.join(result.steps_run)}."]
    if session.simulated:
        lines.append("# SIMULATED board.")
    for r in result.motors:
        band = r.dead_band_mean_counts
        lines.append(
            f"# servo {r.servo_id}: mount {r.mount:+d}, offset {r.offset_counts} counts"
            + (f", dead band {band:.1f} counts" if band is not None else "")
        )
    samples = result.breakaway_pwm
    if samples and result.u_s is not None:
        lines.append(
            f"# breakaway (u_o): median {float(np.median(samples)):.1f} PWM of {len(samples)} "
            f"samples (smallest {min(samples):.1f}) -> u_s {result.u_s}"
        )
    if result.u_b is not None:
        trials = ", ".join(f"{u}: {pp:.0f}" for u, pp in result.bias_trials)
        lines.append(f"# bias trials (u_b: limit cycle p-p counts): {trials}")
        lines.append(
            f"# reading noise at rest {result.noise_counts:.2f} counts (sigma): limit cycle "
            f"accepted up to {result.bias_limit_counts:.2f} counts p-p"
        )
        lines.append(
            f"# u_b {result.u_b} (smallest passing {result.u_b_found} + 25 %), "
            f"headroom {result.headroom_pwm} PWM"
        )
    lines += [f"# note: {n}" for n in result.notes]
    text = dump_config(session.board.info, [result.proposed_config()])
    return "\n".join(lines) + "\n" + text
