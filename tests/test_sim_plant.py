"""The nonlinear plant against the datasheet, the configured parameters and its linear model."""

import math

import control as ct
import numpy as np
import pytest
from aharobot.sim import validation
from aharobot.sim.linear import (
    counts_per_tick_model,
    joint_state_space,
    rigid_joint_tf,
    servo_speed_tf,
)
from aharobot.sim.params import default_params, load_params
from aharobot.sim.plant import BoardPlant
from aharobot.sim.spec import (
    BoardSpec,
    JointSpec,
    ServoSpec,
    arm_board_spec,
    counter_driven_joint,
    head_board_spec,
    load_board_spec,
)

RPM = 2 * math.pi / 60
STALL_TORQUE_NM = 2.94  # datasheet, 12 V
NO_LOAD_SPEED = 45 * RPM  # datasheet, 12 V


def one_servo(link_inertia=1e-4, params=None):
    return validation.single_servo(params, link_inertia)


def test_no_load_speed_and_current_match_the_datasheet():
    speed, current = validation.no_load_speed()
    assert speed == pytest.approx(NO_LOAD_SPEED, rel=0.10)
    assert current == pytest.approx(0.18, rel=0.15)


def test_stall_torque_matches_the_datasheet():
    """An opposing torque ramped slowly stops the output where it equals the stall torque."""
    assert validation.stall_torque() == pytest.approx(STALL_TORQUE_NM, rel=0.10)


def test_breakaway_pwm_matches_the_configured_static_friction():
    params = default_params()
    configured_pwm = params.torque_to_pwm(params.friction.static_Nm)
    assert validation.breakaway_pwm() == pytest.approx(configured_pwm, rel=0.10)
    # The figure follows the parameter file, not a constant of the model.
    stiffer = load_params(overrides={"friction": {"static_Nm": 2 * params.friction.static_Nm}})
    assert validation.breakaway_pwm(stiffer) == pytest.approx(2 * configured_pwm, rel=0.10)


def test_no_motion_under_a_pwm_below_breakaway():
    params = default_params()
    plant = one_servo(0.035)
    plant.drive_pwm(1, 0.9 * params.torque_to_pwm(params.friction.static_Nm))
    angle, count = plant.gear_angle_rad(1), plant.encoder_counts(1)
    for _ in range(200):
        plant.step(0.01)
        assert plant.gear_velocity_rad_s(1) == 0.0  # stuck exactly: no creep, no chatter
    assert plant.gear_angle_rad(1) == angle
    assert plant.encoder_counts(1) == count


@pytest.mark.parametrize("gap_deg", [0.95, 0.5])
def test_backlash_dead_band_is_as_configured(gap_deg):
    band = validation.dead_band(load_params(overrides={"backlash": {"gap_deg": gap_deg}}))
    assert band.angle_deg == pytest.approx(gap_deg, rel=0.02)
    assert abs(band.encoder_counts - gap_deg / 360 * 4096) <= 1.5


def test_servo_gaps_and_friction_spread_around_the_configured_values():
    plant = BoardPlant(arm_board_spec(seed=3))
    gaps = np.degrees(plant.gap_rad)
    assert np.all(np.abs(gaps - 0.95) <= 0.05 + 1e-12)
    assert len(set(np.round(gaps, 9))) == len(gaps)  # no two servos alike
    assert np.all(np.abs(plant.friction_scale - 1.0) <= 0.10 + 1e-12)


def closed_loop_step(substep_s, ticks=100, target_counts=200.0, bias=150.0):
    """Upstream-style P loop at 66.7 Hz on a counter-driven 4-servo joint, plant API only."""
    spec = BoardSpec("elbow", (counter_driven_joint("elbow", (8, 9, 10, 11), 0.035),))
    plant = BoardPlant(spec, substep_s=substep_s)
    mounts = {8: 1, 9: -1, 10: 1, 11: -1}
    bias_sign = {8: 1, 9: -1, 10: 1, 11: -1}
    trace = []
    for _ in range(ticks):
        position = np.mean([mounts[s] * (plant.encoder_counts(s) - 2048) for s in mounts])
        error = target_counts - position
        u = 30 * error if abs(error) <= 2 else math.copysign(60 + 10 * (abs(error) - 2), error)
        for s in mounts:
            plant.drive_pwm(s, mounts[s] * float(np.clip(u + bias_sign[s] * bias, -800, 800)))
        plant.step(0.015)
        trace.append(plant.joint_angle_rad("elbow") * 4096 / (2 * math.pi))
    return np.array(trace)


def test_halving_the_substep_does_not_change_a_step_response():
    coarse = closed_loop_step(0.00025)
    fine = closed_loop_step(0.000125)
    assert np.max(np.abs(coarse - fine)) < 0.02 * 200  # within 2 % of the step, all along
    assert abs(coarse[-1] - fine[-1]) < 1.0  # same final count
    assert abs(coarse[-1] - 200) < 3  # and it did get there


