"""Demonstrations as LeRobot datasets (`aharobot.dataset`, the `lerobot` extra): two short
episodes recorded from the simulated robot driven by the synthetic handle circle, read
back with LeRobot's own `LeRobotDataset` offline; their features, lengths, rate, task and
values checked against the robot's telemetry (each recorded joint value is a reading
the boards sent, in order); one episode replayed; the loop's logic (start on a press,
discard and re-record, the e-stop) on a scripted stand-in.

Skipped without LeRobot, except under AHA_REQUIRE_TOOLS=1 (CI installs the extra)."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from aharobot.dataset.recorder import EpisodeButtons, Event, Recorder, RecordSettings
from aharobot.dataset.robot_io import BASE_ACTION, BASE_STATE
from aharobot.dataset.writer import lerobot_missing
from aharobot.errors import EXIT_OK, EXIT_USAGE
from aharobot.teleop.pedals import PedalState
from aharobot.units import PRISMATIC, REVOLUTE
from conftest import need, need_sil_library

FPS = 30
EPISODE_S = 2.0
EPISODES = 2
TASK = "trace a circle with both hands"
CAMERA_SIZE = (96, 72)  # width, height: small, the test checks the path, not the pictures
# The replayed joints follow the recorded ones (the same targets streamed again from the
# first recorded state). Measured: RMS up to 1.4 deg, largest 3.4 deg (a wrist pitch
# turning at 0.5 rad/s; the replay starts at rest where the recording was moving, and the
# state is read from telemetry up to half a frame old); lifts RMS 1.5 mm, largest 3.6 mm.
REPLAY_RMS = {REVOLUTE: np.radians(2.5), PRISMATIC: 0.003}
REPLAY_MAX = {REVOLUTE: np.radians(6.0), PRISMATIC: 0.008}


def need_lerobot() -> None:
    why = lerobot_missing()
    need(why is None, why or "")


@pytest.fixture(autouse=True)
def offline(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")


@dataclass
class TelemetryLog:
    """Every TELEMETRY each board sent while recording, decoded by robot joint name."""

    readings: dict[str, list[dict[str, float]]] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple]:
    need_lerobot()
    need_sil_library()
    os.environ["HF_HUB_OFFLINE"] = "1"
    from aharobot.dataset import record
    from aharobot.robot import Robot
    from aharobot.teleop.trajectory import synthetic

    root = tmp_path_factory.mktemp("lerobot") / "circle"
    log = TelemetryLog()
    with Robot.simulated(speed=1.0) as robot:
        robot.enable()
        subscriptions = []
        for name, board in robot.boards.items():
            log.readings[name] = []
            names = {j.joint: n for n, j in robot.joints.items() if j.board == name}

            def keep(message, board=board, name=name, names=names) -> None:
                states = board.joint_states(message)
                with log.lock:
                    log.readings[name].append({names.get(j, j): s.q for j, s in states.items()})

            subscriptions.append(board.link.subscribe("telemetry", keep))
        done = record(robot, root, RecordSettings(TASK, EPISODES, FPS, EPISODE_S),
                      synthetic(4.0, FPS), camera_size=CAMERA_SIZE)  # fmt: skip
        for sub in subscriptions:
            sub.close()
        joints = {name: j.board for name, j in robot.joints.items()}
        yield root, done, log, joints, robot


def test_the_dataset_reads_back_with_lerobot(recorded) -> None:
    from aharobot.cameras import CAMERA_NAMES
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, done, *_ = recorded
    # PyAV decodes the videos here: LeRobot's default, torchcodec, needs FFmpeg's shared
    # libraries installed on the machine
    dataset = LeRobotDataset("local/circle", root=root, video_backend="pyav")
    assert dataset.meta.info["codebase_version"] == "v3.0"
    assert dataset.fps == FPS
    assert dataset.meta.total_episodes == EPISODES
    frames = round(EPISODE_S * FPS)
    assert [dataset.meta.episodes[k]["length"] for k in range(EPISODES)] == [frames] * EPISODES
    assert dataset.meta.total_frames == EPISODES * frames == done.result.frames
    assert list(dataset.meta.tasks.index) == [TASK]
    features = dataset.meta.features
    assert features["observation.state"]["names"] == done.state_names
    assert features["action"]["names"] == done.action_names
    assert done.state_names[-len(BASE_STATE):] == list(BASE_STATE)
    assert done.action_names[-len(BASE_ACTION):] == list(BASE_ACTION)
    width, height = CAMERA_SIZE
    for camera in CAMERA_NAMES:
        assert features[f"observation.images.{camera}"]["dtype"] == "video"
        assert tuple(features[f"observation.images.{camera}"]["shape"]) == (height, width, 3)
    last = dataset[len(dataset) - 1]  # decodes the videos' last frames
    assert last["task"] == TASK and int(last["episode_index"]) == EPISODES - 1
    for camera in CAMERA_NAMES:
        image = last[f"observation.images.{camera}"]
        assert tuple(image.shape) == (3, height, width)
        assert float(image.std()) > 0.01  # a picture, not a blank frame


def test_recorded_states_are_the_boards_readings_in_order(recorded) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, done, log, joints, _ = recorded
    data = LeRobotDataset("local/circle", root=root).hf_dataset.with_format("numpy")
    states = np.asarray(data["observation.state"])
    names = done.state_names
    for board, readings in log.readings.items():
        columns = [names.index(n) for n, b in joints.items() if b == board and n in names]
        table = np.array([[r[names[c]] for c in columns] for r in readings], dtype=np.float32)
        position = 0
        for k, row in enumerate(states[:, columns]):
            hits = np.flatnonzero(np.all(table[position:] == row, axis=1))
            assert hits.size, f"frame {k}: {board} state is no reading the board sent"
            position += int(hits[0])  # the same reading or a later one: in time order
    base = [names.index(n) for n in BASE_STATE]
    assert np.all(states[:, base] == 0.0)  # arm mode: the base never drove


def test_actions_move_the_arms_within_their_limits(recorded) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, done, _, _, robot = recorded
    data = LeRobotDataset("local/circle", root=root).hf_dataset.with_format("numpy")
    actions = np.asarray(data["action"])
    for side in ("left", "right"):
        chain = robot.arm(side).chain
        for joint, low, high in zip(chain.joints, chain.lower, chain.upper, strict=True):
            column = actions[:, done.action_names.index(f"{side}.{joint.name}")]
            assert np.all((column >= low - 1e-6) & (column <= high + 1e-6)), joint.name
        shoulder = actions[:, done.action_names.index(f"{side}.shoulder")]
        assert np.ptp(shoulder) > 0.02  # the circle moved the arm


def test_a_replayed_episode_follows_the_recorded_states(recorded) -> None:
    from aharobot.dataset import load_episode, open_io, replay

    root, _, _, _, robot = recorded
    episode = load_episode(root, 1)
    assert episode.task == TASK and len(episode.actions) == round(EPISODE_S * FPS)
    io = open_io(robot, episode.fps, camera_size=None)
    try:
        result = replay(io, episode)
    finally:
        io.close()
    errors = {e.name: e for e in result.errors}
    for name in io.joints:
        kind = robot.joint(name)[1].kind
        assert errors[name].rms < REPLAY_RMS[kind], (name, errors[name])
        assert errors[name].max_abs < REPLAY_MAX[kind], (name, errors[name])
    assert not np.isnan(result.replayed).any()


# -- the loop's logic, on a scripted stand-in ------------------------------------------------
class StandInIO:
    cameras = SimpleNamespace(latest=dict)  # no cameras

    def state(self) -> dict[str, float]:
        return {"a": 1.0}

    def action(self, commanded=None) -> dict[str, float]:
        return {"a": 2.0}


class StandInWriter:
    def __init__(self) -> None:
        self.calls: list[str] = []
        self.dataset = type("D", (), {"features": {
            "observation.state": {"dtype": "float32", "shape": (1,), "names": ["a"]},
            "action": {"dtype": "float32", "shape": (1,), "names": ["a"]}}})()

    def add(self, frame: dict) -> None:
        assert frame["task"] == "t" and frame["observation.state"][0] == 1.0
        self.calls.append("frame")

    def save(self) -> None:
        self.calls.append("save")

    def discard(self) -> None:
        self.calls.append("discard")


def run_scripted(presses: dict[int, str], settings: RecordSettings) -> tuple[list[str], object]:
    """The recorder with the buttons pressed at these teleop steps ('record', 'discard',
    'estop'), counted from 0; returns the writer's calls."""
    need_lerobot()
    writer = StandInWriter()
    steps = iter(range(10**6))

    def teleop(t: float) -> PedalState:
        pressed = presses.get(next(steps), "")
        return PedalState(record_pressed=pressed == "record",
                          discard_pressed=pressed == "discard", estop=pressed == "estop")

    result = Recorder(StandInIO(), writer, settings, teleop).run()  # type: ignore[arg-type]
    return writer.calls, result


