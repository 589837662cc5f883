"""`aha sim --robot` and the robot commands end to end: four simulated boards behind
pseudo-terminals, driven by the unmodified CLI in other processes."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
from pathlib import Path

import numpy as np
import pytest
from aharobot.errors import EXIT_BOARD, EXIT_OK, EXIT_USAGE
from aharobot.kinematics import arm_kinematics
from aharobot.robot import REACH_TOLERANCE_M
from aharobot.sil.robot_sim import BOARD_NAMES
from conftest import REPO_ROOT, need_sil_library
from test_cli_sim import AHA, aha

VCAN = "vcan0"


def have_vcan(name: str = VCAN) -> bool:
    """A SocketCAN interface of that name exists here (`ip link add dev vcan0 type vcan`
    needs the kernel's vcan module; a container without it has no CAN sockets at all)."""
    if not hasattr(socket, "AF_CAN"):
        return False
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind((name,))
    except OSError:
        return False
    return True


def serve(links: list[Path], *extra: str) -> subprocess.Popen:
    """`aha sim --robot` at four times real time (homing is short; the CLI streams on the
    wall clock regardless), its boards linked at `links`."""
    argv = [*AHA, "sim", "--robot", "--speed", "4", *extra]
    argv += [arg for link in links for arg in ("--link", str(link))]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO_ROOT)


@pytest.fixture(scope="module")
def served_robot(tmp_path_factory: pytest.TempPathFactory):
    need_sil_library()
    folder = tmp_path_factory.mktemp("robot")
    links = [folder / name for name in BOARD_NAMES]
    proc = serve(links)
    assert proc.stdout is not None
    lines = [proc.stdout.readline() for _ in BOARD_NAMES]  # printed once the ptys exist
    assert [line.split(":")[0] for line in lines] == list(BOARD_NAMES), lines
    lift = links[BOARD_NAMES.index("lift")]
    homed = aha("home", port=lift, timeout=120)  # the rails home at start-up: wait for it
    assert homed.returncode == EXIT_OK, homed.stderr
    yield [str(link) for link in links]
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=10)


def test_the_cli_drives_the_served_robot(served_robot: list[str]) -> None:
    ports = ["--ports", *served_robot]
    status = aha("robot", "status", *ports)
    assert status.returncode == EXIT_OK, status.stderr
    for name in BOARD_NAMES:
        assert f"board {name} " in status.stdout
    for joint in ("left.shoulder", "right.lift", "head.pan"):
        assert joint in status.stdout
    assert aha("robot", "enable", *ports).returncode == EXIT_OK
    # Near the zero pose of the left arm (tool 0.4 m up the lift): reachable on a line.
    start = arm_kinematics("left").fk(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))[:3, 3]
    target = start + np.array([-0.05, -0.05, 0.03])
    reach = aha("reach", "left", *(f"{v:.3f}" for v in target), "--wait", *ports, timeout=60)
    assert reach.returncode == EXIT_OK, reach.stderr
    printed = re.search(r"\(([\d.]+) mm from the target\)", reach.stdout)
    assert printed is not None, reach.stdout
    assert float(printed.group(1)) < REACH_TOLERANCE_M * 1000  # at the readings, settled
    far = aha("reach", "left", "2", "0.3", "0.4", *ports)
    assert far.returncode == EXIT_USAGE
    assert far.stderr.count("\n") == 1 and "beyond the arm's reach" in far.stderr
    estop = aha("robot", "estop", *ports)
    assert estop.returncode == EXIT_OK, estop.stdout + estop.stderr
    assert estop.stdout.count("estop") >= len(BOARD_NAMES)
    park = aha("park", *ports)  # refused while e-stopped: the board's reason, one line
    assert park.returncode == EXIT_BOARD and "estop" in park.stderr
    assert aha("robot", "clear", *ports).returncode == EXIT_OK


def test_robot_commands_without_boards_are_one_line_errors(tmp_path: Path) -> None:
    result = aha("robot", "status", "--ports", str(tmp_path / "none"))
    assert result.returncode != EXIT_OK
    assert result.stderr.count("\n") == 1 and "no board answered" in result.stderr
    bad = aha("reach", "left", "0.4", "x", "0.5")
    assert bad.returncode == EXIT_USAGE and bad.stderr.count("\n") == 1
    alone = aha("sim", "--base-channel", "vcan0")  # the base is served with the robot only
    assert alone.returncode == EXIT_USAGE and "--robot" in alone.stderr


def test_the_base_channel_names_the_interface_it_cannot_open(tmp_path: Path) -> None:
    """Without that SocketCAN interface (or, as in a container without the vcan module,
    without CAN sockets at all) `--base-channel` is one line and exit code 2."""
    need_sil_library()
    missing = "aha-none0"
    proc = serve([tmp_path / name for name in BOARD_NAMES], "--base-channel", missing)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == EXIT_USAGE, stderr
    assert stderr.count("\n") == 1 and f"--base-channel {missing}" in stderr


@pytest.mark.skipif(not have_vcan(), reason=f"no SocketCAN interface {VCAN} here: `ip link add "
                    f"dev {VCAN} type vcan` needs the kernel's vcan module")
def test_the_base_is_served_on_a_vcan_interface(tmp_path: Path) -> None:
    need_sil_library()
    links = [tmp_path / name for name in BOARD_NAMES]
    proc = serve(links, "--base-channel", VCAN)
    try:
        assert proc.stdout is not None
        lines = [proc.stdout.readline() for _ in range(len(BOARD_NAMES) + 1)]
        assert any(line.startswith(f"base: ODrive nodes 0,1 on socketcan {VCAN}")
                   for line in lines), lines
        status = aha("robot", "status", "--ports", *map(str, links), "--can-channel", VCAN,
                     "--can-interface", "socketcan", timeout=60)
        assert status.returncode == EXIT_OK, status.stderr
        assert "base: " in status.stdout and "fault" not in status.stdout
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
