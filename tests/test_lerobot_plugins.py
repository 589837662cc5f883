"""The LeRobot plugins (host/lerobot_plugins/): LeRobot's own plugin mechanism
(`register_third_party_plugins`, which imports the installed distributions named
lerobot_robot_* and lerobot_teleoperator_*) finds `--robot.type=aharobot` and
`--teleop.type=robopilot`; LeRobot's `lerobot-record` then drives the simulated robot
from a handle trajectory and writes a dataset with the features `aha teleop record`
writes, and `lerobot-teleoperate` runs the two for a second.

Skipped without LeRobot and the plugins installed (`.ci/setup` installs both), except
under AHA_REQUIRE_TOOLS=1."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from aharobot.dataset.robot_io import described_names
from aharobot.dataset.writer import lerobot_missing
from aharobot.kinematics import load
from conftest import need, need_sil_library

PLUGINS = ("lerobot_robot_aharobot", "lerobot_teleoperator_robopilot")
FPS = 30
EPISODE_S = 1.5
EPISODES = 2  # the second after the first one's save, during which nothing is streamed
CAMERAS = ("head", "left_wrist", "right_wrist")


def need_plugins() -> None:
    why = lerobot_missing()
    need(why is None, why or "")
    installed = {d.metadata["Name"] for d in importlib.metadata.distributions()}
    missing = [p for p in PLUGINS if p not in installed]
    need(not missing, f"{', '.join(missing)} not installed (pip install -e "
                      "host/lerobot_plugins/robot -e host/lerobot_plugins/teleoperator)")


def lerobot_script(name: str) -> str:
    path = Path(sys.executable).parent / name
    need(path.exists(), f"{name} not installed (the lerobot extra)")
    return str(path)


def offline_env(tmp_path: Path) -> dict[str, str]:
    return {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(tmp_path / "home")}


def test_lerobot_finds_both_plugins() -> None:
    need_plugins()
    from lerobot.robots.config import RobotConfig
    from lerobot.robots.utils import make_robot_from_config
    from lerobot.teleoperators.config import TeleoperatorConfig
    from lerobot.teleoperators.utils import make_teleoperator_from_config
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    robot = make_robot_from_config(RobotConfig.get_choice_class("aharobot")())
    teleop = make_teleoperator_from_config(
        TeleoperatorConfig.get_choice_class("robopilot")(trajectory="circle.csv"))
    assert type(robot).__module__.startswith("lerobot_robot_aharobot")
    assert type(teleop).__module__.startswith("lerobot_teleoperator_robopilot")
    states, actions = described_names(load(), base=True)
    assert list(robot.observation_features) == [*states, *CAMERAS]
    assert list(robot.action_features) == actions == list(teleop.action_features)
    assert not robot.is_connected and not teleop.is_connected


@pytest.fixture
def circle(tmp_path: Path) -> Path:
    from aharobot.teleop.trajectory import synthetic, write_trajectory

    path = tmp_path / "circle.csv"
    write_trajectory(path, synthetic(4.0, FPS))
    return path


def test_lerobot_record_drives_the_simulated_robot(tmp_path: Path, circle: Path) -> None:
    need_plugins()
    need_sil_library()
    root = tmp_path / "recorded"
    result = subprocess.run(
        [lerobot_script("lerobot-record"), "--robot.type=aharobot",
         "--robot.camera_width=96", "--robot.camera_height=72",
         "--teleop.type=robopilot", f"--teleop.trajectory={circle}",
         "--dataset.repo_id=local/recorded", f"--dataset.root={root}",
         "--dataset.single_task=trace a circle", f"--dataset.num_episodes={EPISODES}",
         f"--dataset.episode_time_s={EPISODE_S}", "--dataset.reset_time_s=0",
         f"--dataset.fps={FPS}", "--dataset.push_to_hub=false", "--play_sounds=false"],
        capture_output=True, text=True, timeout=600, env=offline_env(tmp_path), check=False)
    assert result.returncode == 0, result.stderr[-4000:]
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset("local/recorded", root=root)
    states, actions = described_names(load(), base=True)
    features = dataset.meta.features
    assert features["observation.state"]["names"] == states
    assert features["action"]["names"] == actions
    assert {f"observation.images.{c}" for c in CAMERAS} <= set(features)
    assert dataset.meta.robot_type == "aharobot" and dataset.meta.total_episodes == EPISODES
    for k in range(EPISODES):  # the loop runs at up to FPS for EPISODE_S: most of those frames
        assert 0.5 * EPISODE_S * FPS <= dataset.meta.episodes[k]["length"] <= EPISODE_S * FPS + 1
    data = dataset.hf_dataset.with_format("numpy")
    shoulder = np.asarray(data["action"])[:, actions.index("right.shoulder")]
    assert float(shoulder.max() - shoulder.min()) > 0.005  # the handle circle moved the arm


def test_lerobot_teleoperate_runs_the_pair(tmp_path: Path, circle: Path) -> None:
    need_plugins()
    need_sil_library()
    result = subprocess.run(
        [lerobot_script("lerobot-teleoperate"), "--robot.type=aharobot",
         "--robot.sim_cameras=false", "--teleop.type=robopilot",
         f"--teleop.trajectory={circle}", "--teleop_time_s=1", f"--fps={FPS}"],
        capture_output=True, text=True, timeout=600, env=offline_env(tmp_path), check=False)
    assert result.returncode == 0, result.stderr[-4000:]
