"""ESTIMATE of the firmware's compute time per tick on the ESP32, charged to the SIL clock.

The SIL board's clock advances by the bus time its virtual bus charges; the firmware's
own computation runs on this machine in no simulated time. So that tick time, overruns
and the tick budget also count it, each SIL tick is charged the compute time estimated
here, once, as if it ran before the tick's first bus request (`SimBus::begin_tick`).

The estimate is `bench/firmware_cost.py`'s: the x86-64 instructions the host build
executes inside `aha::app::Board::tick` (callgrind; the simulated bus, link and host sink
left out), on the scenario of `bench/sim_speed.py` (every joint enabled and moving,
telemetry every tick), scaled to a 240 MHz Xtensa LX6 with two assumptions below. It is
not a measurement: on an ESP32 the board's clock measures the real figure.
"""

from __future__ import annotations

ESP32_MHZ = 240.0
INSTRUCTION_RATIO = 1.3  # assumption: Xtensa LX6 instructions per x86-64 instruction
CPI = 1.5  # assumption: cycles per instruction on the LX6

# x86-64 instructions per tick of the firmware's own work, measured by
# `python -m aharobot.bench.firmware_cost --board ROLE` (200-300 ticks under callgrind).
# The lift board's step generation was not measured: it is charged nothing.
FIRMWARE_INSTRUCTIONS_PER_TICK: dict[str, int] = {"arm": 41_900, "head": 12_500}


def esp32_us(x86_instructions: float) -> float:
    """Compute time on the ESP32 of `x86_instructions` of the host build."""
    return x86_instructions * INSTRUCTION_RATIO * CPI / ESP32_MHZ


def compute_us_per_tick(role: str) -> int:
    """The whole microseconds charged to each tick of a SIL board of `role` (0 unmeasured)."""
    instructions = FIRMWARE_INSTRUCTIONS_PER_TICK.get(role)
    return 0 if instructions is None else round(esp32_us(instructions))
