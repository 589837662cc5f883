"""Latencies of the teleoperation page (`aha teleop serve`) in a real browser: headless
chromium (Debian's, through chromium-driver and selenium) on this machine, the page over
loopback, against the simulated robot (`Robot.simulated()` in real time, its rendered
head and wrist cameras, `RobotArms`).

Measured, while the page shows all three feeds:
- the control websocket's round trip, as the page shows it (a ping every 200 ms);
- each frame's age, from the host reading it (after rendering it) on the host's clock
  (the page's estimate of it from the pings): on arrival, when the page has decoded it,
  and on screen as the page shows it (sampled: it grows until the next frame);
- frames per s reaching the page, per camera;
- key to command: from just before selenium sends a key (d, with the dead-man held) to
  the first gripper target the arms adapter sends for it. An upper bound of what an
  operator sees: it includes selenium's and chromium-driver's own time and waits for the
  next 30 Hz control step.

Simulated robot; the browser, the server and the simulator share this machine's cores.

Run: python -m aharobot.bench.teleop_web_latency [--seconds 20] [--fps 10] [--presses 10]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Sequence

TOKEN = "latency-bench-token"
CAMERA_SIZE = (320, 240)
SAMPLE_S = 0.2


def summary(values: Sequence[float]) -> str:
    ordered = sorted(values)
    p95 = ordered[min(len(ordered) - 1, round(0.95 * (len(ordered) - 1)))]
    return (f"median {statistics.median(ordered):.1f}, p95 {p95:.1f}, "
            f"max {ordered[-1]:.1f} (n={len(ordered)})")  # fmt: skip


def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--window-size=1400,1000"):
        options.add_argument(flag)  # fmt: skip
    return webdriver.Chrome(options=options, service=Service("/usr/bin/chromedriver"))


def key_to_command(driver, arms, presses: int) -> list[float]:
    """ms from sending d (then a) to the first gripper target, the dead-man held."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    sent: list[float] = []
    original = arms.set_gripper

    def recording(arm: str, closure: float) -> None:
        sent.append(time.monotonic())
        original(arm, closure)

    arms.set_gripper = recording
    ActionChains(driver).key_down(Keys.SPACE).perform()
    time.sleep(0.5)
    latencies = []
    for k in range(presses):
        key = "d" if k % 2 == 0 else "a"  # close, then open: the gripper never saturates
        sent.clear()
        start = time.monotonic()
        ActionChains(driver).key_down(key).perform()
        while not sent and time.monotonic() - start < 5.0:
            time.sleep(0.001)
        if sent:
            latencies.append(1000.0 * (sent[0] - start))
        time.sleep(0.3)
        ActionChains(driver).key_up(key).perform()
        time.sleep(0.3)
    ActionChains(driver).key_up(Keys.SPACE).perform()
    arms.set_gripper = original
    return latencies


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="feeds sampled this long")
    parser.add_argument("--fps", type=float, default=10.0, help="camera frames per s (10)")
    parser.add_argument("--presses", type=int, default=10, help="key presses timed (10)")
    a = parser.parse_args(argv)

    from aharobot.cameras import robot_cameras
    from aharobot.robot import Robot
    from aharobot.teleop.web.run import page_server

    with Robot.simulated(speed=1.0) as robot:
        robot.enable()
        cameras = robot_cameras(robot, *CAMERA_SIZE)
        with page_server(robot, cameras, TOKEN, fps=a.fps) as server:
            driver = browser()
            try:
                driver.get(f"{server.url}#token={TOKEN}")
                names = list(cameras)
                frames = "[" + ",".join(f"+document.getElementById('cam-{n}')?.dataset.frames"
                                        for n in names) + "]"  # fmt: skip
                while not all(driver.execute_script(f"return {frames}")):
                    time.sleep(0.2)
                rtts: list[float] = []
                ages: dict[str, list[float]] = {n: [] for n in names}
                arrivals: dict[str, dict[str, float]] = {n: {} for n in names}
                first = driver.execute_script(f"return {frames}")
                start = time.monotonic()
                while time.monotonic() - start < a.seconds:
                    time.sleep(SAMPLE_S)
                    rtt = driver.execute_script(
                        "return document.getElementById('latency').dataset.rttMs")
                    if rtt:
                        rtts.append(float(rtt))
                    for n in names:
                        age, arrival, number = driver.execute_script(
                            f"return [document.getElementById('age-{n}').dataset.ageMs, "
                            f"document.getElementById('cam-{n}').dataset.arrivalAgeMs, "
                            f"document.getElementById('cam-{n}').dataset.frames]")  # fmt: skip
                        if age:
                            ages[n].append(float(age))
                        if arrival:
                            arrivals[n][number] = float(arrival)  # each frame once
                elapsed = time.monotonic() - start
                last = driver.execute_script(f"return {frames}")
                presses = key_to_command(driver, server.server.teleop.arms, a.presses)
            finally:
                driver.quit()
    print(f"simulated robot, headless chromium over loopback, {CAMERA_SIZE[0]}x"
          f"{CAMERA_SIZE[1]} feeds at {a.fps:g} frames/s, {a.seconds:g} s sampled")
    print(f"websocket round trip (ms): {summary(rtts)}")
    for n, before, after in zip(names, first, last, strict=True):
        print(f"{n}: {(after - before) / elapsed:.1f} frames/s reached the page; frame age "
              f"on arrival (ms): {summary(list(arrivals[n].values()))}; on screen, sampled "
              f"every {SAMPLE_S:g} s (ms): {summary(ages[n])}")
    if presses:
        print(f"key to gripper command (ms, upper bound): {summary(presses)}")


if __name__ == "__main__":
    main()
