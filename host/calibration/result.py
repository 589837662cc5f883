"""What a calibration measured, and the JOINT_CONFIG it proposes."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from aharobot.protocol import Message
from aharobot.protocol import messages as m

from ..units import RAD_PER_COUNT


@dataclass
class MotorResult:
    servo_id: int
    mount: int  # proposed m_i
    offset_counts: int  # proposed raw count at joint zero
    dead_band_counts: list[float] = field(default_factory=list)  # every sample

    @property
    def dead_band_mean_counts(self) -> float | None:
        return float(np.mean(self.dead_band_counts)) if self.dead_band_counts else None


@dataclass
class Calibration:
    joint: str
    original: Message  # JOINT_CONFIG before
    motors: list[MotorResult]
    steps_run: list[str] = field(default_factory=list)
    signs_changed: bool = False
    u_s: int | None = None
    u_b: int | None = None
    u_b_found: int | None = None  # smallest bias that removed the limit cycle
    bias_trials: list[tuple[int, float]] = field(default_factory=list)  # (u_b, p-p counts)
    noise_counts: float = 0.0  # the reading's noise at rest, sigma (bias step)
    bias_limit_counts: float | None = None  # the limit cycle the bias step accepted
    headroom_pwm: int | None = None  # u_max - u_b - u_s: what the PID keeps
    breakaway_pwm: list[float] = field(default_factory=list)  # the joint's, in u_o, each sample
    wrap_margin_counts: float | None = None
    notes: list[str] = field(default_factory=list)

    def proposed_config(self) -> Message:
        cfg = self.original
        motors = [
            dataclasses.replace(
                mc,
                mount=m.Sign(r.mount),
                offset=float(np.float32(r.offset_counts * RAD_PER_COUNT)),
            )
            for mc, r in zip(cfg.motors, self.motors, strict=True)
        ]
        changes: dict[str, Any] = {"motors": motors}
        if self.u_s is not None:
            changes["u_s"] = self.u_s
        if self.u_b is not None:
            changes["u_b"] = self.u_b
            changes["counter_drive_enable"] = True
        return dataclasses.replace(cfg, **changes)

    @property
    def breakaway_min_pwm(self) -> float | None:
        return min(self.breakaway_pwm) if self.breakaway_pwm else None

    def summary(self) -> dict[str, Any]:
        return {
            "joint": self.joint,
            "steps": self.steps_run,
            "signs_changed": self.signs_changed,
            "motors": [
                {
                    "servo_id": r.servo_id,
                    "mount": r.mount,
                    "offset_counts": r.offset_counts,
                    "dead_band_counts": r.dead_band_counts,
                    "dead_band_mean_counts": r.dead_band_mean_counts,
                }
                for r in self.motors
            ],
            "breakaway_pwm": self.breakaway_pwm,
            "breakaway_min_pwm": self.breakaway_min_pwm,
            "u_s": self.u_s,
            "u_b": self.u_b,
            "u_b_found": self.u_b_found,
            "bias_trials": self.bias_trials,
            "noise_counts": self.noise_counts,
            "bias_limit_counts": self.bias_limit_counts,
            "headroom_pwm": self.headroom_pwm,
            "wrap_margin_counts": self.wrap_margin_counts,
            "notes": self.notes,
        }


def mounts(result: Calibration) -> list[int]:
    return [r.mount for r in result.motors]
