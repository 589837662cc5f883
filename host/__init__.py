"""AhaRobot host: client library and the `aha` command-line tool.

`aharobot.Robot` (host/robot.py) is the whole robot: every board and the base."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .robot import Robot

__version__ = "0.1.0"
__all__ = ["Robot", "__version__"]


def __getattr__(name: str) -> Any:
    # Imported on first use: `aha --help` and the board tools do not load it.
    if name == "Robot":
        from .robot import Robot

        return Robot
    raise AttributeError(f"module 'aharobot' has no attribute {name!r}")
