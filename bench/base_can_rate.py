"""CAN frames per second of the simulated base loop, and the bus load they would be.

What is timed: the host's `Base` (position mode, 10 Hz) and the simulated ODrive
(`aharobot.sim.wheeled_base`, 1 ms control loop, heartbeat 10 Hz and encoder estimates
100 Hz per axis) in lockstep on python-can's virtual bus, as fast as this machine runs
them, driving 0.2 m/s straight and turning 0.5 rad/s by turns of 2 s. Reported per run:
frames carried (both directions), wall time, frames per wall second and the real-time
factor (simulated s per wall s); then the traffic per simulated second and the load it
puts on a 250 kbit/s bus (ODrive's default), with worst-case bit stuffing.

Run: python -m aharobot.bench.base_can_rate [--seconds 20] [--runs 5]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass

from aharobot.base import Base
from aharobot.base.cansimple import DEFAULT_BITRATE
from aharobot.base.odrive_can import open_bus
from aharobot.sim.wheeled_base import SimWheeledBase

SEGMENT_S = 2.0
_channels = itertools.count()


def frame_bits(data_bytes: int) -> int:
    """Bits of a standard-id data frame on the wire with worst-case stuffing: 47 framing
    bits + the data, one stuff bit per 4 of the 34 + 8n stuffed bits."""
    return 47 + 8 * data_bytes + (34 + 8 * data_bytes - 1) // 4


@dataclass(frozen=True)
class Run:
    frames: int
    wall_s: float
    simulated_s: float

    @property
    def frames_per_wall_s(self) -> float:
        return self.frames / self.wall_s

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / self.wall_s


def one_run(seconds: float) -> Run:
    channel = f"bench-base-{next(_channels)}"
    sim = SimWheeledBase.on_virtual_bus(channel)
    base = Base(open_bus("virtual", channel), clock=sim.clock, sleep=sim.advance)
    try:
        base.enable()
        start_frames = sim.odrive.frames_in + sim.odrive.frames_out
        start_sim, start_wall = sim.clock(), time.perf_counter()
        segments = max(1, round(seconds / SEGMENT_S))
        for k in range(segments):
            base.drive(*((0.2, 0.0) if k % 2 == 0 else (0.0, 0.5)))
            base.run_for(SEGMENT_S)
        wall = time.perf_counter() - start_wall
        frames = sim.odrive.frames_in + sim.odrive.frames_out - start_frames
        return Run(frames, wall, sim.clock() - start_sim)
    finally:
        base.close()
        sim.close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated s per run")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)
    runs = [one_run(args.seconds) for _ in range(args.runs)]
    rates = [r.frames_per_wall_s for r in runs]
    factors = [r.real_time_factor for r in runs]
    per_sim_s = runs[0].frames / runs[0].simulated_s
    load = per_sim_s * frame_bits(8) / DEFAULT_BITRATE
    print(f"simulated base loop, lockstep on the virtual bus ({args.runs} runs of "
          f"{args.seconds:g} s simulated)")
    print(f"frames per wall second: median {statistics.median(rates):,.0f} "
          f"(lowest {min(rates):,.0f}, highest {max(rates):,.0f})")
    print(f"real-time factor: median {statistics.median(factors):.1f} "
          f"(lowest {min(factors):.1f}, highest {max(factors):.1f})")
    print(f"traffic: {per_sim_s:.0f} frames per simulated second; on a "
          f"{DEFAULT_BITRATE // 1000} kbit/s bus {100 * load:.1f} % load "
          f"({frame_bits(8)} bits per 8-byte frame, worst-case stuffing)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
