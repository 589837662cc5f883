"""Measurements of the simulated servo that the datasheet and the parameter file predict.

Each function runs the nonlinear plant the way one would test a real servo on a bench.
The tests assert on them; `python -m aharobot.sim.validation` prints them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .params import Sts3215Params, default_params
from .plant import BoardPlant
from .spec import BoardSpec, JointSpec, ServoSpec

SERVO = 1
JOINT = "j"


def single_servo(
    params: Sts3215Params | None = None,
    link_inertia_kg_m2: float = 1e-4,
    link_damping: float | None = None,
) -> BoardPlant:
    """One servo with nominal friction and gap on a shaft of the given inertia."""
    params = params if params is not None else default_params()
    servo = ServoSpec(SERVO, friction_scale=1.0, gap_deg=params.backlash.gap_deg)
    joint = JointSpec(JOINT, (servo,), link_inertia_kg_m2, link_damping_Nm_s_per_rad=link_damping)
    return BoardPlant(BoardSpec("bench", (joint,)), params)


def no_load_speed(params: Sts3215Params | None = None) -> tuple[float, float]:
    """(speed rad/s, current A) after 1.5 s at full PWM with nothing attached."""
    plant = single_servo(params)
    plant.drive_pwm(SERVO, 1000)
    for _ in range(100):
        plant.step(0.015)
    return plant.joint_velocity_rad_s(JOINT), float(plant.readout().current_A[0])


def stall_torque(params: Sts3215Params | None = None, ramp_Nm_per_s: float = 1.0) -> float:
    """Opposing torque (N*m) at which a servo at full PWM comes to a stop, ramped slowly."""
    plant = single_servo(params, 0.005)
    plant.drive_pwm(SERVO, 1000)
    for _ in range(50):
        plant.step(0.01)
    torque = 0.0
    while plant.gear_velocity_rad_s(SERVO) > 0.0 and torque < 10.0:
        torque += ramp_Nm_per_s * 0.001
        plant.set_external_torque(JOINT, -torque)
        plant.step(0.001)
    return torque


def breakaway_pwm(params: Sts3215Params | None = None, ramp_pwm_per_s: float = 20.0) -> float:
    """PWM (servo units) at which a servo at rest first moves, ramped slowly from 0."""
    plant = single_servo(params, 0.035)
    pwm = 0.0
    start = plant.gear_angle_rad(SERVO)
    while plant.gear_angle_rad(SERVO) == start and pwm < 1000:
        pwm += ramp_pwm_per_s * 0.001
        plant.drive_pwm(SERVO, pwm)
        plant.step(0.001)
    return pwm


def counter_driven_breakaway_pwm(
    make_plant: Callable[[], BoardPlant],
    joint: str,
    bias_signs: Sequence[int],
    clamp_pwm: float = 120.0,
    threshold_counts: float = 2.0,
    ramp_pwm_per_tick: float = 0.1,
    tick_s: float = 0.015,
) -> float:
    """u_o (PWM every motor of `joint` adds in the joint's direction) at which the joint,
    its two bias groups pressing against each other with `clamp_pwm` each
    (u_i = m_i (u_o + b_i clamp_pwm), b_i = `bias_signs`, joint frame), first moves
    `threshold_counts` of true shaft angle: the breakaway the counter-driven loop meets,
    which its dither u_s is to stay under. The smaller of the two directions, each from
    a fresh plant. Two counts: the clamp's soft contacts let the shaft creep up to about
    a count well below it; once the gears slide it goes on at once."""
    return min(
        _clamped_ramp(
            make_plant(),
            joint,
            bias_signs,
            d,
            clamp_pwm,
            threshold_counts,
            ramp_pwm_per_tick,
            tick_s,
        )
        for d in (1, -1)
    )


def _clamped_ramp(
    plant: BoardPlant,
    joint: str,
    bias_signs: Sequence[int],
    direction: int,
    clamp_pwm: float,
    threshold_counts: float,
    ramp_pwm_per_tick: float,
    tick_s: float,
) -> float:
    j = plant.joint_index(joint)
    ids = [sid for k, sid in enumerate(plant.servo_ids) if plant.joint_of[k] == j]
    mounts = [float(plant.mount[plant.index(sid)]) for sid in ids]

    def drive(u_o: float, p: float) -> None:
        for sid, m, b in zip(ids, mounts, bias_signs, strict=True):
            plant.drive_pwm(sid, m * (u_o + b * p))
        plant.step(tick_s)

    for k in range(60):
        drive(0.0, clamp_pwm * min(1.0, (k + 1) / 20))
    threshold_rad = threshold_counts / plant.params.encoder.counts_per_rad
    start = plant.joint_angle_rad(joint)
    u = 0.0
    while abs(plant.joint_angle_rad(joint) - start) < threshold_rad:
        u += ramp_pwm_per_tick
        if u > clamp_pwm:
            raise RuntimeError(f"{joint}: no breakaway below the clamp ({clamp_pwm} PWM)")
        drive(direction * u, clamp_pwm)
    return u


@dataclass(frozen=True)
class DeadBand:
    angle_deg: float  # shaft travel between the two tooth faces, elastic twist removed
    encoder_counts: int  # the same travel as the servo's encoder reports it


def dead_band(params: Sts3215Params | None = None, torque_Nm: float = 0.05) -> DeadBand:
    """Push the shaft one way then the other against the gear train held by its friction."""
    params = params if params is not None else default_params()
    plant = single_servo(params, 0.002, link_damping=0.5)  # damped: it creeps into contact
    angles, counts = [], []
    for sign in (1, -1):
        plant.set_external_torque(JOINT, sign * torque_Nm)
        for _ in range(100):
            plant.step(0.01)
        angles.append(plant.joint_angle_rad(JOINT))
        counts.append(plant.encoder_counts(SERVO))
    elastic = 2 * torque_Nm / params.backlash.contact_stiffness_Nm_per_rad
    return DeadBand(math.degrees(angles[0] - angles[1] - elastic), counts[0] - counts[1])


def main() -> None:
    p = default_params()
    speed, current = no_load_speed(p)
    band = dead_band(p)
    rpm = 60 / (2 * math.pi)
    print("STS3215 12 V model, measured on the nonlinear plant (datasheet / configured value):")
    print(f"  no-load speed   {speed * rpm:6.2f} rpm   (45 rpm)")
    print(f"  no-load current {current:6.3f} A     (0.18 A)")
    print(f"  stall torque    {stall_torque(p):6.3f} N*m   (2.94 N*m)")
    static_pwm = p.torque_to_pwm(p.friction.static_Nm)
    print(f"  breakaway PWM   {breakaway_pwm(p):6.1f}       ({static_pwm:.1f} = static friction)")
    print(f"  dead band       {band.angle_deg:6.3f} deg   ({p.backlash.gap_deg} deg)")
    print(f"  dead band       {band.encoder_counts:6d} counts")


if __name__ == "__main__":
    main()
