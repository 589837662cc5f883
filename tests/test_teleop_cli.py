"""`aha teleop`: layout, camera, calibrate-camera, track, bench, and their one-line errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from aharobot.bench import teleop_accuracy  # noqa: E402
from aharobot.errors import EXIT_OK, EXIT_USAGE  # noqa: E402
from aharobot.teleop.camera import CameraIntrinsics, CharucoBoardSpec, load_camera  # noqa: E402
from aharobot.teleop.geometry import load_handle  # noqa: E402
from aharobot.teleop.render import Scene, render_board, render_handle  # noqa: E402
from test_cli_fakeboard import aha, one_line_error  # noqa: E402

CAMERA = CameraIntrinsics.from_fov(640, 360)


def test_layout_writes_the_sheet(capsys, tmp_path: Path) -> None:
    out = tmp_path / "h.svg"
    code, text, _ = aha(capsys, "teleop", "layout", "--handle", "handle6", "--out", str(out))
    assert code == EXIT_OK and "5 tags" in text
    assert out.read_text().startswith("<svg")


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["teleop", "layout", "--handle", "handle7", "--out", "x.svg"], "unknown handle"),
        (["teleop", "layout", "--first-id", "40", "--out", "x.svg"], "ids 0-49"),
        (["teleop", "camera", "--width", "0", "--height", "360", "--out", "c.toml"], "--width"),
        (["teleop", "track", "--camera", "missing.toml", "a.png"], "missing.toml"),
        (["teleop", "calibrate-camera", "missing.png", "--out", "c.toml"], "cannot read image"),
        (["teleop", "calibrate-camera", "a.png", "--squares", "7", "--out", "c.toml"], "7x5"),
        (["teleop", "calibrate-camera", "a.png", "--squares", "1x5", "--out", "c.toml"], "7x5"),
        (["teleop", "track", "--camera", "c.toml", "a.png", "--alpha", "0"], "--alpha"),
        (["teleop", "frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, monkeypatch, argv, words) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = aha(capsys, *argv)
    assert code == EXIT_USAGE
    assert words in one_line_error(err)


def test_no_action_prints_help_and_exits_2(capsys) -> None:
    code, text, _ = aha(capsys, "teleop")
    assert code == EXIT_USAGE and "calibrate-camera" in text


def test_a_malformed_camera_file_names_the_field(capsys, tmp_path: Path) -> None:
    bad = tmp_path / "c.toml"
    bad.write_text("width = 640\nheight = 360\nfx = -1\n")
    code, _, err = aha(capsys, "teleop", "track", "--camera", str(bad), "a.png")
    assert code == EXIT_USAGE and "fx" in one_line_error(err)


def test_camera_file_round_trip(capsys, tmp_path: Path) -> None:
    out = tmp_path / "c.toml"
    args = ("--width", "640", "--height", "360", "--hfov", "70", "--out", str(out))
    assert aha(capsys, "teleop", "camera", *args)[0] == EXIT_OK
    assert load_camera(out) == CAMERA


def test_track_prints_the_pose_of_each_image(capsys, tmp_path: Path) -> None:
    camera_file = tmp_path / "c.toml"
    CAMERA.save(camera_file)
    model = load_handle("handle26")
    rotation = cv2.Rodrigues(np.array([0.4, -0.3, 0.2]))[0]
    position = np.array([0.01, -0.005, 0.25])
    frame = tmp_path / "f.png"
    cv2.imwrite(str(frame), render_handle(model, CAMERA, rotation, position, Scene()))
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((360, 640), 110, np.uint8))
    code, text, _ = aha(capsys, "teleop", "track", "--camera", str(camera_file),
                        str(frame), str(blank))  # fmt: skip
    assert code == EXIT_OK
    lines = text.strip().splitlines()
    xyz = np.array([float(v) for v in lines[1].split()[1:4]]) / 1000
    assert np.linalg.norm(xyz - position) < 0.015 * 0.25  # test_teleop_tracker's bound
    assert lines[2].endswith("not found")
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((100, 100), np.uint8))
    code, _, err = aha(capsys, "teleop", "track", "--camera", str(camera_file), str(small))
    assert code == EXIT_USAGE and "640x360" in one_line_error(err)


def board_views(spec: CharucoBoardSpec, count: int) -> list[np.ndarray]:
    columns, rows = spec.squares
    size = (columns * spec.square_m, rows * spec.square_m)
    board = spec.board().generateImage((columns * 60, rows * 60), marginSize=0)
    tilts = [(0.3, 0.0), (-0.3, 0.0), (0.0, 0.4), (0.0, -0.4), (0.25, 0.3), (-0.2, -0.35)]
    views = []
    for k, (rx, ry) in enumerate(tilts[:count]):
        rotation = cv2.Rodrigues(np.array([rx, ry, 0.1 * k]))[0]
        centre = np.array([size[0] / 2, size[1] / 2, 0.0])
        translation = np.array([0.0, 0.0, 0.45]) - rotation @ centre
        views.append(render_board(board, size, CAMERA, rotation, translation))
    return views


def test_calibrate_camera_from_charuco_views(capsys, tmp_path: Path) -> None:
    paths = []
    for k, view in enumerate(board_views(CharucoBoardSpec(), 6)):
        paths.append(str(tmp_path / f"b{k}.png"))
        cv2.imwrite(paths[-1], view)
    out = tmp_path / "c.toml"
    code, text, _ = aha(capsys, "teleop", "calibrate-camera", *paths, "--out", str(out))
    assert code == EXIT_OK and "6 of 6 views" in text
    found = load_camera(out)
    assert found.fx == pytest.approx(CAMERA.fx, rel=0.01)
    assert found.fy == pytest.approx(CAMERA.fy, rel=0.01)
    # Six synthetic views pin the focal length better than the principal point.
    assert abs(found.cx - CAMERA.cx) < 0.02 * CAMERA.width
    assert abs(found.cy - CAMERA.cy) < 0.02 * CAMERA.width
    code, _, err = aha(capsys, "teleop", "calibrate-camera", *paths[:2], "--out", str(out))
    assert code == EXIT_USAGE and "3 are needed" in one_line_error(err)


def test_bench_writes_its_tables_and_plots(tmp_path: Path) -> None:
    settings = teleop_accuracy.Settings(rotation_frames=3, resolution_steps=1, repeats=1,
                                        resolutions=(teleop_accuracy.LOW_RES,))  # fmt: skip
    results = teleop_accuracy.run(tmp_path, settings, teleop_accuracy.Progress(quiet=True), "t")
    for name in ("report.md", "results.json", "rotation.png", "resolution.png"):
        assert (tmp_path / name).stat().st_size > 0
    runs = results["rotation"]["640x360"]
    assert set(runs) == set(teleop_accuracy.HANDLES)
    assert all(len(run["position_err_m"]) == 3 for run in runs.values())
    assert "frames/s" in (tmp_path / "report.md").read_text()


def test_the_cli_loads_without_opencv_or_numpy() -> None:
    import subprocess
    import sys

    code = "import sys, aharobot.cli.main; print(sorted({'cv2', 'numpy'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
