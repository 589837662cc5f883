"""`aha teleop synth / replay / live`, and the trajectory file: a written trajectory reads
back, bad rows are one-line errors naming file and line, pedal columns are honoured."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from aharobot.errors import EXIT_OK, EXIT_USAGE
from aharobot.teleop.pedals import PedalState
from aharobot.teleop.trajectory import (
    POSE_COLUMNS,
    Frame,
    read_trajectory,
    synthetic,
    write_trajectory,
)
from test_cli_fakeboard import aha, one_line_error

HEADER = ",".join(POSE_COLUMNS)


def test_a_written_trajectory_reads_back(tmp_path: Path) -> None:
    frames = synthetic(1.0, 10.0)
    frames[3] = Frame(frames[3].t, {"right": None, "left": frames[3].handles["left"]},
                      PedalState((0.5, -0.25), True, False, False))  # fmt: skip
    path = tmp_path / "t.csv"
    write_trajectory(path, frames)
    back = read_trajectory(path)
    assert len(back) == len(frames)
    assert back[3].handles["right"] is None and back[3].pedals == frames[3].pedals
    for a, b in zip(frames, back, strict=True):
        assert a.t == pytest.approx(b.t, abs=1e-4)
        for side, pose in a.handles.items():
            if pose is not None:
                np.testing.assert_allclose(b.handles[side].position, pose.position, atol=1e-6)
                np.testing.assert_allclose(b.handles[side].rotation, pose.rotation, atol=1e-5)


def test_synth_then_replay_tracks_both_arms(capsys, tmp_path: Path) -> None:
    path = tmp_path / "c.csv"
    code, text, _ = aha(capsys, "teleop", "synth", "--seconds", "1", "--out", str(path))
    assert code == EXIT_OK and "30 frames" in text
    code, text, _ = aha(capsys, "teleop", "replay", str(path), "--every", "10", "--precise")
    assert code == EXIT_OK
    assert "right: 29 tracking, 1 engaged" in text and "left: 29 tracking, 1 engaged" in text
    assert "58 joint targets sent" in text


def test_replay_stops_at_an_estop_row(capsys, tmp_path: Path) -> None:
    rows = [HEADER + ",axis0,axis1,mode,dead_man,estop"]
    for k in range(5):
        estop = int(k == 3)
        rows.append(f"{k / 30},right,{0.001 * k},0,0.5,1,0,0,0,0,0,0,1,{estop}")
    path = tmp_path / "e.csv"
    path.write_text("\n".join(rows) + "\n")
    code, text, _ = aha(capsys, "teleop", "replay", str(path))
    assert code == EXIT_OK and "E-STOP" in text
    assert "2 joint targets sent" in text  # frames 1 and 2; frame 0 engages


@pytest.mark.parametrize(
    ("rows", "words"),
    [
        (["t,arm,x"], "missing columns"),
        ([HEADER], "no frames"),
        ([HEADER, "0,middle,0,0,0.5,1,0,0,0"], ":2: arm must be"),
        ([HEADER, "0,right,0,zero,0.5,1,0,0,0"], ":2: column 'y'"),
        ([HEADER, "0,right,0,0,0.5,3,0,0,0"], "unit length"),
        ([HEADER, "nan,right,0,0,0.5,1,0,0,0"], "finite"),
    ],
)
def test_bad_trajectories_are_one_line_errors(capsys, tmp_path, rows, words) -> None:
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(rows) + "\n")
    code, _, err = aha(capsys, "teleop", "replay", str(path))
    assert code == EXIT_USAGE and words in one_line_error(err)


def test_replay_of_a_missing_file_and_live_without_a_camera(capsys, tmp_path: Path) -> None:
    code, _, err = aha(capsys, "teleop", "replay", str(tmp_path / "none.csv"))
    assert code == EXIT_USAGE and "cannot read" in one_line_error(err)
    code, _, err = aha(capsys, "teleop", "live", "--intrinsics", str(tmp_path / "none.toml"))
    assert code == EXIT_USAGE and "none.toml" in one_line_error(err)
