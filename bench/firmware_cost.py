"""ESTIMATE of the firmware's compute time per tick on the ESP32, from instruction counts.

In the SIL the firmware's computation takes no simulated time: the board clock advances
by bus time only. This counts the instructions the host build (x86-64) executes inside
`aha::app::Board::tick` with valgrind's callgrind, on the scenario of `bench.sim_speed`
(every joint enabled and moving, telemetry every tick), less what on the ESP32 is not
the firmware's own work: the simulated bus and link (`aha::sil::SimBus`, with the Python
it calls) and the host byte sink (a Python callback here, the serial driver there).
Those instructions are scaled to a 240 MHz Xtensa LX6 with two stated assumptions:

- INSTRUCTION_RATIO Xtensa instructions per x86-64 instruction (a RISC core without
  x86's memory operands and complex addressing: more, simpler instructions);
- CPI cycles per Xtensa instruction (in-order core, loads from flash through its cache,
  single-precision FPU).

It is an estimate, not a measurement: the board reports its real tick time
(`BoardStats.last_tick_us`) when run on the ESP32. Needs valgrind (Debian: valgrind);
a run takes a few minutes (Python and numba start under valgrind).

Run: python -m aharobot.bench.firmware_cost [--board arm|joint] [--ticks 300]
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

ESP32_MHZ = 240.0
INSTRUCTION_RATIO = 1.3  # assumption: Xtensa LX6 instructions per x86-64 instruction
CPI = 1.5  # assumption: cycles per instruction on the LX6
TICK_FUNCTION = "aha::app::Board::tick"
# Inside the tick, not the firmware's own work on the ESP32 (inclusive costs subtracted).
NOT_FIRMWARE = ("aha::sil::SimBus::", "HostLink::write")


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
        return self.firmware_instructions_per_tick * INSTRUCTION_RATIO * CPI / ESP32_MHZ


def _child(board: str, ticks: int) -> None:
    """What runs under valgrind: the sim_speed scenario for `ticks` ticks."""
    from aharobot.bench.sim_speed import TARGET_COUNTS, four_servo_board, started_board
    from aharobot.sil.control_core import RAD_PER_COUNT
    from aharobot.sil.sil_board import joint_targets
    from aharobot.sim.spec import arm_board_spec

    sil, host, joints = started_board(arm_board_spec() if board == "arm" else four_servo_board())
    host.send(joint_targets([(j, TARGET_COUNTS * RAD_PER_COUNT) for j in joints], "one_shot"))
    for _ in range(ticks):
        sil.step()
        sil.read_host()
    print(sil.stats().ticks)


_LINE = re.compile(r"^\s*([\d,]+)\s+\([^)]*\)\s+(?:\*\s+)?(\S.*)$")


def inclusive_costs(annotated: str) -> dict[str, int]:
    """Function -> inclusive instruction count from `callgrind_annotate --inclusive=yes`."""
    costs: dict[str, int] = {}
    for line in annotated.splitlines():
        match = _LINE.match(line)
        if match:
            name = match[2].split(":", 1)[1] if ":" in match[2].split(" ")[0] else match[2]
            costs[name.split(" [")[0].strip()] = int(match[1].replace(",", ""))
    return costs


def cost_from(costs: dict[str, int], board: str, ticks: int) -> FirmwareCost:
    tick = sum(v for name, v in costs.items() if name.startswith(TICK_FUNCTION + "("))
    # Outermost only: a SimBus function called from another one is inside its cost.
    excluded = sum(
        v for name, v in costs.items()
        if any(part in name for part in NOT_FIRMWARE)
        and name.split("(")[0].endswith(("SimBus::write", "SimBus::read", "SimBus::flush",
                                         "SimBus::clock_now", "HostLink::write"))
    )  # fmt: skip
    if tick == 0:
        raise FirmwareCostError(f"no {TICK_FUNCTION} in the callgrind profile")
    return FirmwareCost(board, ticks, tick, excluded)


def measure(board: str = "arm", ticks: int = 300) -> FirmwareCost:
    for tool in ("valgrind", "callgrind_annotate"):
        if shutil.which(tool) is None:
            raise FirmwareCostError(f"{tool} is not installed (Debian: apt-get install valgrind)")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        run = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--toggle-collect={TICK_FUNCTION}*",
             f"--callgrind-out-file={out}", sys.executable, "-m", __spec__.name,
             "--child", "--board", board, "--ticks", str(ticks)],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        if run.returncode != 0 or not out.exists():
            raise FirmwareCostError(f"valgrind failed:\n{run.stderr[-2000:]}")
        counted = int(run.stdout.split()[-1])  # the board's own tick count
        annotated = subprocess.run(
            ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
    return cost_from(inclusive_costs(annotated), board, counted)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--board", choices=("arm", "joint"), default="arm")
    parser.add_argument("--ticks", type=int, default=300, help="ticks under valgrind")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.board, args.ticks)
        return 0
    try:
        cost = measure(args.board, args.ticks)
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
