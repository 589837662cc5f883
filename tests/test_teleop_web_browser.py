"""The teleoperation page in a real browser (Debian's chromium, headless, driven through
chromium-driver by selenium) against the simulated robot (`Robot.simulated()`, its
rendered head and wrist cameras, `RobotArms`), served on a loopback port:

- camera frames arrive and show their age, the round trip is shown;
- without the token the page's keys are refused and nothing moves; with it, typed into
  the page, the keys and the pedal buttons drive the simulated gripper and base;
- the e-stop, from the keyboard and from the button, stops every board and the base;
  clear (with the token) in between.

One simulated robot and one browser serve the module; the tests run in order."""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from conftest import need_program, need_sil_library

pytest.importorskip("aiohttp")
pytest.importorskip("cv2")
webdriver = pytest.importorskip("selenium.webdriver")

from aharobot.cameras import robot_cameras  # noqa: E402
from aharobot.robot import Robot  # noqa: E402
from aharobot.teleop.robot_arms import RobotArms  # noqa: E402
from aharobot.teleop.web.run import page_server  # noqa: E402
from aharobot.teleop.web.server import NO_TOKEN, BackgroundServer  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402

TOKEN = "browser-test-token"
CAMERA_SIZE = (160, 120)
FEED_FPS = 5.0  # the machine is shared: few frames, small ones
WAIT_S = 20.0  # a first frame, an e-stop seen by every board (a loaded machine is slow)


class Rig:
    def __init__(self, robot: Robot, server: BackgroundServer, driver) -> None:
        self.robot, self.server, self.driver = robot, server, driver
        self.loaded_at = time.monotonic()

    @property
    def arms(self) -> RobotArms:
        return self.server.server.teleop.arms  # the present session's

    def js(self, script: str) -> Any:
        return self.driver.execute_script(f"return {script}")

    def messages(self) -> str:
        return self.driver.find_element(By.ID, "log").text

    def hold_keys(self, keys: list[str], until: float | tuple[str, Callable[[], Any]]) -> None:
        """Hold `keys` for `until` s, or until ("what", condition) holds."""
        actions = ActionChains(self.driver)
        for key in keys:
            actions.key_down(key)
        actions.perform()
        if isinstance(until, tuple):
            wait_for(*until)
        else:
            time.sleep(until)
        actions = ActionChains(self.driver)
        for key in reversed(keys):
            actions.key_up(key)
        actions.perform()


def wait_for(what: str, condition: Callable[[], Any], timeout: float = WAIT_S) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"not within {timeout} s: {what}")


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    chromium = need_program("chromium", "chromium")
    chromedriver = need_program("chromedriver", "chromium-driver")
    need_sil_library()
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--window-size=1400,1000", "--no-first-run", "--disable-extensions"):
        options.add_argument(flag)  # fmt: skip
    with Robot.simulated(seed=5, speed=1.0) as robot:
        robot.enable()
        cameras = robot_cameras(robot, *CAMERA_SIZE)
        with page_server(robot, cameras, TOKEN, fps=FEED_FPS) as server:
            assert server.host == "127.0.0.1"
            driver = webdriver.Chrome(options=options, service=Service(chromedriver))
            try:
                rig = Rig(robot, server, driver)
                driver.get(server.url)  # no token: a watcher
                yield rig
            finally:
                driver.quit()


def test_camera_frames_arrive_and_the_latencies_are_shown(rig: Rig) -> None:
    for name in ("head", "left_wrist", "right_wrist"):
        wait_for(f"a {name} frame", lambda n=name: rig.js(
            f"document.getElementById('cam-{n}')?.dataset.frames > 0"))  # fmt: skip
        width = rig.js(f"document.getElementById('cam-{name}').naturalWidth")
        assert width == CAMERA_SIZE[0]
    # Ages on the host's clock as the page estimates it from the pings (to within half a
    # round trip): no frame is older than the page's first look at the feeds.
    shown = ("[$('cam-head').dataset.arrivalAgeMs, $('age-head').dataset.ageMs,"
             " $('latency').dataset.rttMs]")  # fmt: skip
    arrival_ms, age_ms, rtt_ms = (float(v) for v in wait_for(
        "the latencies", lambda: rig.js(f"{shown}.every(Boolean) && {shown}")))
    since_load_ms = 1000.0 * (time.monotonic() - rig.loaded_at)
    assert 0.0 < rtt_ms < since_load_ms
    assert -rtt_ms / 2 <= arrival_ms < since_load_ms and -rtt_ms / 2 <= age_ms < since_load_ms
    assert rig.driver.find_element(By.ID, "age-head").text.endswith(" ms old")
    wait_for("the joint table", lambda: rig.driver.find_elements(By.ID, "joint-right.gripper"))