def test_discard_records_the_episode_again() -> None:
    calls, result = run_scripted({2: "discard"}, RecordSettings("t", 1, fps=100, episode_s=0.05))
    assert calls == ["frame"] * 3 + ["discard"] + ["frame"] * 5 + ["save"]
    assert result.saved == 1 and result.discarded == 1 and result.frames == 5


def test_episodes_start_and_end_on_presses() -> None:
    settings = RecordSettings("t", 2, fps=100, episode_s=10.0, start_on_press=True)
    calls, result = run_scripted({3: "record", 6: "record", 9: "record", 11: "record"},
                                 settings)  # fmt: skip
    # a press starts recording from the next step; a press while recording adds that
    # step's frame and saves: steps 4-6, then steps 10-11
    assert calls == ["frame"] * 3 + ["save"] + ["frame"] * 2 + ["save"]
    assert result.saved == 2


def test_the_estop_ends_recording_and_drops_the_episode() -> None:
    calls, result = run_scripted({4: "estop"}, RecordSettings("t", 3, fps=100, episode_s=10.0))
    assert calls == ["frame"] * 4 + ["discard"]
    assert result.stopped and result.saved == 0


def test_buttons_act_on_presses_not_while_held() -> None:
    buttons = EpisodeButtons()
    held = PedalState(record_pressed=True)
    assert buttons.update(held) is Event.RECORD
    assert buttons.update(held) is None
    assert buttons.update(PedalState()) is None
    assert buttons.update(PedalState(discard_pressed=True)) is Event.DISCARD
    assert buttons.update(PedalState(estop=True)) is Event.STOP


