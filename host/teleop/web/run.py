"""Everything behind `aha teleop serve`, around one robot: its arms' sessions, the
control and status loops, the camera feed and the HTTP server, started and stopped together."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import TYPE_CHECKING

from ..mapping import ArmMapping, ArmRobot
from ..session import TeleopSession
from ..standin import SIDES
from .control import HandleSource, WebTeleop
from .frames import DEFAULT_FPS, FrameFeed, FrameSource
from .server import BackgroundServer, TeleopServer

if TYPE_CHECKING:
    from ...kinematics.arm import ArmKinematics
    from ...robot import Robot


def session_factory(
    kinematics: Mapping[str, ArmKinematics], new_arms: Callable[[], ArmRobot]
) -> Callable[[], TeleopSession]:
    """A new session (new arms, both mappings unengaged) at the start and after each clear
    of the e-stop: what the arms were last sent before the e-stop is not sent again."""

    def new_session() -> TeleopSession:
        arms = new_arms()
        mappings = {side: ArmMapping(side, k, arms) for side, k in kinematics.items()}
        return TeleopSession(arms, mappings)

    return new_session


@contextmanager
def page_server(
    robot: Robot,
    cameras: Mapping[str, FrameSource],
    token: str,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    fps: float = DEFAULT_FPS,
    handles: HandleSource | None = None,
    new_arms: Callable[[], ArmRobot] | None = None,
    kinematics: Mapping[str, ArmKinematics] | None = None,
) -> Iterator[BackgroundServer]:
    """The page served on host:port (0: any free port; `.url` tells) until the block ends;
    then the loops stop with the arms held and the cameras closed. The arms are
    `RobotArms(robot)` and the robot's arm kinematics unless given."""
    if new_arms is None:
        from ..robot_arms import RobotArms

        def new_arms() -> ArmRobot:
            return RobotArms(robot)

    if kinematics is None:
        kinematics = {side: robot.arm(side) for side in SIDES}
    teleop = WebTeleop(robot, session_factory(kinematics, new_arms), handles)
    feed = FrameFeed(cameras, fps)
    server = BackgroundServer(TeleopServer(teleop, feed, token), host, port)
    teleop.start()
    feed.start()
    try:
        yield server
    finally:
        try:
            server.close()
        finally:
            teleop.close()
            feed.close()