def test_halving_the_substep_open_loop_with_backlash_and_friction():
    traces = []
    for h in (0.00025, 0.000125):
        spec = BoardSpec("pair", (counter_driven_joint("j", (1, 2), 0.035),))
        plant = BoardPlant(spec, substep_s=h)
        angles = []
        for k in range(60):
            pwm = 400 if k < 20 else (-300 if k < 40 else 0)
            plant.drive_pwm(1, pwm)
            plant.drive_pwm(2, -pwm)
            plant.step(0.015)
            angles.append(plant.joint_angle_rad("j"))
        traces.append(np.array(angles))
    travel = np.ptp(traces[0])
    assert travel > 0.1
    assert np.max(np.abs(traces[0] - traces[1])) < 0.01 * travel


def frictionless(**extra):
    overrides = {
        "friction": {"static_Nm": 0.0, "coulomb_Nm": 0.0},
        "backlash": {"gap_deg": 0.0, "gap_spread_deg": 0.0},
    }
    overrides.update(extra)
    return load_params(overrides=overrides)


@pytest.mark.parametrize("inductance", [0.0, 2e-3])
def test_nonlinear_loop_agrees_with_the_python_control_model_in_its_linear_regime(inductance):
    params = frictionless(motor={"inductance_H": inductance})
    spec = BoardSpec(
        "pair",
        (
            JointSpec(
                "j", (ServoSpec(1, friction_scale=1.0), ServoSpec(2, friction_scale=1.0)), 0.035
            ),
        ),
    )
    plant = BoardPlant(spec, params)
    plant.drive_pwm(1, 300)
    plant.drive_pwm(2, 300)
    t = np.arange(1, 201) * 0.002
    simulated = []
    for _ in t:
        plant.step(0.002)
        simulated.append(plant.joint_angle_rad("j"))
    model = joint_state_space(params, 2, 0.035)
    response = ct.forced_response(
        model,
        np.concatenate([[0.0], t]),
        np.vstack([np.full(len(t) + 1, 300.0), np.zeros(len(t) + 1)]),
    )
    expected = response.outputs[0][1:]
    assert np.max(np.abs(np.array(simulated) - expected)) < 0.01 * np.max(np.abs(expected))


def test_linear_models_for_analysis():
    p = default_params()
    speed = servo_speed_tf(p)
    assert ct.dcgain(speed) * 1000 == pytest.approx(
        p.torque_per_pwm_Nm()
        * 1000
        / (p.electrical_damping_Nm_s_per_rad + p.friction.viscous_Nm_s_per_rad),
        rel=1e-9,
    )
    # Mechanical time constant of the unloaded servo: J_gear / damping, ~23 ms.
    (pole,) = speed.poles()
    assert -1 / pole.real == pytest.approx(
        p.gear_inertia_kg_m2 / (p.electrical_damping_Nm_s_per_rad + p.friction.viscous_Nm_s_per_rad)
    )
    rigid = rigid_joint_tf(p, 4, 0.035)
    assert any(abs(x) < 1e-12 for x in rigid.poles())  # an integrator: PWM -> angle
    # The upstream far-from-target gain (10 PWM/count) has positive margins at 66.7 Hz.
    loop = 10.0 * counts_per_tick_model(p, 4, 0.035, 0.015)
    gain_margin, phase_margin, *_ = ct.margin(loop)
    assert gain_margin > 1.0 and phase_margin > 0.0
    flexible = joint_state_space(p, 4, 0.035)
    assert np.all(flexible.poles().real <= 1e-9)
    assert ct.sample_system(flexible, 0.015).dt == 0.015


def test_encoder_quantises_wraps_and_follows_the_mount_direction():
    spec = BoardSpec(
        "b",
        (
            JointSpec(
                "j", (ServoSpec(1, mount=1), ServoSpec(2, mount=-1, encoder_zero_counts=100)), 0.01
            ),
        ),
    )
    plant = BoardPlant(spec)
    count = 2 * math.pi / 4096
    plant.set_joint_angle("j", 10.5 * count)
    assert (plant.encoder_counts(1), plant.encoder_counts(2)) == (2058, 89)
    plant.set_joint_angle("j", 2048.5 * count)  # half a turn: servo 1 wraps past 4095
    assert plant.encoder_counts(1) == 0
    assert plant.encoder_counts(2) == (100 - 2049) % 4096


def test_encoder_noise_option():
    plant = BoardPlant(
        BoardSpec("b", (JointSpec("j", (ServoSpec(1),), 0.01),)),
        load_params(overrides={"encoder": {"noise_counts": 2.0}}),
    )
    samples = []
    for _ in range(400):
        plant.step(0.001)
        samples.append(plant.encoder_counts(1))
    assert 1.5 < np.std(samples) < 2.6
    assert abs(np.mean(samples) - 2048) < 0.8


