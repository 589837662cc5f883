"""ESTIMATE of the firmware's compute time per tick on the ESP32, from instruction counts.

The SIL's board clock advances by bus time, plus this estimate charged once per tick
(`aharobot.sil.compute_estimate`). This counts the instructions the host build (x86-64)
executes inside `aha::app::Board::tick` with valgrind's callgrind, on the scenario of
`bench.sim_speed` (every joint enabled and moving, telemetry every tick), less what on
the ESP32 is not the firmware's own work: the simulated bus and link
(`aha::sil::SimBus`, with the Python it calls) and the host byte sink (a Python callback
here, the serial driver there).
Those instructions are scaled to a 240 MHz Xtensa LX6 with two stated assumptions:

- INSTRUCTION_RATIO Xtensa instructions per x86-64 instruction (a RISC core without
  x86's memory operands and complex addressing: more, simpler instructions);
- CPI cycles per Xtensa instruction (in-order core, loads from flash through its cache,
  single-precision FPU).

It is an estimate, not a measurement: the board reports its real tick time
(`BoardStats.last_tick_us`) when run on the ESP32. Needs valgrind (Debian: valgrind);
a run takes a few minutes (Python and numba start under valgrind).

The constants of the scaling, and the instruction counts the SIL charges each board's tick
(what this prints, rounded), are in `aharobot.sil.compute_estimate`.

Run: python -m aharobot.bench.firmware_cost [--board arm|joint|head] [--ticks 300]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from aharobot.sil.compute_estimate import (
    CPI,
    ESP32_MHZ,
    FIRMWARE_INSTRUCTIONS_PER_TICK,
    INSTRUCTION_RATIO,
    compute_us_per_tick,
    esp32_us,
)

# Boards measured: the board kind -> (firmware role, board description builder name).
BOARDS = {
    "arm": ("arm", "arm_board_spec"),  # 12 servos, six joints
    "joint": ("arm", None),  # the arm firmware with the elbow's four servos alone
    "head": ("head", "head_board_spec"),  # 2 servos
}
TICK_FUNCTION = "aha::app::Board::tick"
# Inside the tick, not the firmware's own work on the ESP32 (inclusive costs subtracted):
# the simulated link's entry points and the host byte sink.
NOT_FIRMWARE_ENTRIES = (
    "aha::sil::SimBus::write", "aha::sil::SimBus::read", "aha::sil::SimBus::flush",
    "aha::sil::SimBus::clock_now", "HostLink::write",
)  # fmt: skip


class FirmwareCostError(RuntimeError):
    """valgrind is missing or its run failed."""


@dataclass(frozen=True)
class FirmwareCost:
    board: str
    ticks: int
    tick_instructions: int  # x86-64, all of Board::tick
    excluded_instructions: int  # the simulated bus, link and host sink within it

    @property
    def firmware_instructions_per_tick(self) -> float:
        return (self.tick_instructions - self.excluded_instructions) / self.ticks

    @property
    def esp32_us_per_tick(self) -> float:
        """The estimate: firmware instructions x ratio x CPI at 240 MHz."""
        return esp32_us(self.firmware_instructions_per_tick)


def _child(board: str, ticks: int) -> None:
    """What runs under valgrind: the sim_speed scenario for `ticks` ticks."""
    from aharobot.bench.sim_speed import TARGET_COUNTS, four_servo_board, started_board
    from aharobot.sil.control_core import RAD_PER_COUNT
    from aharobot.sil.sil_board import joint_targets
    from aharobot.sim import spec

    role, builder = BOARDS[board]
    sil, host, joints = started_board(
        getattr(spec, builder)() if builder else four_servo_board(), role
    )
    # Instrumentation only from here: the imports and numba's start under it take ages.
    subprocess.run(["callgrind_control", "--instr=on", str(os.getpid())], check=True,
                   capture_output=True)  # fmt: skip
    host.send(joint_targets([(j, TARGET_COUNTS * RAD_PER_COUNT) for j in joints], "one_shot"))
    for _ in range(ticks):
        sil.step()
        sil.read_host()


# "14,816,887 (100.0%)  path/board.cpp:aha::app::Board::tick(unsigned int) [lib.so]"
_LINE = re.compile(r"^\s*(?P<ir>[\d,]+) \([^)]*\)\s+(?:[^:\s]*:)?(?P<function>[^\[]+?)(?: \[.*)?$")


def inclusive_costs(annotated: str) -> dict[str, int]:
    """Function -> inclusive instruction count from `callgrind_annotate --inclusive=yes`.

    A function is listed once per source file its instructions come from (inlined
    headers); the largest of those lines is the whole function's inclusive cost.
    """
    costs: dict[str, int] = {}
    for line in annotated.splitlines():
        match = _LINE.match(line)
        if match and not match["function"].startswith("=>"):  # a call line of a source
            name, ir = match["function"].strip(), int(match["ir"].replace(",", ""))
            costs[name] = max(ir, costs.get(name, 0))
    return costs


def _function(name: str) -> str:
    """`aha::sil::SimBus::write` of `aha::sil::SimBus::write(unsigned char const*, ...)`:
    the name without its argument list (the parenthesis matching the last one)."""
    if not name.endswith(")"):
        return name
    depth = 0
    for i in range(len(name) - 1, -1, -1):
        depth += {")": 1, "(": -1}.get(name[i], 0)
        if depth == 0:
            return name[:i]
    return name


def cost_from(costs: dict[str, int], board: str, ticks: int) -> FirmwareCost:
    tick = max((v for name, v in costs.items() if _function(name) == TICK_FUNCTION), default=0)
    # The link's entry points (none calls another) and the host sink, each inclusive.
    excluded = sum(
        v for name, v in costs.items() if _function(name).endswith(NOT_FIRMWARE_ENTRIES)
    )
    if tick == 0:
        raise FirmwareCostError(f"no {TICK_FUNCTION} in the callgrind profile")
    return FirmwareCost(board, ticks, tick, excluded)


def measure(board: str = "arm", ticks: int = 300, keep: Path | None = None) -> FirmwareCost:
    """The estimate from one valgrind run; `keep`: write callgrind_annotate's output there."""
    for tool in ("valgrind", "callgrind_annotate", "callgrind_control"):
        if shutil.which(tool) is None:
            raise FirmwareCostError(f"{tool} is not installed (Debian: apt-get install valgrind)")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        run = subprocess.run(
            ["valgrind", "--tool=callgrind", "--instr-atstart=no",
             f"--toggle-collect={TICK_FUNCTION}*",
             f"--callgrind-out-file={out}", sys.executable, "-m", __spec__.name,
             "--child", "--board", board, "--ticks", str(ticks)],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        if run.returncode != 0 or not out.exists():
            raise FirmwareCostError(f"valgrind failed:\n{run.stderr[-2000:]}")
        annotated = subprocess.run(
            ["callgrind_annotate", "--inclusive=yes", "--threshold=100", "--auto=no", str(out)],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
    if keep is not None:
        keep.write_text(annotated)
    return cost_from(inclusive_costs(annotated), board, ticks)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--board", choices=tuple(BOARDS), default="arm")
    parser.add_argument("--ticks", type=int, default=300, help="ticks under valgrind")
    parser.add_argument("--annotated", type=Path, help="keep callgrind_annotate's output here")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.board, args.ticks)
        return 0
    try:
        cost = measure(args.board, args.ticks, args.annotated)
    except FirmwareCostError as exc:
        print(f"firmware_cost: {exc}", file=sys.stderr)
        return 2
    print(
        f"{cost.board} board, {cost.ticks} ticks under callgrind: firmware "
        f"{cost.firmware_instructions_per_tick:,.0f} x86-64 instructions per tick "
        f"(of {cost.tick_instructions / cost.ticks:,.0f} in Board::tick; the simulated bus, "
        f"link and host sink excluded)"
    )
    print(
        f"ESTIMATE on a {ESP32_MHZ:.0f} MHz Xtensa LX6, assuming {INSTRUCTION_RATIO} Xtensa "
        f"instructions per x86-64 instruction and CPI {CPI}: "
        f"{cost.esp32_us_per_tick:.0f} us of compute per tick"
    )
    role = BOARDS[cost.board][0]
    charged = FIRMWARE_INSTRUCTIONS_PER_TICK.get(role)
    if cost.board == role:
        print(
            f"The SIL charges a {role} board {compute_us_per_tick(role)} us per tick, from "
            f"{charged:,} instructions (aharobot.sil.compute_estimate)"
            if charged else f"The SIL charges a {role} board no compute time (not measured)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
