"""`--teleop.type=robopilot` options."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.teleoperators.config import TeleoperatorConfig

TELEOP_TYPE = "robopilot"


@TeleoperatorConfig.register_subclass(TELEOP_TYPE)
@dataclass
class RoboPilotConfig(TeleoperatorConfig):
    # The handles' poses: a trajectory CSV (`aha teleop synth`, or recorded; looped), or
    # with none the handles tracked live by a webcam (`camera`, `intrinsics`).
    trajectory: str | None = None
    camera: int = 0  # cv2.VideoCapture index of the camera watching the handles
    intrinsics: str | None = None  # its pinhole TOML (`aha teleop camera`)
    handle: str = "handle26"  # the handles' shape (handles.toml)
    left_first_id: int = 17  # the left handle's first tag id
    # The pedals: a pedal device writing lines "AXIS0 AXIS1 MODE DEADMAN ESTOP"; with none,
    # the trajectory's pedal columns (live: the dead-man held).
    pedals: str | None = None
    precise: bool = False  # start in precise mode (half the motion)