def test_record_refuses_a_folder_in_use(tmp_path: Path) -> None:
    need_lerobot()
    from aharobot.dataset.writer import DatasetWriter
    from aharobot.errors import UsageError

    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "file").write_text("x")
    with pytest.raises(UsageError, match="not empty"):
        DatasetWriter(tmp_path / "old", FPS, {})


# -- the commands -------------------------------------------------------------------------
def test_aha_replay_reports_every_joint(recorded, capsys) -> None:
    from test_cli_fakeboard import aha

    root, done, *_ = recorded
    code, out, err = aha(capsys, "replay", str(root), "--episode", "0")
    assert code == EXIT_OK, err
    assert f"replayed episode 0: {round(EPISODE_S * FPS)} frames" in out
    for name in done.state_names:
        assert f"  {name} " in out


def test_the_commands_refuse_bad_input_in_one_line(tmp_path: Path, capsys) -> None:
    need_lerobot()
    from test_cli_fakeboard import aha, one_line_error

    code, _, err = aha(capsys, "replay", str(tmp_path), "--episode", "0")
    assert code == EXIT_USAGE and "not a LeRobot dataset" in one_line_error(err)
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "file").write_text("x")
    code, _, err = aha(capsys, "teleop", "record", "--task", "t", "--out",
                       str(tmp_path / "used"), "--sim")  # fmt: skip
    assert code == EXIT_USAGE and "not empty" in one_line_error(err)