def test_without_the_token_keys_are_refused_and_nothing_moves(rig: Rig) -> None:
    before = rig.robot.positions(["right.gripper"])["right.gripper"]
    rig.hold_keys([Keys.SPACE, "d"], 1.0)
    wait_for("the refusal", lambda: NO_TOKEN in rig.messages())
    assert rig.driver.find_element(By.ID, "pilot").text == "watching"
    assert "right.gripper" not in rig.arms.commanded()
    after = rig.robot.positions(["right.gripper"])["right.gripper"]
    assert abs(after - before) < math.radians(0.5)


def test_with_the_token_the_keys_close_the_gripper(rig: Rig) -> None:
    rig.driver.find_element(By.ID, "token").send_keys(TOKEN)
    rig.driver.find_element(By.ID, "take").click()
    wait_for("control", lambda: rig.driver.find_element(By.ID, "pilot").text == "in control")
    before = rig.robot.positions(["right.gripper"])["right.gripper"]
    board, info = rig.robot.joint("right.gripper")
    config = board.joint_config(info.name)
    half_closed = (config.q_min + config.q_max) / 2
    # Dead-man + close: the closure rises at 1 per s (the steps slower under load, and a
    # command a loaded link dropped is not resent: past half way is the test).
    rig.hold_keys([Keys.SPACE, "d"], ("the gripper commanded past half closed", lambda: (
        rig.arms.commanded().get("right.gripper", config.q_min) > half_closed)))
    wait_for("the gripper closing", lambda: abs(
        rig.robot.positions(["right.gripper"])["right.gripper"] - before) > math.radians(5))
    wait_for("the page showing it", lambda: abs(float(rig.js(
        "document.getElementById('joint-right.gripper').dataset.q")) - before) > math.radians(5))
    status = rig.js("document.getElementById('arms').innerText")
    shown = re.search(r"right\s+no tracker: holding\s+(\d+) % closed", status)
    assert shown and int(shown.group(1)) >= 50, status


def test_the_pedal_buttons_drive_the_base(rig: Rig) -> None:
    rig.driver.find_element(By.CSS_SELECTOR, '.pedal[data-key="tab"]').click()
    wait_for("base mode", lambda: rig.driver.find_element(By.ID, "mode").text == "base")
    start = rig.robot.base.odometry().distance_m
    dead_man = rig.driver.find_element(By.CSS_SELECTOR, '.pedal[data-key="space"]')
    forward = rig.driver.find_element(By.CSS_SELECTOR, '.pedal[data-key="w"]')
    ActionChains(rig.driver).click_and_hold(dead_man).perform()
    assert "held" in dead_man.get_attribute("class")
    # The dead-man button held by the pointer, w on the keyboard: forward at BASE_SPEED_M_S.
    rig.hold_keys(["w"], ("the base driving 5 cm", lambda: (
        rig.robot.base.odometry().distance_m > start + 0.05)))
    assert "held" not in forward.get_attribute("class")
    ActionChains(rig.driver).release(dead_man).perform()
    wait_for("the base stopping with the dead-man released",
             lambda: abs(rig.robot.base.odometry().v) < 0.01)  # fmt: skip
    wait_for("the page showing it", lambda: float(rig.js(
        "document.getElementById('base').dataset.distance") or 0) > start + 0.05)
    rig.driver.find_element(By.CSS_SELECTOR, '.pedal[data-key="tab"]').click()  # arm mode again


def estopped_everywhere(rig: Rig) -> None:
    wait_for("every board and the base e-stopped", lambda: rig.robot.status().all_stopped)
    wait_for("the page showing it", lambda: rig.js(
        "document.getElementById('robot-state').dataset.allStopped") == "true")  # fmt: skip
    shown = rig.js("[...document.querySelectorAll('#boards .board')]"
                   ".map((b) => [b.dataset.board, b.dataset.estopped])")  # fmt: skip
    assert dict(shown) == dict.fromkeys(rig.robot.boards, "true")
    assert "E-STOPPED" in rig.js("document.getElementById('banner').innerText")


def test_estop_from_the_keyboard_then_clear_then_from_the_button(rig: Rig) -> None:
    ActionChains(rig.driver).send_keys(Keys.ESCAPE).perform()
    estopped_everywhere(rig)
    rig.hold_keys([Keys.SPACE, "a"], 0.5)  # latched: opening the gripper does nothing
    assert rig.robot.status().all_stopped
    rig.driver.find_element(By.ID, "clear").click()
    wait_for("cleared", lambda: not rig.robot.status().boards["right_arm"].estopped)
    wait_for("the page showing it", lambda: rig.js(
        "document.getElementById('robot-state').dataset.allStopped") == "false")  # fmt: skip
    rig.driver.find_element(By.ID, "estop").click()
    estopped_everywhere(rig)
