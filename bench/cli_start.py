"""Start-up time of the `aha` CLI: `aha --help` and `aha estop` against `python -c pass`.

    python -m aharobot.bench.cli_start [--runs 15] [--speed 10] [--venv DIR]

`aha estop` talks to a simulated board: `aha sim` (the firmware compiled for this machine
on simulated servos) behind a pseudo-terminal, started here with `--speed` (simulated
seconds per wall second; the board answers at its next tick, 15 ms / speed). Each run
starts every command once, in turn, as a new process (so a machine's load changes all
alike), after one warm-up start of each, with byte-code caching on as in an installed
package (PYTHONDONTWRITEBYTECODE is dropped). Printed per command, for wall time and for
the CPU time the process used (less disturbed when other processes share the cores):
the median with the lowest and highest of the same runs and the spread, and the ratio
of the medians to `python -c pass`'s. Figures against the simulated board say so. A
benchmark, not a test.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from aharobot.bench.timing import Runs

READY_TIMEOUT_S = 300.0  # the first `aha sim` may build the firmware for this machine
WARM_UP_TRIES = 3  # on a busy machine the board may answer its first HELLO late


def commands(python: Path, aha: Path, port: Path) -> dict[str, list[str]]:
    return {
        "python -c pass": [str(python), "-c", "pass"],
        "aha --help": [str(aha), "--help"],
        "aha estop (simulated board)": [str(aha), "estop", "--port", str(port)],
    }


def start_board(aha: Path, link: Path, speed: float) -> subprocess.Popen[str]:
    """`aha sim` serving one arm board behind a pty linked at `link`, once it is ready."""
    sim = subprocess.Popen(
        [str(aha), "sim", "--link", str(link), "--speed", f"{speed:g}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + READY_TIMEOUT_S
    assert sim.stdout is not None
    while time.monotonic() < deadline:
        line = sim.stdout.readline()
        if not line:
            break
        if f"(link {link})" in line:
            return sim
    sim.kill()
    raise SystemExit(f"cli_start: `aha sim` did not start: {line.strip()}")


# As installed: Python keeps byte code (and the schema's cache) after the first start, even
# where this environment turns that off.
TIMED_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def time_here(argv: list[str]) -> tuple[float, float]:
    """Wall time of one start of `argv`, and the CPU time (user + system) it used."""
    start = time.perf_counter()
    child = subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=TIMED_ENV
    )
    assert child.stderr is not None
    errors = child.stderr.read()
    _, status, usage = os.wait4(child.pid, 0)
    elapsed = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
    child.stderr.close()
    if child.returncode != 0:
        text = errors.decode(errors="replace").strip()
        raise SystemExit(f"cli_start: {' '.join(argv)} failed: {text}")
    return elapsed, usage.ru_utime + usage.ru_stime


def time_interleaved(
    cases: dict[str, list[str]], runs: int
) -> tuple[dict[str, Runs], dict[str, Runs]]:
    """Wall and CPU time of each case over `runs` interleaved starts."""
    for argv in cases.values():  # warm-up: page cache, .pyc files (and a board just started)
        for attempt in range(WARM_UP_TRIES):
            try:
                time_here(argv)
                break
            except SystemExit:
                if attempt == WARM_UP_TRIES - 1:
                    raise
    wall: dict[str, list[float]] = {name: [] for name in cases}
    cpu: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(runs):
        for name, argv in cases.items():
            w, c = time_here(argv)
            wall[name].append(w)
            cpu[name].append(c)
    return (
        {name: Runs.of(v) for name, v in wall.items()},
        {name: Runs.of(v) for name, v in cpu.items()},
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=15, help="starts of each command")
    parser.add_argument("--speed", type=float, default=10.0, help="the simulated board's speed")
    parser.add_argument(
        "--venv",
        type=Path,
        default=Path(sys.executable).parent.parent,
        help="the virtual environment whose python and aha are timed (default: this one)",
    )
    args = parser.parse_args(argv)
    python, aha = args.venv / "bin" / "python", args.venv / "bin" / "aha"
    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / "arm"
        sim = start_board(aha, link, args.speed)
        try:
            cases = commands(python, aha, link)
            runs = max(1, args.runs)
            wall, cpu = time_interleaved(cases, runs)
        finally:
            sim.terminate()
            try:
                sim.wait(timeout=30)
            except subprocess.TimeoutExpired:  # a busy machine: do not leave it running
                sim.kill()
                sim.wait()
    print(
        f"CLI start-up of {aha}, {runs} runs per command, interleaved;\n"
        f"`aha estop` against `aha sim --speed {args.speed:g}` (simulated arm board, "
        f"replies within 15 ms / {args.speed:g} = {15 / args.speed:.1f} ms)"
    )
    for title, results in (("wall time", wall), ("CPU time (user + system)", cpu)):
        base = results["python -c pass"].median
        print(f"{title}, ms; x pass = median / median of python -c pass:")
        for name, r in results.items():
            scaled = Runs.of([1e3 * v for v in r.values])
            print(f"  {name:30s} {r.median / base:5.2f} x pass  {scaled.text('.1f', ' ms')}")
    print(f"  ({os.cpu_count()} CPUs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
