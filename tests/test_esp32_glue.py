"""The ESP32 glue compiles against the documented Arduino-ESP32 signatures.

Only a syntax and type check against declaration-only headers
(firmware/tools/arduino_decls): the real image is built by PlatformIO on a user's machine.
"""

from __future__ import annotations

import subprocess

from conftest import REPO_ROOT, need_program

DECLS = REPO_ROOT / "firmware" / "tools" / "arduino_decls"


def test_esp32_glue_type_checks_against_the_arduino_api() -> None:
    gxx = need_program("g++", "g++")
    includes = [f"-I{p}" for p in sorted((REPO_ROOT / "firmware" / "lib").glob("*/src"))]
    for role in (1, 2, 3):
        result = subprocess.run(
            [gxx, "-std=gnu++17", "-fsyntax-only", "-Wall", "-Wextra", "-Werror",
             "-Wdouble-promotion", "-fno-exceptions", "-fno-rtti", f"-I{DECLS}", *includes,
             f"-DAHA_BOARD_ROLE={role}", "firmware/src/esp32/main.cpp"],
            capture_output=True, text=True, check=False, cwd=REPO_ROOT,
        )
        assert result.returncode == 0, result.stderr[-4000:]
