"""Tick budget of the arm board: the firmware's own tick and bus time, from the SIL.

The compiled board application (firmware/lib/app) runs on the simulated arm board (12
servos: two 4-servo joints, four single-servo joints) at 66.7 Hz (15 ms ticks) while a
host streams targets to every joint each tick, telemetry goes out every tick and servo
health is read one servo per tick. The figures are the firmware's own (`BoardStats`):
its clock in the SIL advances by the bus time the virtual bus charges (request and
reply bytes at 1 Mbps, each reply's latency, waited-out timeouts), so

- bus time per tick is what the 1 Mbps line needs for SYNC_READ + SYNC_WRITE (+ the
  health read);
- tick time is bus time plus the firmware's compute time per tick, which the SIL charges
  as an ESTIMATE for the ESP32 (`aharobot.sil.compute_estimate`, from
  `bench.firmware_cost`); on an ESP32 the board measures the real figure and reports it.

The highest rate is 1 / (largest tick time); it is then checked by running the SIL at
that period (no overrun expected) and 5 % below it (the longest ticks, those with the
health read, overrun). The rate the bus alone would allow is printed beside it. Also
reported, from the same runs: the SIL real-time factor (simulated seconds per wall
second) and the wall time per tick on this machine, each as the median with the lowest
and highest run and the spread; the simulated figures are those of the first run, and
whether every run gave the same.

Run: python -m aharobot.bench.tick_budget [--seconds 10] [--runs 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from aharobot.bench.timing import Runs
from aharobot.protocol import messages as m
from aharobot.sil.sil_board import HostEnd, SilBoard, joint_targets

TICK_US = 15_000
HEALTH_PERIOD_MS = 1000


@dataclass
class Budget:
    tick_period_us: int
    ticks: int
    mean_tick_us: float
    max_tick_us: int
    mean_bus_us: float
    max_bus_us: int
    wire_us_per_tick: int
    overruns: int
    bus_share_percent: float
    compute_us_per_tick: int  # the SIL's ESTIMATE of the ESP32's compute, charged per tick
    max_rate_hz: float  # from the largest tick time (bus + compute)
    max_bus_rate_hz: float  # from the largest bus time alone
    min_period_us: int
    overruns_at_min_period: int
    ticks_at_min_period: int
    overruns_below_min_period: int
    ticks_below_min_period: int
    simulated_same_in_every_run: bool  # the SIL's figures are deterministic
    rtf_median: float
    rtf_runs: list[float]
    wall_us_per_tick_median: float
    wall_us_per_tick_runs: list[float]


def _drive(board: SilBoard, seconds: float) -> float:
    """Enable every joint, stream a slow sine to each joint every tick; wall seconds."""
    host = HostEnd(board)
    host.send(
        m.SetTelemetry(divider=1, health_period_ms=HEALTH_PERIOD_MS),
        m.SetTorque(joint_mask=0xFF, enable=True),
    )
    board.step(2)
    board.read_host()
    n = board.joint_count
    ticks = round(seconds * 1e6 / board.tick_period_us)
    dt = board.tick_period_us * 1e-6
    start = time.perf_counter()
    for k in range(ticks):
        q = 0.3 * math.sin(2 * math.pi * 0.5 * k * dt)
        host.send(joint_targets([q] * n))
        board.step()
        if k % 64 == 0:
            board.read_host()  # the host reads its link; frames are not decoded here
    return time.perf_counter() - start


def measure(seconds: float = 10.0, runs: int = 3) -> Budget:
    walls, stats = [], []
    for _ in range(runs):
        with SilBoard.arm() as board:
            walls.append(_drive(board, seconds))
            stats.append(board.stats())
            compute_us = board.compute_us_per_tick
    s = stats[0]
    ticks = s.ticks
    rtf = Runs.of([seconds / wall for wall in walls])
    wall_per_tick = Runs.of([wall / st.ticks * 1e6 for wall, st in zip(walls, stats, strict=True)])

    min_period = int(math.ceil(s.max_tick_us / 10.0) * 10)  # whole 10 us, the tick rounded up
    with SilBoard.arm(tick_period_us=min_period) as fast:
        _drive(fast, 2.0)
        at_min = fast.stats()
    below = max(1000, int(min_period * 0.95))
    with SilBoard.arm(tick_period_us=below) as faster:
        _drive(faster, 0.5)
        below_min = faster.stats()

    return Budget(
        tick_period_us=TICK_US,
        ticks=ticks,
        mean_tick_us=s.mean_tick_us,
        max_tick_us=s.max_tick_us,
        mean_bus_us=s.mean_bus_us,
        max_bus_us=s.max_bus_us,
        wire_us_per_tick=s.last_wire_us,
        overruns=s.overruns,
        bus_share_percent=100.0 * s.mean_bus_us / TICK_US,
        compute_us_per_tick=compute_us,
        max_rate_hz=1e6 / s.max_tick_us,
        max_bus_rate_hz=1e6 / s.max_bus_us,
        min_period_us=min_period,
        overruns_at_min_period=at_min.overruns,
        ticks_at_min_period=at_min.ticks,
        overruns_below_min_period=below_min.overruns,
        ticks_below_min_period=below_min.ticks,
        simulated_same_in_every_run=all(st == s for st in stats),
        rtf_median=rtf.median,
        rtf_runs=list(rtf.values),
        wall_us_per_tick_median=wall_per_tick.median,
        wall_us_per_tick_runs=list(wall_per_tick.values),
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated s per run")
    parser.add_argument("--runs", type=int, default=3, help="runs for the real-time factor")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    b = measure(args.seconds, max(1, args.runs))
    if args.json:
        print(json.dumps(asdict(b), indent=2))
        return 0
    print("Arm board (12 servos), firmware board application in the SIL, 1 Mbps servo bus.")
    print(
        f"At {1e6 / b.tick_period_us:.1f} Hz ({b.tick_period_us} us), {b.ticks} ticks, "
        f"targets streamed every tick, telemetry every tick, health {HEALTH_PERIOD_MS} ms:"
    )
    print(f"  bus time per tick   mean {b.mean_bus_us:7.1f} us   max {b.max_bus_us} us")
    print(f"  compute per tick    {b.compute_us_per_tick} us (ESTIMATE for the ESP32, charged)")
    print(f"  tick time per tick  mean {b.mean_tick_us:7.1f} us   max {b.max_tick_us} us")
    print(f"  wire time (bytes)   {b.wire_us_per_tick} us in the last tick")
    print(f"  bus share of tick   {b.bus_share_percent:.1f} %   overruns {b.overruns}")
    print(
        f"Highest tick rate: {b.max_rate_hz:.0f} Hz (period >= {b.max_tick_us} us, bus and "
        f"estimated compute); the bus alone would allow {b.max_bus_rate_hz:.0f} Hz."
    )
    print(
        f"  at {b.min_period_us} us: {b.overruns_at_min_period} overruns in "
        f"{b.ticks_at_min_period} ticks; 5 % shorter: {b.overruns_below_min_period} of "
        f"{b.ticks_below_min_period}"
    )
    same = "the same in every run" if b.simulated_same_in_every_run else "DIFFERED between runs"
    print(f"  (simulated figures of run 1 of {len(b.rtf_runs)}; {same})")
    rtf, wall = Runs.of(b.rtf_runs), Runs.of(b.wall_us_per_tick_runs)
    print(f"SIL real-time factor, same runs: {rtf.text('.0f', 'x')}")
    print(f"  wall time per 15 ms tick on this machine: {wall.text('.1f', ' us')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
