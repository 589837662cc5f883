"""The wheeled-base CAN benchmark runs and counts the traffic the protocol implies."""

from __future__ import annotations

from aharobot.base import BaseConfig
from aharobot.base.cansimple import ENCODER_PERIOD_S, HEARTBEAT_PERIOD_S
from aharobot.bench import base_can_rate


def test_worst_case_bits_of_a_full_frame() -> None:
    # 8 data bytes: 111 bits unstuffed (the CAN 2.0A maximum), 24 stuff bits at most.
    assert base_can_rate.frame_bits(8) == 135
    assert base_can_rate.frame_bits(0) == 47 + 33 // 4


def test_traffic_per_simulated_second(capsys) -> None:
    assert base_can_rate.main(["--seconds", "2", "--runs", "1"]) == 0
    out = capsys.readouterr().out
    axes = 2
    expected = axes * (1 / ENCODER_PERIOD_S + 1 / HEARTBEAT_PERIOD_S + BaseConfig().rate_hz)
    assert f"traffic: {expected:.0f} frames per simulated second" in out
    assert "frames per wall second: median" in out
