"""`aha teleop serve`: one-line errors for bad options, and a run against the simulated
robot in a subprocess (the printed address and token, the status, an e-stop without the
token, a clear refused without it, Ctrl-C)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest

pytest.importorskip("aiohttp")
pytest.importorskip("cv2")

from aharobot.errors import EXIT_OK, EXIT_USAGE
from conftest import need_sil_library
from test_cli_fakeboard import aha, one_line_error

STARTUP_S = 120.0  # the simulated robot homes its lifts first; a shared machine is slow


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--token", "short"], "at least 8"),
        (["--port-http", "70000"], "--port-http"),
        (["--camera", "head"], "NAME=DEVICE"),
        (["--camera-size", "320"], "WIDTHxHEIGHT"),
        (["--camera-size", "8x8"], "16 to 4096"),
        (["--fps", "0"], "--fps"),
        (["--track-camera", "0"], "needs --intrinsics"),
    ],
)
def test_bad_options_are_one_line_errors(capsys, argv: list[str], words: str) -> None:
    code, _, err = aha(capsys, "teleop", "serve", "--sim", *argv)
    assert code == EXIT_USAGE
    assert words in one_line_error(err)


def request(url: str, method: str = "GET", headers: dict[str, str] | None = None):
    req = urllib.request.Request(url, method=method, headers=headers or {})
    with urllib.request.urlopen(req, timeout=10) as response:
        return json.loads(response.read())


def test_serve_runs_the_page_against_the_simulated_robot() -> None:
    need_sil_library()
    command = [sys.executable, "-m", "aharobot.cli", "teleop", "serve", "--sim",
               "--port-http", "0", "--fps", "2", "--camera-size", "64x48"]  # fmt: skip
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          env=env) as process:  # fmt: skip
        try:
            first = process.stdout.readline()  # waits for the robot and the server
            match = re.fullmatch(r"teleop page: (http://127\.0\.0\.1:\d+/)#token=(\S+)\n", first)
            assert match, first + process.stderr.read() if process.poll() is not None else first
            url, token = match.groups()
            assert process.stdout.readline() == (
                f"token: {token} (needed to move the robot; the e-stop needs none)\n")
            assert "3 camera feeds: head, left_wrist, right_wrist" in process.stdout.readline()
            end = time.monotonic() + STARTUP_S
            while (status := request(url + "api/status"))["robot"] is None:
                assert time.monotonic() < end
                time.sleep(0.2)
            assert {b["name"] for b in status["robot"]["boards"]} == {
                "left_arm", "right_arm", "head", "lift"}  # fmt: skip
            assert not status["piloted"] and not status["estopped"]
            with pytest.raises(urllib.error.HTTPError) as refused:
                request(url + "api/clear", "POST")
            assert refused.value.code == 403
            assert request(url + "api/estop", "POST")["failed"] == []
            while not request(url + "api/status")["robot"]["all_stopped"]:
                assert time.monotonic() < end
                time.sleep(0.2)
            cleared = request(url + "api/clear", "POST", {"Authorization": f"Bearer {token}"})
            assert cleared == {"cleared": True}
        finally:
            process.send_signal(signal.SIGINT)
            out, err = process.communicate(timeout=60)
    assert process.returncode == EXIT_OK, err
    assert "stopped: the arms hold where they are" in out
