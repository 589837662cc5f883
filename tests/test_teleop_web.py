"""The teleoperation page's server, through its handlers (aiohttp's test client): the
token guards every motion input and the e-stop needs none, the pilot's keys reach the
session through the pedal mapping, a silent or departed pilot leaves the arms held, and
the camera feeds carry JPEG frames stamped with their read time.

The arms are the kinematic stand-in (it records every command), the robot a recorder of
e-stops and clears; the page in a real browser against the simulated robot is
tests/test_teleop_web_browser.py."""

from __future__ import annotations

import asyncio
import json
import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

import numpy as np
import pytest

pytest.importorskip("aiohttp")
cv2 = pytest.importorskip("cv2")

from aharobot.robot import RobotStatus  # noqa: E402
from aharobot.teleop.camera import CameraIntrinsics  # noqa: E402
from aharobot.teleop.geometry import load_handle  # noqa: E402
from aharobot.teleop.mapping import MAX_JUMP_M, Status  # noqa: E402
from aharobot.teleop.pedals import BASE_SPEED_M_S, KEY_HOLD_S, Mode  # noqa: E402
from aharobot.teleop.render import render_handle  # noqa: E402
from aharobot.teleop.standin import KinematicRobot  # noqa: E402
from aharobot.teleop.tracker import HandleTracker  # noqa: E402
from aharobot.teleop.trajectory import synthetic_pose  # noqa: E402
from aharobot.teleop.web.control import PILOT_TIMEOUT_S, WebTeleop  # noqa: E402
from aharobot.teleop.web.frames import FrameFeed  # noqa: E402
from aharobot.teleop.web.handles import TrackedHandles  # noqa: E402
from aharobot.teleop.web.run import session_factory  # noqa: E402
from aharobot.teleop.web.server import (  # noqa: E402
    FRAME_HEADER,
    MJPEG_BOUNDARY,
    NO_TOKEN,
    TeleopServer,
    new_token,
)
from aiohttp import WSMsgType  # noqa: E402
from aiohttp.test_utils import TestClient, TestServer  # noqa: E402

STEP_S = 1.0 / 30


@dataclass
class RecordingRobot:
    """The whole-robot calls the page makes, recorded."""

    calls: list[str] = field(default_factory=list)

    def status(self) -> RobotStatus:
        return RobotStatus({}, None)

    def estop(self) -> list[str]:
        self.calls.append("estop")
        return []

    def clear(self) -> None:
        self.calls.append("clear")

    def enable(self) -> None:
        self.calls.append("enable")


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class StripeCamera:
    """A synthetic camera: a grey ramp with a white stripe that moves one step per read."""

    def __init__(self, name: str, width: int = 64, height: int = 48) -> None:
        self.name, self.width, self.height = name, width, height
        self.reads = 0
        self.closed = False

    def read(self) -> np.ndarray:
        image = np.tile(np.linspace(0, 200, self.width, dtype=np.uint8), (self.height, 1))
        image[:, (4 * self.reads) % self.width] = 255
        self.reads += 1
        return np.repeat(image[:, :, None], 3, axis=2)

    def close(self) -> None:
        self.closed = True


@dataclass
class Rig:
    client: TestClient
    server: TeleopServer
    teleop: WebTeleop
    arms: KinematicRobot
    robot: RecordingRobot
    clock: Clock
    feed: FrameFeed

    def step(self, seconds: float) -> None:
        """Session steps at 30 Hz for `seconds` of the fake clock."""
        for _ in range(round(seconds / STEP_S)):
            self.clock.t += STEP_S
            self.teleop.step()


def run(test: Callable[[Rig], Awaitable[None]], handles: TrackedHandles | None = None) -> None:
    async def main() -> None:
        arms, robot, clock = KinematicRobot(), RecordingRobot(), Clock()
        teleop = WebTeleop(robot, session_factory(arms.arms, lambda: arms), handles, clock=clock)
        feed = FrameFeed({"head": StripeCamera("head"), "left_wrist": StripeCamera("left_wrist")},
                         clock=clock)  # fmt: skip
        server = TeleopServer(teleop, feed, new_token())
        async with TestClient(TestServer(server.app())) as client:
            await test(Rig(client, server, teleop, arms, robot, clock, feed))

    asyncio.run(main())


