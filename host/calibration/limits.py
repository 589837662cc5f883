"""The calibration steps, the bounds of their open-loop drives, and their error."""

from __future__ import annotations

from dataclasses import dataclass

from aharobot.protocol import messages as m

from ..errors import AhaError

STEPS = ("signs", "offsets", "stiction", "backlash", "bias")

# Faults a calibration drive may run with: what it is there to find.
TOLERATED_FAULTS = m.JointFault.ENCODER_DISAGREE | m.JointFault.MOUNT_SIGN
DRIVE_DEADLINE_S = 0.3  # each tick's MOTOR_DRIVE holds this long if the host falls silent

LIMIT_CYCLE_OK_COUNTS = 2.01  # bias: p-p within 2 counts (+ float rounding) is no limit cycle
# bias, on a noisy encoder: the joint's reading wanders by its own noise even with no limit
# cycle, so the limit grows by NOISE_PP_PER_SIGMA times the noise a rest shows (sigma of
# the reading beyond a count's flicker, rig.rest_noise), at most NOISE_ALLOWANCE_MAX_COUNTS:
# a joint without enough bias hunts 10-50 counts, far beyond 2 + 2. On a simulated
# four-encoder joint with 0.9 count of noise per encoder (sigma 0.40 here), pure noise's
# largest p-p over the three judged 27-tick windows is 2.25 counts (median; 3.0 at the 99th
# percentile), within 4.01. A noise-free reading rests still: the limit stays 2.01.
NOISE_PP_PER_SIGMA = 6.0
NOISE_ALLOWANCE_MAX_COUNTS = 2.0
NOISE_REST_TICKS = 60  # torque off, before the steps: the reading's noise
# An encoder resting on a count boundary reads the two counts by turns (variance up to
# 1/4 count^2) with hardly any noise: that much of a resting encoder's variance is no noise.
FLICKER_VARIANCE = 0.25
U_S_OF_BREAKAWAY = 0.88  # stiction: u_s, of the median breakaway sample
GLIDE = 0.9  # backlash: u_o while the shaft moves, of what broke it loose (near sliding)
STALL_TICKS = 20  # backlash: a shaft reading this long unchanged has stopped
# stiction: motion that is the gears sliding (a count can be the soft contacts creeping
# or a reading flipping at a count boundary)
BREAKAWAY_COUNTS = 2.0
TURN_COUNTS = 5.0  # backlash: the joint turns this far between samples


def bias_limit_counts(noise_counts: float) -> float:
    """The bias step's limit cycle bound for a reading with this noise (sigma, counts)."""
    allowance = NOISE_PP_PER_SIGMA * max(0.0, noise_counts)
    return LIMIT_CYCLE_OK_COUNTS + min(NOISE_ALLOWANCE_MAX_COUNTS, allowance)


class CalibrationError(AhaError):
    """A step stopped: fault, time limit, unexpected motion, or a reading that makes no sense."""


@dataclass
class Limits:
    """Bounds of the open-loop steps (PWM in servo units, motion in encoder counts)."""

    # Never above the joint's u_max (the board enforces it too): a high-friction joint's
    # lone motor may need most of it to turn the shaft against the others' gears.
    max_pwm: int = 1000
    sign_travel_counts: int = 48  # shaft motion that decides the signs (> the board's check)
    max_travel_counts: int = 160  # any more during a step is unexpected motion
    ramp_pwm_per_tick: float = 1.0  # stiction ramp
    sign_ramp_pwm_per_tick: float = 2.0
    repeats: int = 3  # stiction samples per motor and direction
    backlash_positions: int = 3  # dead band samples are taken at this many joint angles
