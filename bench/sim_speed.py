"""Real-time factor of the software-in-the-loop board: simulated seconds per wall second.

What is timed is what `aha bench report` runs: the firmware's board application compiled
for the host (`aharobot.sil.sil_board.SilBoard`) ticking every 15 ms against the
simulated servos (virtual bus and plant), with telemetry every tick. Every joint that
found its servos is enabled and gets a one-shot target of +-300 counts every 2 s; the
host side does no work per tick (the telemetry bytes are dropped, not decoded).

Boards:
- 12-servo arm board: the arm firmware on the simulated left arm (6 joints);
- one 4-servo joint: the arm firmware with only the elbow's four servos on the bus. The
  other joints find no servo at start-up and stay off; the firmware reads and drives only
  the servos it found.

Each run is `--seconds` of simulated time on a fresh board. Reported per board: the runs,
the median real-time factor and its spread (lowest and highest) over those same runs,
the median wall time of one tick over all their ticks, and the real-time factor on this
process's CPU time (simulated s / CPU s, median over the runs): the last two are the
figures least disturbed when other processes share the cores and pre-empt this one.

With `--esp32`, each board's line also gives an ESTIMATE of the firmware's compute per
tick on the ESP32 (`bench.firmware_cost`: callgrind instruction counts scaled to a
240 MHz LX6; needs valgrind, a few minutes), beside the bus time it adds to.

Run: python -m aharobot.bench.sim_speed [--seconds 20] [--runs 7] [--esp32]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

from aharobot.protocol import messages as m
from aharobot.sil.control_core import RAD_PER_COUNT
from aharobot.sil.sil_board import TICK_PERIOD_US, HostEnd, SilBoard, joint_targets
from aharobot.sim.board import SimulatedBoard
from aharobot.sim.spec import BoardSpec, arm_board_spec, counter_driven_joint

TARGET_COUNTS = 300
TARGET_EVERY_S = 2.0


def four_servo_board() -> BoardSpec:
    """The arm board's elbow alone: servos 8-11 counter-driven on one shaft."""
    return BoardSpec("one_joint", (counter_driven_joint("elbow", (8, 9, 10, 11), 0.035),))


@dataclass(frozen=True)
class Run:
    """One timed run: simulated and wall seconds, wall time of each tick, bus time."""

    simulated_s: float
    wall_s: float
    cpu_s: float
    tick_wall_s: list[float]
    bus_us_per_tick: float

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / self.wall_s


@dataclass(frozen=True)
class SpeedResult:
    name: str
    n_servos: int
    runs: int
    median_rtf: float
    min_rtf: float
    max_rtf: float
    median_tick_us: float
    median_cpu_rtf: float
    bus_us_per_tick: float  # simulated bus traffic per tick


def started_board(spec: BoardSpec, role: str = "arm") -> tuple[SilBoard, HostEnd, list[int]]:
    """The firmware of `role` on a fresh simulated board, telemetry every tick, every joint
    with all its servos enabled; returns the board, its host end and the enabled joints."""
    sil = SilBoard(SimulatedBoard(spec), role=role, name="sim_speed", telemetry_divider=1)
    sil.step(2)
    joints = [j for j in range(sil.joint_count) if sil.joint_fault(j) == 0]
    host = HostEnd(sil)
    host.request(m.SetTorque(joint_mask=sum(1 << j for j in joints), enable=True))
    sil.step(2)
    if not all(sil.joint_torque(j) for j in joints):
        raise RuntimeError(f"{spec.name}: the firmware did not enable joints {joints}")
    return sil, host, joints


def measure(spec: BoardSpec, seconds: float) -> Run:
    """One run of `seconds` simulated time (the board is made and started untimed)."""
    sil, host, joints = started_board(spec)
    ticks = round(seconds * 1e6 / sil.tick_period_us)
    every = round(TARGET_EVERY_S * 1e6 / sil.tick_period_us)
    targets = [
        joint_targets([(j, sign * TARGET_COUNTS * RAD_PER_COUNT) for j in joints], "one_shot")
        for sign in (1, -1)
    ]
    bus = sil.sim.bus
    bus_before = bus.bus_time_us
    tick_wall: list[float] = []
    start, cpu_start = time.perf_counter(), time.process_time()
    for k in range(ticks):
        t0 = time.perf_counter()
        if k % every == 0:
            host.send(targets[(k // every) % 2])
        sil.step()
        sil.read_host()  # telemetry: the host's decoding is not the simulator's cost
        tick_wall.append(time.perf_counter() - t0)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    bus_us = (bus.bus_time_us - bus_before) / ticks
    sil.close()
    return Run(ticks * sil.tick_period_us * 1e-6, wall, cpu, tick_wall, bus_us)


def summarise(name: str, spec: BoardSpec, runs: Sequence[Run]) -> SpeedResult:
    factors = [r.real_time_factor for r in runs]
    return SpeedResult(
        name,
        len(spec.servo_ids),
        len(runs),
        statistics.median(factors),
        min(factors),
        max(factors),
        statistics.median(t for r in runs for t in r.tick_wall_s) * 1e6,
        statistics.median(r.simulated_s / r.cpu_s for r in runs),
        statistics.median(r.bus_us_per_tick for r in runs),
    )


def run(boards: Sequence[tuple[str, BoardSpec]], seconds: float, runs: int) -> list[SpeedResult]:
    measure(boards[0][1], 0.3)  # load the library and the compiled kernels before timing
    return [
        summarise(name, spec, [measure(spec, seconds) for _ in range(runs)])
        for name, spec in boards
    ]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    parser.add_argument("--runs", type=int, default=7, help="runs per board")
    parser.add_argument(
        "--esp32", action="store_true", help="also estimate the ESP32 compute per tick (valgrind)"
    )
    args = parser.parse_args(argv)
    boards = [("12-servo arm board", arm_board_spec()), ("one 4-servo joint", four_servo_board())]
    compute = {name: "" for name, _ in boards}
    if args.esp32:
        from aharobot.bench import firmware_cost

        try:
            for (name, _), kind in zip(boards, ("arm", "joint"), strict=True):
                cost = firmware_cost.measure(kind)
                compute[name] = f"  ESP32 compute ESTIMATE {cost.esp32_us_per_tick:4.0f} us/tick"
        except firmware_cost.FirmwareCostError as exc:
            print(f"sim_speed: {exc}", file=sys.stderr)
            return 2
    print("SIL board: the firmware compiled for the host driving the simulated servos, "
          "15 ms ticks, telemetry every tick.")
    print(f"{args.runs} runs of {args.seconds:g} simulated s per board; real-time factor = "
          "simulated s / wall s.")
    for r in run(boards, args.seconds, args.runs):
        print(
            f"{r.name:>20} ({r.n_servos:2d} servos): median {r.median_rtf:5.0f}x "
            f"(runs {r.min_rtf:.0f}x-{r.max_rtf:.0f}x)  median tick {r.median_tick_us:6.1f} us "
            f"(= {TICK_PERIOD_US / r.median_tick_us:4.0f}x)  on CPU time {r.median_cpu_rtf:5.0f}x  "
            f"bus traffic {r.bus_us_per_tick:5.0f} us/tick{compute[r.name]}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