async def receive(ws, kind: str) -> dict:
    """The next message of type `kind` (status pushes in between are skipped)."""
    while True:
        msg = await asyncio.wait_for(ws.receive(), 5.0)
        assert msg.type == WSMsgType.TEXT, msg
        message = json.loads(msg.data)
        if message["type"] == kind:
            return message


async def pilot(rig: Rig):
    ws = await rig.client.ws_connect("/ws")
    await ws.send_json({"type": "hello", "token": rig.server.token})
    assert (await receive(ws, "auth"))["ok"]
    assert (await receive(ws, "control"))["pilot"]
    return ws


async def settle() -> None:
    await asyncio.sleep(0.05)  # the server's handler runs on this loop


def moved(arms: KinematicRobot) -> bool:
    """Anything sent that moves: joint targets, a gripper, the base at a non-zero speed."""
    return bool(arms.targets or arms.grippers or any(v or w for v, w in arms.drives))


def test_page_and_its_files_are_served() -> None:
    async def test(rig: Rig) -> None:
        page = await rig.client.get("/")
        assert page.status == 200
        text = await page.text()
        assert 'id="estop"' in text and "/static/app.js" in text
        for name in ("app.js", "style.css"):
            assert (await rig.client.get(f"/static/{name}")).status == 200

    run(test)


def test_without_the_token_keys_and_clear_are_refused_and_nothing_moves() -> None:
    async def test(rig: Rig) -> None:
        ws = await rig.client.ws_connect("/ws")
        await ws.send_json({"type": "key", "key": "space", "down": True})
        refused = await receive(ws, "refused")
        assert refused["what"] == "key space" and refused["why"] == NO_TOKEN
        await ws.send_json({"type": "hello", "token": rig.server.token[:-1] + "?"})
        assert not (await receive(ws, "auth"))["ok"]
        for key in ("space", "d", "w"):
            await ws.send_json({"type": "key", "key": key, "down": True})
            assert (await receive(ws, "refused"))["why"] == NO_TOKEN
        await ws.send_json({"type": "clear"})
        assert (await receive(ws, "refused"))["what"] == "clear"
        rig.step(1.0)
        assert not moved(rig.arms) and not rig.arms.drives  # not a single step was run
        assert not rig.teleop.snapshot()["piloted"]
        response = await rig.client.post("/api/clear")
        assert response.status == 403
        response = await rig.client.post("/api/clear", headers={"Authorization": "Bearer x"})
        assert response.status == 403
        assert rig.robot.calls == []

    run(test)


def test_the_estop_needs_no_token_and_latches_until_a_clear_with_the_token() -> None:
    async def test(rig: Rig) -> None:
        watcher = await rig.client.ws_connect("/ws")
        await watcher.send_json({"type": "estop"})
        assert (await receive(watcher, "estopped"))["failed"] == []
        response = await rig.client.post("/api/estop")
        assert response.status == 200 and (await response.json())["estopped"]
        assert rig.robot.calls == ["estop", "estop"]
        ws = await pilot(rig)
        for key in ("space", "d"):
            await ws.send_json({"type": "key", "key": key, "down": True})
        await settle()
        rig.step(0.5)
        assert not moved(rig.arms)  # latched: the pilot's keys do nothing
        assert rig.teleop.snapshot()["estopped"]
        headers = {"Authorization": f"Bearer {rig.server.token}"}
        assert (await rig.client.post("/api/clear", headers=headers)).status == 200
        assert rig.robot.calls[2:] == ["clear", "enable"]
        assert not rig.teleop.snapshot()["estopped"]

    run(test)


