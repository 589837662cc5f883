"""The few LeRobot functions this package calls, imported where the installed release
keeps them: 0.4 (Python 3.11) has the feature helpers in `lerobot.datasets.utils` and
takes `vcodec=` when creating a dataset; from 0.6 (Python 3.12) they are in
`lerobot.utils.feature_utils` and the codec is an `RGBEncoderConfig` (`rgb_encoder=`).
CI runs 0.4.4 (the project's Python is 3.11)."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any


def feature_helpers() -> tuple[Any, Any]:
    """(hw_to_dataset_features, build_dataset_frame)."""
    try:
        from lerobot.utils.feature_utils import build_dataset_frame, hw_to_dataset_features
    except ImportError:
        from lerobot.datasets.utils import build_dataset_frame, hw_to_dataset_features
    return hw_to_dataset_features, build_dataset_frame


def create_dataset(repo_id: str, fps: int, features: dict, root: Path, *, robot_type: str,
                   use_videos: bool, image_writer_threads: int, vcodec: str,
                   streaming_encoding: bool) -> Any:
    """`LeRobotDataset.create` with the video codec given as the release expects it."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if "vcodec" in inspect.signature(LeRobotDataset.create).parameters:
        codec: dict[str, Any] = {"vcodec": vcodec}
    else:
        from lerobot.configs.video import RGBEncoderConfig

        codec = {"rgb_encoder": RGBEncoderConfig(vcodec=vcodec)}
    return LeRobotDataset.create(repo_id, fps, features, root=root, robot_type=robot_type,
                                 use_videos=use_videos, image_writer_threads=image_writer_threads,
                                 streaming_encoding=streaming_encoding, **codec)  # fmt: skip
