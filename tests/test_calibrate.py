"""`aha calibrate` on the SIL firmware and simulated plants: signs, offsets, u_s, u_b."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from aharobot import cli
from aharobot.bench import calibration_accuracy as accuracy
from aharobot.bench import experiments as ex
from aharobot.bench import runner
from aharobot.bench.session import Session, SimSetup
from aharobot.calibration import run as cal
from aharobot.calibration.limits import (
    FLICKER_VARIANCE,
    LIMIT_CYCLE_OK_COUNTS,
    NOISE_ALLOWANCE_MAX_COUNTS,
    bias_limit_counts,
)
from aharobot.config_file import load_config_file
from aharobot.errors import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, BoardError, UsageError
from aharobot.protocol import messages as m
from aharobot.units import RAD_PER_COUNT

ELBOW = (8, 9, 10, 11)


def _plant_mounts(session: Session, ids: tuple[int, ...]) -> list[int]:
    plant = session.sil.sim.plant
    return [int(plant.mount[plant.index(sid)]) for sid in ids]


@pytest.mark.parametrize(
    "setup",
    [
        SimSetup(),
        SimSetup(flip_servos=(9,)),
        SimSetup(flip_servos=(10, 11), seed=3, backlash_deg=1.2),
        SimSetup(seed=5, friction_scale=1.2, flip_servos=(11,)),
    ],
    ids=["as_configured", "flip_9", "flip_10_11", "flip_11_more_friction"],
)
def test_found_mount_signs_equal_the_simulated_ones(setup: SimSetup) -> None:
    with Session.sim(setup) as session:
        result = cal.run_calibration(session, "elbow", ["signs"])
        truth = _plant_mounts(session, ELBOW)
        assert [r.mount for r in result.motors] == truth
        assert result.signs_changed == bool(setup.flip_servos)


def test_a_wrongly_signed_joint_is_refused_torque_until_the_signs_are_loaded() -> None:
    with Session.sim(SimSetup(flip_servos=(9,))) as session:
        board = session.board
        result = cal.run_calibration(session, "elbow", ["signs"])
        # The board saw the motors turn against its signs during the drive, and the
        # original configuration (still wrong) is back: torque is refused.
        with pytest.raises(BoardError) as refused:
            board.enable("elbow")
        assert refused.value.reason == "mount_sign"
        board.clear_fault("elbow")
        with pytest.raises(BoardError):
            board.enable("elbow")
        board.set_joint_config(result.proposed_config())
        board.clear_fault("elbow")
        board.enable("elbow")
        board.disable("elbow")


def test_offsets_make_every_encoder_agree_and_keep_the_joint_zero() -> None:
    zeros = {9: 1000, 10: 3000, 11: 100}
    with Session.sim(SimSetup(encoder_zeros=zeros)) as session:
        board = session.board
        result = cal.run_calibration(session, "elbow", ["signs", "offsets"])
        plant = session.sil.sim.plant
        board.set_joint_config(result.proposed_config())
        board.clear_fault("elbow")
        with board.link.queue("telemetry") as stream, board.telemetry_on(None):
            session.transport.step()
            state = board.joint_states(board.next_telemetry(stream))["elbow"]
        assert state.fault == 0
        true_counts = plant.joint_angle_rad("elbow") / RAD_PER_COUNT
        assert abs(state.q / RAD_PER_COUNT - true_counts) <= 2.0
        for r, sid in zip(result.motors, ELBOW, strict=True):
            assert r.offset_counts == pytest.approx(zeros.get(sid, 2048), abs=3)


@pytest.mark.parametrize("friction_scale", [0.85, 1.0, 1.2])
def test_u_s_lies_just_below_the_simulated_breakaway(friction_scale: float) -> None:
    setup = SimSetup(friction_scale=friction_scale, seed=2)
    with Session.sim(setup) as session:
        result = cal.run_calibration(session, "elbow", ["signs", "stiction"])
        plant = session.sil.sim.plant
        biases = [int(mc.bias) for mc in result.original.motors]
    joint = accuracy.joint_breakaway_pwm(setup, "elbow", biases)
    smallest = min(accuracy.servo_breakaway_pwm(setup, plant, sid) for sid in ELBOW)
    assert result.u_s is not None
    # Below the breakaway the counter-driven loop meets and within 15 % of it (0.86-0.96
    # over 33 plants), and below every servo's own, so the dither moves no gear alone.
    assert 0.85 * joint <= result.u_s < joint, (result.u_s, joint)
    assert result.u_s < smallest, (result.u_s, smallest)


@pytest.mark.parametrize(
    "setup",
    [
        SimSetup(),
        SimSetup(flip_servos=(9,), seed=3, backlash_deg=1.2),
        SimSetup(seed=1, backlash_deg=0.7, friction_scale=0.85),
    ],
    ids=["default", "gap_1.2_flip_9", "gap_0.7_low_friction"],
)
def test_dead_band_of_each_motor_is_near_its_simulated_gap(setup: SimSetup) -> None:
    with Session.sim(setup) as session:
        result = cal.run_calibration(session, "elbow", ["signs", "stiction", "backlash"])
        plant = session.sil.sim.plant
        for r in result.motors:
            gap_counts = plant.gap_rad[plant.index(r.servo_id)] / RAD_PER_COUNT
            band = r.dead_band_mean_counts
            assert band is not None
            # Measured -0.40 to +0.87 counts off over 33 plants.
            assert abs(band - gap_counts) <= 1.0, (r.servo_id, band, gap_counts)


def test_the_proposed_bias_removes_the_limit_cycle() -> None:
    with Session.sim(SimSetup(seed=1)) as session:
        result = cal.run_calibration(session, "elbow", ["signs", "offsets", "stiction", "bias"])
        assert result.u_b is not None and result.u_b_found is not None
        trials = dict(result.bias_trials)
        assert trials[0] > 5.0  # without bias the loop hunts across the gaps
        assert trials[result.u_b] <= 2.0  # the proposal, re-checked
        assert result.u_b >= 1.25 * result.u_b_found
        assert result.headroom_pwm is not None and result.headroom_pwm > 0
        # A noise-free reading rests still: the limit is the plain 2 counts.
        assert result.noise_counts == 0.0
        assert result.bias_limit_counts == LIMIT_CYCLE_OK_COUNTS


def test_a_noisy_reading_widens_the_bias_limit_within_its_bound() -> None:
    noise = 0.9  # per encoder, sigma
    setup = SimSetup(seed=2, overrides={"encoder": {"noise_counts": noise}})
    with Session.sim(setup) as session:
        result = cal.run_calibration(session, "elbow", ["signs", "offsets", "stiction", "bias"])
    # Each floored encoder varies by noise^2 + 1/12; less the flicker a noise-free encoder
    # on a count boundary shows, over the mean of four.
    expected = float(np.sqrt(noise**2 + 1.0 / 12.0 - FLICKER_VARIANCE) / 2.0)
    assert result.noise_counts == pytest.approx(expected, rel=0.3)
    assert result.bias_limit_counts == bias_limit_counts(result.noise_counts)
    assert result.bias_limit_counts > LIMIT_CYCLE_OK_COUNTS
    assert result.bias_limit_counts <= LIMIT_CYCLE_OK_COUNTS + NOISE_ALLOWANCE_MAX_COUNTS
    trials = dict(result.bias_trials)
    assert trials[0] > LIMIT_CYCLE_OK_COUNTS + NOISE_ALLOWANCE_MAX_COUNTS  # still a limit cycle
    assert result.u_b is not None and trials[result.u_b] <= result.bias_limit_counts


def test_the_bias_limit_grows_with_the_noise_up_to_its_bound() -> None:
    assert bias_limit_counts(0.0) == LIMIT_CYCLE_OK_COUNTS
    assert bias_limit_counts(-1.0) == LIMIT_CYCLE_OK_COUNTS
    small = bias_limit_counts(0.1)
    assert LIMIT_CYCLE_OK_COUNTS < small < bias_limit_counts(0.2)
    assert bias_limit_counts(10.0) == LIMIT_CYCLE_OK_COUNTS + NOISE_ALLOWANCE_MAX_COUNTS


def _assert_left_as_found(session: Session, before: m.JointConfig) -> None:
    board = session.board
    assert board.joint_config("elbow", refresh=True) == before
    with board.link.queue("telemetry") as stream, board.telemetry_on(None):
        session.transport.step()
        tel = board.next_telemetry(stream)
    state = board.joint_states(tel)["elbow"]
    assert not state.torque_on and not state.driving
    assert all(p == 0 for p in state.pwm)


def test_the_board_is_left_as_found() -> None:
    with Session.sim(SimSetup(flip_servos=(9,))) as session:
        before = session.board.joint_config("elbow", refresh=True)
        cal.run_calibration(session, "elbow", ["signs", "offsets"])
        _assert_left_as_found(session, before)


def test_ctrl_c_in_a_step_leaves_torque_off_and_the_configuration_back(monkeypatch) -> None:
    def interrupted(rig, stream, result) -> None:
        rig.drive(stream, [80] * rig.n)  # the motors are driving when Ctrl-C comes
        raise KeyboardInterrupt

    monkeypatch.setattr(cal, "measure_stiction", interrupted)
    with Session.sim(SimSetup()) as session:
        before = session.board.joint_config("elbow", refresh=True)
        with pytest.raises(KeyboardInterrupt):
            cal.run_calibration(session, "elbow", ["stiction"])
        _assert_left_as_found(session, before)


def test_ctrl_c_is_one_line_and_exit_130(monkeypatch, capsys, tmp_path: Path) -> None:
    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cal, "run_calibration", interrupted)
    code = cli.main(["calibrate", "elbow", "--sim", "--out", str(tmp_path / "e.toml")])
    assert code == EXIT_INTERRUPTED
    assert capsys.readouterr().err == "aha: error: interrupted\n"


def test_a_single_servo_joint_reports_what_it_cannot_measure() -> None:
    with Session.sim(SimSetup()) as session:
        steps = ["signs", "offsets", "stiction", "backlash", "bias"]
        result = cal.run_calibration(session, "wrist_yaw", steps)
        assert [r.mount for r in result.motors] == [int(result.original.motors[0].mount)]
        for step in ("signs", "stiction", "backlash", "bias"):
            assert any(n.startswith(step) for n in result.notes), step
        assert result.u_s is None and result.u_b is None
        proposed = result.proposed_config()
        assert proposed.u_s == result.original.u_s and proposed.u_b == result.original.u_b


def test_unknown_steps_and_joints_are_refused() -> None:
    with Session.sim(SimSetup()) as session:
        with pytest.raises(UsageError, match="unknown calibration step"):
            cal.run_calibration(session, "elbow", ["wobble"])
        with pytest.raises(UsageError, match="unknown joint"):
            cal.run_calibration(session, "knee", ["signs"])


def test_cli_writes_a_file_that_config_load_reads(tmp_path: Path, capsys) -> None:
    out = tmp_path / "elbow.toml"
    argv = ["calibrate", "elbow", "--sim", "--flip", "9", "--steps", "signs,offsets"]
    code = cli.main([*argv, "--out", str(out), "--quiet"])
    assert code == EXIT_OK
    text = out.read_text()
    assert "SIMULATED" in text and "[joints.elbow]" in text
    assert "written to" in capsys.readouterr().out
    with Session.sim(SimSetup()) as session:
        info = session.board.info
        current = {j.index: session.board.joint_config(j.index) for j in info.joints}
        (config,) = load_config_file(str(out), info, current)
        mounts = [int(mc.mount) for mc in config.motors]
        assert mounts == [1, 1, 1, -1]  # 9 flipped from the default +,-,+,-
        offsets = np.array([mc.offset for mc in config.motors]) / RAD_PER_COUNT
        assert np.all(np.abs(offsets - 2048) <= 2)
        assert config.mode == m.JointMode.PWM_PID


def test_save_asks_first(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    argv = ["calibrate", "elbow", "--sim", "--steps", "signs", "--out", str(tmp_path / "e.toml")]
    code = cli.main([*argv, "--save"])
    assert code == EXIT_USAGE
    assert "--yes" in capsys.readouterr().err
    code = cli.main([*argv, "--save", "--yes"])
    assert code == EXIT_OK
    assert "applied and stored" in capsys.readouterr().out


def test_a_high_friction_plant_calibrates_and_then_tracks_the_stair_on_the_shaft() -> None:
    """Friction x1.6, gap 1.8 deg: turning the clamped joint between the backlash samples
    needs more u_o than the clamp's first level holds (it stopped with "no breakaway below
    u_o 110"); the clamp presses harder, within max_pwm, and every step completes."""
    setup = SimSetup(seed=50, backlash_deg=1.8, friction_scale=1.6)
    with Session.sim(setup) as session:
        result = cal.run_calibration(session, "elbow")
        plant = session.sil.sim.plant
        gaps = {r.servo_id: plant.gap_rad[plant.index(r.servo_id)] / RAD_PER_COUNT
                for r in result.motors}  # fmt: skip
    assert result.steps_run == list(cal.STEPS)
    for r in result.motors:
        assert r.dead_band_mean_counts is not None
        assert abs(r.dead_band_mean_counts - gaps[r.servo_id]) <= 1.5, r
    assert result.u_s is not None and result.u_b is not None
    stair = ex.stair()
    trace, _ = runner.run_experiment(setup, stair, "elbow", {"u_s": result.u_s,
                                                             "u_b": result.u_b})  # fmt: skip
    shaft = ex.plateau_metrics(trace, stair.offsets)["shaft"]
    assert sum(step["within"] for step in shaft) == len(shaft) == 8