def test_the_pilots_keys_go_through_the_pedals_to_the_arms() -> None:
    async def test(rig: Rig) -> None:
        ws = await pilot(rig)
        await ws.send_json({"type": "key", "key": "d", "down": True})
        await settle()
        rig.step(0.3)
        assert not rig.arms.grippers  # no dead-man: nothing
        await ws.send_json({"type": "key", "key": "space", "down": True})
        await ws.send_json({"type": "key", "key": "d", "down": True})  # as the page re-sends
        await settle()
        rig.step(0.5)
        closure = rig.arms.grippers["right"]
        assert 0.3 < closure < 0.6  # GRIPPER_RATE_PER_S 1/s for 0.5 s, past the dead zone
        assert rig.teleop.snapshot()["dead_man"]
        # No handle is tracked: the arms hold ("lost") and no joint target is sent.
        assert {a["status"] for a in rig.teleop.snapshot()["arms"].values()} == {"lost"}
        assert not rig.arms.targets and rig.arms.holds["right"] > 0
        # A tap of tab shorter than a step still toggles the mode; then w drives.
        await ws.send_json({"type": "key", "key": "tab", "down": True})
        await ws.send_json({"type": "key", "key": "tab", "down": False})
        await ws.send_json({"type": "key", "key": "w", "down": True})
        await ws.send_json({"type": "key", "key": "space", "down": True})
        await settle()
        rig.step(0.2)
        assert rig.teleop.snapshot()["mode"] == Mode.BASE.value
        assert rig.arms.drives[-1] == (pytest.approx(BASE_SPEED_M_S), 0.0)
        await ws.send_json({"type": "key", "key": "space", "down": False})
        await settle()
        rig.step(STEP_S)
        assert rig.arms.drives[-1] == (0.0, 0.0)  # dead-man released: the base stops

    run(test)


def test_a_held_key_lasts_while_the_page_resends_it() -> None:
    async def test(rig: Rig) -> None:
        ws = await pilot(rig)
        for _ in range(5):  # the page re-sends its held keys with every ping
            await ws.send_json({"type": "key", "key": "space", "down": True})
            await settle()
            rig.clock.t += KEY_HOLD_S - 0.1
            assert rig.teleop.pedals(rig.clock.t).dead_man
        rig.clock.t += 0.2  # a page gone silent: the key expires, the arms hold
        assert not rig.teleop.pedals(rig.clock.t).dead_man
        assert KEY_HOLD_S < PILOT_TIMEOUT_S  # the pilot's time-out is the second guard

    run(test)


def test_a_second_page_with_the_token_takes_control_and_a_pilot_leaving_holds() -> None:
    async def test(rig: Rig) -> None:
        first = await pilot(rig)
        second = await pilot(rig)
        control = await receive(first, "control")
        assert not control["pilot"] and "another page" in control["why"]
        await first.send_json({"type": "key", "key": "space", "down": True})
        assert (await receive(first, "refused"))["why"] == "this page does not hold control"
        await second.send_json({"type": "key", "key": "space", "down": True})
        await settle()
        rig.step(0.2)
        holds = dict(rig.arms.holds)
        drives = len(rig.arms.drives)
        await second.close()
        await settle()
        assert not rig.teleop.snapshot()["piloted"]
        rig.step(0.5)  # one step with the pedals released, then none
        assert len(rig.arms.drives) == drives + 1 and rig.arms.drives[-1] == (0.0, 0.0)
        assert all(rig.arms.holds[side] == holds[side] + 1 for side in holds)

    run(test)


def test_ping_is_answered_with_the_server_clock_and_status_is_pushed() -> None:
    async def test(rig: Rig) -> None:
        ws = await rig.client.ws_connect("/ws")
        await ws.send_json({"type": "ping", "id": 7, "t": 1.5})
        pong = await receive(ws, "pong")
        assert (pong["id"], pong["t"], pong["server_t"]) == (7, 1.5, rig.clock.t)
        status = await receive(ws, "status")
        assert set(status["cameras"]) == {"head", "left_wrist"}
        assert status["pilot"] is False and status["mode"] == Mode.ARM.value
        await ws.send_str("not json")
        assert (await receive(ws, "refused"))["why"] == "not JSON"
        await ws.send_json({"type": "key", "key": "q", "down": True})
        assert (await receive(ws, "refused"))["why"] == NO_TOKEN

    run(test)


def test_unknown_keys_from_the_pilot_are_refused() -> None:
    async def test(rig: Rig) -> None:
        ws = await pilot(rig)
        await ws.send_json({"type": "key", "key": "q", "down": True})
        assert "unknown key" in (await receive(ws, "refused"))["why"]

    run(test)


