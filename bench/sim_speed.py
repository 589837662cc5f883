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

Each run is `--seconds` of simulated time on a fresh board. Reported per board, each
figure from the same runs as its median with the lowest and highest run and the spread:
the real-time factor on wall-clock time (simulated s / wall s), the same on this
process's CPU time (simulated s / CPU s), and the median wall time of one tick in each
run. The CPU-time factor and the median tick are the figures least disturbed when other
processes share the cores and pre-empt this one; the wall-clock factor is what a user
waits for.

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

from aharobot.bench.timing import Runs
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
    compute_us_per_tick: int

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / self.wall_s


@dataclass(frozen=True)
class SpeedResult:
    name: str
    n_servos: int
    wall_rtf: Runs  # simulated s / wall s, per run
    cpu_rtf: Runs  # simulated s / CPU s of this process, per run
    tick_us: Runs  # median wall time of one tick, per run
    bus_us_per_tick: float  # simulated bus traffic per tick (the same in every run)
    compute_us_per_tick: int  # the SIL's ESTIMATE of the ESP32's compute, charged per tick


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
    simulated_s = ticks * sil.tick_period_us * 1e-6
    sil.close()
    return Run(simulated_s, wall, cpu, tick_wall, bus_us, sil.compute_us_per_tick)


def summarise(name: str, spec: BoardSpec, runs: Sequence[Run]) -> SpeedResult:
    return SpeedResult(
        name,
        len(spec.servo_ids),
        Runs.of([r.real_time_factor for r in runs]),
        Runs.of([r.simulated_s / r.cpu_s for r in runs]),
        Runs.of([statistics.median(r.tick_wall_s) * 1e6 for r in runs]),
        statistics.median(r.bus_us_per_tick for r in runs),
        runs[0].compute_us_per_tick,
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
                compute[name] = f" (measured now: {cost.esp32_us_per_tick:.0f} us/tick)"
        except firmware_cost.FirmwareCostError as exc:
            print(f"sim_speed: {exc}", file=sys.stderr)
            return 2
    print("SIL board: the firmware compiled for the host driving the simulated servos, "
          "15 ms ticks, telemetry every tick.")
    print(f"{args.runs} runs of {args.seconds:g} simulated s per board; real-time factor = "
          "simulated s / wall s (wall clock) or / CPU s (this process).")
    for r in run(boards, args.seconds, args.runs):
        print(f"{r.name} ({r.n_servos} servos): bus traffic {r.bus_us_per_tick:.0f} us/tick, "
              f"compute ESTIMATE charged {r.compute_us_per_tick} us/tick{compute[r.name]}")
        print(f"  real-time factor, wall clock: {r.wall_rtf.text('.0f', 'x')}")
        print(f"  real-time factor, CPU time:   {r.cpu_rtf.text('.0f', 'x')}")
        print(f"  median tick (wall):           {r.tick_us.text('.1f', ' us')} = "
              f"{TICK_PERIOD_US / r.tick_us.median:.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