def test_gear_train_encoder_option_reads_each_servos_own_gear():
    params = load_params(overrides={"encoder": {"reads": "gear_train"}})
    plant = BoardPlant(BoardSpec("b", (counter_driven_joint("j", (1, 2), 0.035),)), params)
    plant.drive_pwm(1, 150)  # counter-drive: the gears press on opposite tooth faces
    plant.drive_pwm(2, 150)  # servo 2 is mounted the other way: joint frame -150
    for _ in range(50):
        plant.step(0.01)
    joint_frame = [plant.encoder_counts(1) - 2048, -(plant.encoder_counts(2) - 2048)]
    assert joint_frame[0] - joint_frame[1] >= 9  # about one gap (~11 counts) apart


def test_counter_drive_preload_closes_both_gaps_and_holds_the_joint():
    plant = BoardPlant(BoardSpec("b", (counter_driven_joint("j", (1, 2, 3, 4), 0.035),)))
    for sid, sign in zip((1, 2, 3, 4), (1, 1, -1, -1), strict=True):
        mount = 1 if sid % 2 else -1
        plant.drive_pwm(sid, mount * sign * 150)
    for _ in range(60):
        plant.step(0.01)
    half_gaps = plant.gap_rad / 2
    twists = np.array([plant.contact_twist_rad(s) for s in (1, 2, 3, 4)])
    assert np.all(twists[:2] > half_gaps[:2]) and np.all(twists[2:] < -half_gaps[2:])
    assert abs(plant.joint_velocity_rad_s("j")) < 1e-6


def test_counter_driven_breakaway_lies_near_the_servos_static_friction_and_scales_with_it():
    def breakaway(friction_scale):
        params = default_params()
        if friction_scale != 1.0:
            fr = params.friction
            params = params.with_overrides(
                {
                    "friction": {
                        "static_Nm": fr.static_Nm * friction_scale,
                        "coulomb_Nm": fr.coulomb_Nm * friction_scale,
                    }
                }
            )
        spec = BoardSpec("b", (counter_driven_joint("j", (1, 2, 3, 4), 0.035),))
        found = validation.counter_driven_breakaway_pwm(
            lambda: BoardPlant(spec, params), "j", (1, -1, 1, -1)
        )
        plant = BoardPlant(spec, params)
        static = [params.torque_to_pwm(params.friction.static_Nm * s) for s in plant.friction_scale]
        return found, float(np.mean(static))

    nominal, mean_static = breakaway(1.0)
    # Every gear has to slide; the soft contacts give a little of the count first.
    assert 0.8 * mean_static < nominal < 1.05 * mean_static
    more, _ = breakaway(1.3)
    assert more / nominal == pytest.approx(1.3, rel=0.1)


def test_thermal_model_heats_a_stalled_servo():
    p = default_params()
    plant = one_servo(link_inertia=1e3)  # a link too heavy to move: the motor stalls
    plant.drive_pwm(1, 1000)
    for _ in range(100):
        plant.step(0.1)
    stall_power = (p.supply.voltage_V / p.motor.resistance_ohm) ** 2 * p.motor.resistance_ohm
    tau = p.thermal.resistance_K_per_W * p.thermal.capacitance_J_per_K
    expected_rise = stall_power * p.thermal.resistance_K_per_W * (1 - math.exp(-10.0 / tau))
    assert plant.temperature_C[0] - p.thermal.ambient_C == pytest.approx(expected_rise, rel=0.05)


def test_an_unstable_substep_is_refused():
    with pytest.raises(ValueError, match="unstable"):
        one_servo(
            link_inertia=1e-5, params=load_params(overrides={"simulation": {"substep_s": 0.002}})
        )


def test_board_descriptions():
    arm = arm_board_spec()
    assert arm.servo_ids == tuple(range(4, 16))
    assert [len(j.servos) for j in arm.joints] == [4, 4, 1, 1, 1, 1]
    assert [s.mount for s in arm.joints[0].servos] == [1, -1, 1, -1]
    assert head_board_spec().servo_ids == (1, 2)
    with pytest.raises(ValueError):
        BoardSpec("dup", (JointSpec("a", (ServoSpec(1),)), JointSpec("b", (ServoSpec(1),))))
    with pytest.raises(ValueError):
        JointSpec("five", tuple(ServoSpec(i) for i in range(5)))


def test_board_description_from_toml(tmp_path):
    path = tmp_path / "board.toml"
    path.write_text(
        'name = "bench"\nseed = 7\n[[joints]]\nname = "j1"\nlink_inertia_kg_m2 = 0.02\n'
        "servos = [{ id = 1 }, { id = 2, mount = -1, gap_deg = 1.2, friction_scale = 1.1 }]\n"
    )
    spec = load_board_spec(path)
    plant = BoardPlant(spec)
    assert spec.seed == 7 and plant.servo_ids == (1, 2)
    assert math.degrees(plant.gap_rad[1]) == pytest.approx(1.2)
    assert plant.friction_scale[1] == pytest.approx(1.1)
    assert plant.joint_cfg[0, 0] == pytest.approx(0.02)