def test_the_video_websocket_sends_stamped_jpeg_frames_on_request() -> None:
    async def test(rig: Rig) -> None:
        ws = await rig.client.ws_connect("/video/head")
        await settle()
        rig.feed.capture()  # the feed reads only watched cameras
        camera = rig.feed.cameras["head"]
        assert camera.reads == 1 and rig.feed.cameras["left_wrist"].reads == 0
        msg = await asyncio.wait_for(ws.receive(), 5.0)
        assert msg.type == WSMsgType.BINARY
        t, seq = FRAME_HEADER.unpack_from(msg.data)
        image = cv2.imdecode(np.frombuffer(msg.data[FRAME_HEADER.size:], np.uint8),
                             cv2.IMREAD_COLOR)  # fmt: skip
        assert (t, seq) == (rig.clock.t, 1) and image.shape == (48, 64, 3)
        assert image[:, 0].mean() > 200  # the stripe of the first read, at column 0
        rig.clock.t += 0.1
        rig.feed.capture()
        await ws.send_str("next")
        msg = await asyncio.wait_for(ws.receive(), 5.0)
        assert FRAME_HEADER.unpack_from(msg.data) == (rig.clock.t, 2)
        await ws.close()
        await settle()
        rig.feed.capture()
        assert camera.reads == 2  # nobody watches: not read

    run(test)


def test_mjpeg_stream_and_an_unknown_camera() -> None:
    async def test(rig: Rig) -> None:
        assert (await rig.client.get("/video/nose")).status == 404
        assert (await rig.client.get("/camera/nose.mjpg")).status == 404
        rig.feed.capture()
        response = await rig.client.get("/camera/left_wrist.mjpg")
        assert response.headers["Content-Type"].startswith("multipart/x-mixed-replace")
        rig.feed.capture()
        part = await asyncio.wait_for(response.content.readuntil(b"\r\n\r\n"), 5.0)
        assert part.startswith(f"--{MJPEG_BOUNDARY}".encode()) and b"image/jpeg" in part
        length = int(part.split(b"Content-Length: ")[1].split(b"\r\n")[0])
        jpeg = await response.content.readexactly(length)
        assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).shape == (48, 64, 3)
        response.close()

    run(test)


class HandleCamera:
    """The right hand's handle rendered where `position` puts it (camera frame, m)."""

    TILT_RAD = math.pi - 0.5  # the handle's top towards the camera and up: tags in view

    def __init__(self, camera: CameraIntrinsics) -> None:
        self.name, self.width, self.height = "tracking", camera.width, camera.height
        self.camera = camera
        self.model = load_handle("handle26")
        truth = synthetic_pose("right", 0.0, self.TILT_RAD)
        self.rotation, self.position = truth.rotation, truth.position.copy()

    def read(self) -> np.ndarray:
        grey = render_handle(self.model, self.camera, self.rotation, self.position)
        return np.repeat(grey[:, :, None], 3, axis=2)

    def close(self) -> None:
        pass


def test_a_tracked_handle_moves_the_arm_and_a_jump_is_held() -> None:
    intrinsics = CameraIntrinsics.from_fov(640, 360)
    camera = HandleCamera(intrinsics)
    tracker = HandleTracker(camera.model, intrinsics, alpha=1.0)
    handles = TrackedHandles(camera, {"right": tracker})

    def statuses(rig: Rig) -> tuple[str, str]:
        arms = rig.teleop.snapshot()["arms"]
        return arms["right"]["status"], arms["left"]["status"]

    async def test(rig: Rig) -> None:
        ws = await pilot(rig)
        await ws.send_json({"type": "key", "key": "space", "down": True})
        await settle()
        rig.step(STEP_S)
        assert statuses(rig) == (Status.ENGAGED.value, Status.LOST.value)
        assert rig.teleop.snapshot()["tracker"] and not rig.arms.targets
        start = rig.arms.arm_pose("right")[:3, 3]
        camera.position[0] += 0.01  # 10 mm to the image's right: the robot's left
        rig.step(STEP_S)
        assert statuses(rig)[0] == Status.TRACKING.value
        moved_m = rig.arms.arm_pose("right")[:3, 3] - start
        assert moved_m[1] == pytest.approx(0.01, abs=0.004) and len(rig.arms.targets) == 1
        camera.position[0] += 2 * MAX_JUMP_M  # a tracking error: rejected, the arm holds
        rig.step(STEP_S)
        right = rig.teleop.snapshot()["arms"]["right"]
        assert right["status"] == Status.JUMP.value and "jumped" in right["note"]
        assert len(rig.arms.targets) == 1
        camera.position[2] = -1.0  # behind the camera: lost, the arm holds
        rig.step(STEP_S)
        assert statuses(rig)[0] == Status.LOST.value and len(rig.arms.targets) == 1

    run(test, handles)
