"""Start-up time of the `aha` CLI: `aha --help` and `aha estop` against `python -c pass`.

    python -m aharobot.bench.cli_start [--runs 15] [--speed 10] [--venv DIR]

`aha estop` talks to a simulated board: `aha sim` (the firmware compiled for this machine
on simulated servos) behind a pseudo-terminal, started here with `--speed` (simulated
seconds per wall second; the board answers at its next tick, 15 ms / speed). Each run
starts every command once, in turn, as a new process (so a machine's load changes all
alike), timed around `subprocess.run` after one warm-up start of each, with byte-code
caching on as in an installed package (PYTHONDONTWRITEBYTECODE is dropped). Printed per
command: the median wall time with the lowest and highest of the same runs, and its
ratio to `python -c pass` (medians). Figures against the simulated board say so. A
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


def time_here(argv: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=TIMED_ENV
    )
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"cli_start: {' '.join(argv)} failed: {done.stderr.strip()}")
    return elapsed


def time_interleaved(cases: dict[str, list[str]], runs: int) -> dict[str, Runs]:
    for argv in cases.values():  # warm-up: page cache, .pyc files
        time_here(argv)
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(runs):
        for name, argv in cases.items():
            times[name].append(time_here(argv))
    return {name: Runs.of(values) for name, values in times.items()}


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
            results = time_interleaved(cases, runs)
        finally:
            sim.terminate()
            sim.wait(timeout=10)
    print(
        f"CLI start-up of {aha}, {runs} runs per command, interleaved;\n"
        f"`aha estop` against `aha sim --speed {args.speed:g}` (simulated arm board, "
        f"replies within 15 ms / {args.speed:g} = {15 / args.speed:.1f} ms)"
    )
    print(f"  {'command':30s} {'median ms':>9s} {'lowest..highest ms':>19s} {'x pass':>7s}")
    base = results["python -c pass"].median
    for name, r in results.items():
        span = f"{1e3 * r.low:.1f}..{1e3 * r.high:.1f}"
        print(f"  {name:30s} {1e3 * r.median:9.1f} {span:>19s} {r.median / base:7.2f}")
    print(f"  ({os.cpu_count()} CPUs; the ratio is the median over the median of python -c pass)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
