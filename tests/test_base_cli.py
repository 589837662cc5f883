"""`aha drive` and `aha base` against the simulated base (in-process, --sim-speed 0:
the simulation as fast as it runs) and their one-line errors."""

from __future__ import annotations

import pytest
from aharobot.cli.main import main
from aharobot.errors import EXIT_LINK, EXIT_OK, EXIT_USAGE

FAST = ["--sim", "--sim-speed", "0"]


def test_drive_reports_odometry_and_the_simulated_truth(capsys) -> None:
    assert main(["drive", "--v", "0.2", "--w", "0", "--seconds", "2", *FAST]) == EXIT_OK
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("odometry: x +0.400 m  y +0.000 m")
    assert out[1].startswith("simulated truth: x +0.400 m")


def test_drive_turns_in_velocity_mode(capsys) -> None:
    argv = ["drive", "--w", "0.5", "--seconds", "1", "--mode", "velocity", *FAST]
    assert main(argv) == EXIT_OK
    out = capsys.readouterr().out
    assert "heading +28." in out or "heading +29." in out  # 0.5 rad = 28.6 deg


def test_status_lists_both_axes(capsys) -> None:
    assert main(["base", "status", *FAST]) == EXIT_OK
    out = capsys.readouterr().out
    assert "left  node 0  idle" in out and "right node 1  idle" in out
    assert "bus 24.0 V" in out and "no error" in out


def test_estop_is_confirmed_by_both_heartbeats(capsys) -> None:
    assert main(["base", "estop", "--nodes", "3,4", *FAST]) == EXIT_OK
    out = capsys.readouterr().out
    assert "left node 3: idle, estop_requested" in out
    assert "right node 4: idle, estop_requested" in out


def test_clear_after_estop(capsys) -> None:
    assert main(["base", "clear", *FAST]) == EXIT_OK
    assert "left node 0: idle, no error" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["drive", "--v", "3"],
    ["drive", "--seconds", "0"],
    ["drive", "--nodes", "0,64"],
    ["drive", "--nodes", "1,1", "--sim"],
    ["drive", "--signs", "1,2"],
    ["base"],
    ["base", "status", "--bitrate", "12"],
])
def test_bad_arguments_are_usage_errors(argv: list[str], capsys) -> None:
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert err.startswith("aha: error: ") and err.count("\n") == 1


def test_a_bus_without_an_odrive_is_a_link_error(capsys) -> None:
    argv = ["base", "status", "--can-interface", "virtual", "--can-channel", "nobody-here"]
    assert main(argv) == EXIT_LINK
    assert "no heartbeat from the left and right axis" in capsys.readouterr().err
    argv = ["drive", "--can-interface", "no-such-interface", "--can-channel", "x"]
    assert main(argv) == EXIT_LINK
    assert "cannot open CAN no-such-interface" in capsys.readouterr().err


def test_base_sim_serves_until_interrupted() -> None:
    import signal
    import subprocess
    import sys

    from conftest import REPO_ROOT

    argv = [sys.executable, "-m", "aharobot.cli", "base", "sim", "--can-interface", "virtual",
            "--can-channel", "served"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO_ROOT)
    assert proc.stdout is not None
    first = proc.stdout.readline()
    assert first.startswith("simulated ODrive: nodes 0,1 on virtual served"), first
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == EXIT_OK, err
    assert out.startswith("stopped after ")
