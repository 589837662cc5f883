"""Robot description and kinematics: the description as data (`astra.toml`), forward
kinematics and Jacobians of its chains, closed-form inverse kinematics of the arms, damped
least squares near singularities, straight-line Cartesian moves as joint streams, and a
URDF written from the description."""

from .arm import ArmKinematics, arm_kinematics
from .cartesian import JointStream, Limits, Trapezoid
from .description import (
    DEFAULT_DESCRIPTION,
    Arm,
    Chain,
    Description,
    DescriptionError,
    Drive,
    Joint,
    load,
)
from .ik import ArmSolver, Reason, Solutions, Unreachable
from .transforms import matrix_rpy, pose, rpy_matrix

__all__ = [
    "DEFAULT_DESCRIPTION",
    "Arm",
    "ArmKinematics",
    "ArmSolver",
    "Chain",
    "Description",
    "DescriptionError",
    "Drive",
    "Joint",
    "JointStream",
    "Limits",
    "Reason",
    "Solutions",
    "Trapezoid",
    "Unreachable",
    "arm_kinematics",
    "load",
    "matrix_rpy",
    "pose",
    "rpy_matrix",
]
