"""The wheeled base: a two-wheel differential drive on one ODrive over CAN (python-can).

`cansimple` (the ODrive CAN Simple protocol, fw-v0.5.6: ids, layouts, enums, errors),
`odrive_can` (the host end of it), `diff_drive` (kinematics and odometry), `base`
(`Base`: bring-up, drive, stop, e-stop, odometry, status, the loop thread).
"""

from .base import Base, BaseConfig, BaseFault, BaseStatus, DriveMode, Odometry, WheelStatus
from .diff_drive import DiffDriveGeometry, Pose

__all__ = [
    "Base",
    "BaseConfig",
    "BaseFault",
    "BaseStatus",
    "DiffDriveGeometry",
    "DriveMode",
    "Odometry",
    "Pose",
    "WheelStatus",
]
