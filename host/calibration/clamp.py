"""The two bias groups clamping the shaft between them: no play to cross, no bounce."""

from __future__ import annotations

from typing import Any

import numpy as np

from .limits import CalibrationError
from .result import Calibration, mounts
from .rig import JointRig

STIFFEN = 1.5  # the clamp level's step when a turn needs more than it holds


def joint_bias(rig: JointRig) -> list[int]:
    """Joint-frame sign b_i of each motor's counter-drive share, as configured: the side
    of the shaft its bias group presses from."""
    return [int(mc.bias) for mc in rig.config.motors]


def bias_signs(rig: JointRig, result: Calibration) -> list[int]:
    """Servo-frame sign of each motor's counter-drive share: m_i * b_i."""
    return [r.mount * b for r, b in zip(result.motors, joint_bias(rig), strict=True)]


class Clamp:
    """The two bias groups press the shaft between them (u_k = m_k u_o + m_k b_k P_k, P
    ramped in over 20 ticks), so no gear has play to cross and the shaft cannot coast
    or bounce; drive(u_o) turns the clamped shaft, release() ramps P out and lets go.
    With `held` one motor is left out of the clamp and holds its gear still (PWM `hold`
    against the direction `against`); the smaller group presses harder so the two
    groups still balance."""

    def __init__(
        self,
        rig: JointRig,
        stream: Any,
        result: Calibration,
        held: int | None = None,
        hold: float = 0.0,
        against: int = 1,
    ) -> None:
        self.rig, self.stream = rig, stream
        self.mounts = mounts(result)
        self.signs = bias_signs(rig, result)
        self.held, self.hold = held, hold
        self.level = min(120.0, 0.5 * rig.max_pwm)
        members = [k for k in range(rig.n) if k != held]
        side = joint_bias(rig)
        groups = {g: sum(1 for k in members if side[k] == g) for g in (1, -1)}
        larger = max(groups.values())
        self.share = [larger / groups[side[k]] if k != held else 0.0 for k in range(rig.n)]
        for k in range(20):
            self.drive(0.0, against, self.level * (k + 1) / 20)
        for _ in range(10):
            self.drive(0.0, against)

    @staticmethod
    def possible(rig: JointRig, held: int | None = None) -> bool:
        """Both bias groups keep a motor."""
        side = joint_bias(rig)
        return {side[k] for k in range(rig.n) if k != held} == {1, -1}

    def drive(self, u_o: float, against: int = 1, p: float | None = None) -> None:
        p = self.level if p is None else p
        pwm = [
            mk * u_o + sk * p * share
            for mk, sk, share in zip(self.mounts, self.signs, self.share, strict=True)
        ]
        if self.held is not None:
            pwm[self.held] = -self.mounts[self.held] * against * self.hold
        self.rig.drive(self.stream, pwm)

    def turn(self, direction: int, counts: float, travel_from: np.ndarray, what: str) -> float:
        """Ramp u_o until the clamped shaft has moved `counts` in `direction`; returns
        u_o then. Near the clamp level (the groups would let go) the clamp presses harder
        (stiffen), up to what keeps every motor within max_pwm; raises beyond that and on
        more travel from `travel_from` than the limits allow."""
        rig = self.rig
        origin = rig.raw()
        u = 0.0
        while direction * rig.shaft(self.mounts, origin) < counts:
            u += 0.5 * rig.limits.ramp_pwm_per_tick
            if u > self.level - 10 and not self.stiffen(direction * (u - 1.0)):
                raise CalibrationError(f"{rig.joint}: no breakaway below u_o {u:.0f} PWM ({what})")
            self.drive(direction * u)
            rig.check_travel(travel_from, what)
        return u

    def top_level(self) -> float:
        """The highest clamp level: a motor's PWM is at most u_o + share * P, and u_o stays
        below P, so every motor stays within max_pwm."""
        return self.rig.max_pwm / (1.0 + max(self.share))

    def stiffen(self, u_o: float, against: int = 1) -> bool:
        """Press STIFFEN times harder (at most top_level), ramped in over 10 ticks at u_o, so
        that a high-friction joint can be turned without the groups letting go; False when
        the level is already at the top."""
        new = min(STIFFEN * self.level, self.top_level())
        if new <= self.level + 1.0:
            return False
        old = self.level
        for k in range(10):
            self.drive(u_o, against, old + (new - old) * (k + 1) / 10)
        self.level = new
        return True

    def release(self, against: int = 1, torque_off: bool = True) -> None:
        for k in range(20):
            self.drive(0.0, against, self.level * (19 - k) / 20)
        if torque_off:
            self.rig.release(self.stream, 3)
