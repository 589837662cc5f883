"""The names and settings of the bench experiments and configurations, without numpy:
`aha --help` and the `aha bench` parser read them, and importing the experiments
themselves (numpy, the plant) waits until a run needs them."""

from __future__ import annotations

from typing import Any

from aharobot.units import RAD_PER_COUNT

# experiments.EXPERIMENTS has a builder for each, in this order.
EXPERIMENT_NAMES = ("step", "square", "stair", "sine", "repeat")

# With the firmware's default 10 PWM/count the default plant hunts by only ~1 count without
# counter-drive (and 7-16 counts with more backlash); at 20 PWM/count, between the upstream
# firmware's two slopes (10 and 30), it hunts 14-31 counts over the tested plants.
SQUARE_KP = 20.0

# compare: JOINT_CONFIG changes per configuration, and the joint if not the chosen one.
# The integral gain: ~46 PWM per count-second, enough to break 2-count stiction in ~1 s.
PID_KI = 30_000.0
SINGLE_SERVO_JOINT = "wrist_yaw"
# The paper's law as the upstream firmware ran it: a fixed u_s and one slope.
PAPER_LAW: dict[str, Any] = {"dither_adapt": False, "kp_near": 0.0, "near_band": 0.0}
# The upstream firmware's two-slope law: 30 PWM/count within 2 counts, 10 beyond, stepped.
UPSTREAM_LAW: dict[str, Any] = {"dither_adapt": False, "kp_near": 30.0 / RAD_PER_COUNT,
                                "near_band": 2.0 * RAD_PER_COUNT, "near_stepped": True}
CONFIGS: dict[str, tuple[str | None, dict[str, Any]]] = {
    "full": (None, {}),
    "paper_fixed": (None, PAPER_LAW),
    "upstream_stepped": (None, UPSTREAM_LAW),
    "no_dither": (None, {"dither_enable": False}),
    "no_counter_drive": (None, {"counter_drive_enable": False}),
    "pid_integral": (None, {"dither_enable": False, "ki": PID_KI}),
    # A lone servo has no counter-drive; its default is dither off (it hunts with it).
    "single_dither": (SINGLE_SERVO_JOINT, {"dither_enable": True}),
    "single_no_dither": (SINGLE_SERVO_JOINT, {}),
    "single_servo_position": (SINGLE_SERVO_JOINT, {"mode": "servo_position"}),
}

# The sweep (bench/sweep.py): its joint, its experiments and its configurations.
SWEEP_JOINT = "elbow"
SWEEP_KINDS = ("stair", "square_default", "square_kp20", "repeat")
# JOINT_CONFIG changes per configuration: "default" is the firmware's default (adapting
# dither, near-target slope), "paper" the paper's law with a fixed u_s. "no_dither" is the
# paper's claim "stairs only with dither": its law (one slope of 10 PWM/count) with dither
# off. The firmware's default with dither off is "default_no_dither", beside it: its
# near-target slope alone (60 PWM at 2 counts) moves the low-friction plants (friction
# x0.7-0.8) a step without dither, so it is no test of that claim. More: a TOML file of
# [name] tables.
SWEEP_CONFIGS: dict[str, dict[str, Any]] = {
    "default": CONFIGS["full"][1],
    "paper": PAPER_LAW,
    "upstream": UPSTREAM_LAW,
    "no_dither": {**PAPER_LAW, **CONFIGS["no_dither"][1]},
    "default_no_dither": CONFIGS["no_dither"][1],
    "no_counter_drive": CONFIGS["no_counter_drive"][1],
}
# Not in SWEEP_CONFIGS (each plant is calibrated first, ~15 s a plant): `--configs
# default,calibrated` runs `aha calibrate` on every plant and then the defaults with the
# u_s and u_b it proposed.
CALIBRATED = "calibrated"
