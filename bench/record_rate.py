"""Rate of the record loop (`aharobot.dataset`) at 30 frames/s on the simulated robot (its
four boards' firmware and the base in this process, in real time), the synthetic handle
circle mapped onto both arms, into LeRobot datasets. Simulated figures.

Configurations: no cameras; the three simulated cameras (head and wrists, 320x240, each
rendered in its own thread) with LeRobot's default path (frames stored as PNG while
recording, the videos encoded at each episode's save); the same with LeRobot's streaming
encoder (frames encoded while recording).

Measured per configuration, over `--episodes` episodes of `--seconds` s, on the simulator's
clock (the robot's time, which the loop is paced on): the frame-to-frame interval of the
loop (mean, standard deviation, largest), each frame's lateness against its slot, frames
dropped (slots skipped because the loop was a whole period late), camera images repeated
(the camera thread had no new frame), the same intervals for the frames recorded while an
episode was being saved (its videos encoded) and the others; and the boards' side: the
largest gap between two host writes to the right arm board (the target stream) and the
boards' command watchdog trips.

Run: python -m aharobot.bench.record_rate [--episodes 2] [--seconds 10] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FPS = 30
COMMAND = "python -m aharobot.bench.record_rate"


@dataclass(frozen=True)
class Config:
    name: str
    cameras: bool
    streaming: bool = False


CONFIGS = (
    Config("no cameras", cameras=False),
    Config("3 cameras, PNG then video at save", cameras=True),
    Config("3 cameras, streaming encoding", cameras=True, streaming=True),
)


def interval_stats(starts: np.ndarray, keep: np.ndarray) -> dict[str, float]:
    """Frame intervals (ms) whose later frame is in `keep`."""
    d = np.diff(starts)[keep[1:]] * 1000.0
    if d.size == 0:
        return {"count": 0, "mean": float("nan"), "std": float("nan"), "max": float("nan")}
    return {"count": int(d.size), "mean": float(d.mean()), "std": float(d.std()),
            "max": float(d.max())}  # fmt: skip


def watchdog_trips(robot) -> int:
    return sum(int(board.link_stats().watchdog_trips) for board in robot.boards.values())


def run_config(robot, config: Config, episodes: int, seconds: float, root: Path) -> dict:
    from aharobot.dataset import DatasetOptions, RecordSettings, record
    from aharobot.teleop.trajectory import synthetic

    transport = robot.sim.transports["right_arm"]
    writes: list[float] = []
    write = transport.write

    def timed_write(data: bytes) -> int:
        writes.append(robot.timeline.clock())  # the simulator's clock, as the loop's
        return write(data)

    trips = watchdog_trips(robot)
    transport.write = timed_write  # type: ignore[method-assign]
    try:
        done = record(robot, root, RecordSettings("trace a circle", episodes, FPS, seconds),
                      synthetic(4.0, FPS), camera_size=(320, 240) if config.cameras else None,
                      options=DatasetOptions(streaming_encoding=config.streaming))  # fmt: skip
    finally:
        transport.write = write  # type: ignore[method-assign]
    timing = done.result.timing
    assert timing is not None
    starts = np.array(timing.starts)
    boundary = np.zeros(starts.size, dtype=bool)
    boundary[timing.episode_starts] = True  # no interval across the pause between episodes
    saving = np.zeros(starts.size, dtype=bool)
    for a, b in done.writer.save_windows:
        saving |= (starts >= a) & (starts <= b)
    window = (np.array(writes) >= starts[0]) & (np.array(writes) <= starts[-1] + 1.0 / FPS)
    gaps = np.diff(np.array(writes)[window]) * 1000.0
    return {
        "config": config.name,
        "loop": timing.summary(),
        "while_saving": interval_stats(starts, ~boundary & saving),
        "not_saving": interval_stats(starts, ~boundary & ~saving),
        "save_s": [round(b - a, 3) for a, b in done.writer.save_windows],
        "writer_backlog_max": done.writer.backlog_max,
        "stream_gap_ms_max": float(gaps.max()) if gaps.size else float("nan"),
        "watchdog_trips": watchdog_trips(robot) - trips,
        "episodes": len(done.writer.saved),
        "frames": done.writer.frames,
    }


def report(rows: list[dict], episodes: int, seconds: float) -> str:
    load = os.getloadavg()[1]  # over the last 5 minutes: the machine's other work
    lines = [
        f"Simulated robot, {FPS} frames/s, {episodes} episodes of {seconds:g} s each, "
        f"{os.cpu_count()} CPU cores shared with other work (load average {load:.1f} over "
        "the run's last 5 minutes), LeRobot's libsvtav1 videos.",
        "",
        "| configuration | frame interval mean +- std (max), ms | lateness p95 / max, ms "
        "| dropped | images repeated | while saving: interval mean +- std (max), ms "
        "| save per episode, s | largest gap in the stream to a board, ms | watchdog trips |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        loop, saving = r["loop"], r["while_saving"]
        images = f"{loop['repeated_images']} of {loop['images']}" if loop["images"] else "-"
        during = (f"{saving['mean']:.1f} +- {saving['std']:.1f} ({saving['max']:.1f}), "
                  f"{saving['count']} frames" if saving["count"] else "-")  # fmt: skip
        lines.append(
            f"| {r['config']} | {loop['interval_ms_mean']:.2f} +- {loop['interval_ms_std']:.2f}"
            f" ({loop['interval_ms_max']:.1f}) | {loop['lateness_ms']['p95']:.1f} / "
            f"{loop['lateness_ms']['max']:.1f} | {loop['dropped']} | {images} | {during} | "
            f"{', '.join(f'{s:.1f}' for s in r['save_s'])} | {r['stream_gap_ms_max']:.1f} | "
            f"{r['watchdog_trips']} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--out", default="bench/results/record", help="report folder")
    parser.add_argument("--only", type=int, choices=range(len(CONFIGS)), action="append",
                        help="only configuration N (0: no cameras, 1: PNG, 2: streaming)")
    a = parser.parse_args(argv)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from aharobot.robot import Robot
    from aharobot.teleop.robot_arms import working_pose

    configs = [CONFIGS[i] for i in a.only] if a.only else list(CONFIGS)
    rows = []
    scratch = Path(tempfile.mkdtemp(prefix="aha-record-bench-"))
    try:
        with Robot.simulated(speed=1.0) as robot:
            robot.enable()
            robot.move(working_pose(robot))
            for k, config in enumerate(configs):
                print(f"{config.name} ...", file=sys.stderr)
                rows.append(run_config(robot, config, a.episodes, a.seconds, scratch / str(k)))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
    text = f"# Record loop rate (simulated)\n\n`{COMMAND} --episodes {a.episodes} " \
           f"--seconds {a.seconds:g}`\n\n" + report(rows, a.episodes, a.seconds)
    (out / "report.md").write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
