"""Everything behind `aha teleop serve`, around one robot: its arms' sessions, the
control and status loops, the camera feed and the HTTP server, started and stopped together."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import TYPE_CHECKING

from ..mapping import ArmMapping, ArmRobot
from ..session import TeleopSession
from .control import HandleSource, RobotControl, WebTeleop
from .frames import DEFAULT_FPS, FrameFeed, FrameSource
from .server import BackgroundServer, TeleopServer

if TYPE_CHECKING:
    from ...kinematics.arm import ArmKinematics


def session_factory(
    kinematics: Mapping[str, ArmKinematics],
) -> Callable[[ArmRobot], TeleopSession]:
    """A new session (both arms' mappings, unengaged) over the arms, at start and after
    each clear of the e-stop."""

    def new_session(arms: ArmRobot) -> TeleopSession:
        mappings = {side: ArmMapping(side, k, arms) for side, k in kinematics.items()}
        return TeleopSession(arms, mappings)

    return new_session


@contextmanager
def page_server(
    robot: RobotControl,
    arms: ArmRobot,
    kinematics: Mapping[str, ArmKinematics],
    cameras: Mapping[str, FrameSource],
    token: str,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    fps: float = DEFAULT_FPS,
    handles: HandleSource | None = None,
) -> Iterator[BackgroundServer]:
    """The page served on host:port (0: any free port; `.url` tells) until the block ends;
    then the loops stop with the arms held and the cameras closed."""
    teleop = WebTeleop(robot, arms, session_factory(kinematics), handles)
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
