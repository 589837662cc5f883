"""Render time of the simulated cameras (`aharobot.cameras.SimulatedCamera`): ms per frame
of each camera (head, left wrist, right wrist) at one resolution, the robot at the
teleoperation working pose with the head tilted down onto the table. Each run renders
`--frames` frames per camera (interleaved: the machine's load changes all cameras alike);
reported per camera: the median of the runs' ms per frame with the lowest and highest run,
in wall time and in this process' CPU time (a shared machine's wall time also counts the
waits for a core), and what three cameras at 30 frames/s cost of one core.

Run: python -m aharobot.bench.camera_render [--width 320] [--height 240] [--frames 100]
     [--runs 7]
"""

from __future__ import annotations

import argparse
import time

from aharobot.bench.timing import Runs, interleaved
from aharobot.cameras import CAMERA_NAMES, SimulatedCamera
from aharobot.kinematics import load
from aharobot.teleop.standin import KinematicRobot

HEAD_TILT_RAD = 0.95  # looking down onto the table
FRAME_RATE_HZ = 30.0


def working_joints() -> dict[str, float]:
    robot = KinematicRobot()
    joints = {f"{side}.{name}": float(v) for side, arm in robot.arms.items()
              for name, v in zip(arm.names, robot.q[side], strict=True)}  # fmt: skip
    return joints | {"head.tilt": HEAD_TILT_RAD}


def measure(width: int, height: int, frames: int, runs: int) -> dict[str, tuple[Runs, Runs]]:
    joints = working_joints()
    description = load()
    cameras = {n: SimulatedCamera(n, lambda: joints, description, width, height)
               for n in CAMERA_NAMES}  # fmt: skip
    for camera in cameras.values():
        camera.read()  # first frame: imports, caches
    cpu: dict[str, list[float]] = {n: [] for n in cameras}

    def case(name: str):
        def run() -> float:
            wall, process = time.perf_counter(), time.process_time()
            for _ in range(frames):
                cameras[name].read()
            cpu[name].append(1000.0 * (time.process_time() - process) / frames)
            return 1000.0 * (time.perf_counter() - wall) / frames

        return run

    wall = interleaved({n: case(n) for n in cameras}, runs)
    return {n: (wall[n], Runs.of(cpu[n])) for n in cameras}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--frames", type=int, default=100, help="frames per camera and run")
    parser.add_argument("--runs", type=int, default=7)
    a = parser.parse_args(argv)
    results = measure(a.width, a.height, a.frames, a.runs)
    print(f"simulated cameras at {a.width}x{a.height}, {a.frames} frames per camera and run")
    for name, (wall, cpu) in results.items():
        print(f"  {name:<12} wall {wall.text('.2f', ' ms')}")
        print(f"  {'':<12} CPU  {cpu.text('.2f', ' ms')}")
    load_share = sum(cpu.median for _, cpu in results.values()) * FRAME_RATE_HZ / 10.0
    print(f"three cameras at {FRAME_RATE_HZ:g} frames/s: {load_share:.0f} % of one core "
          "(CPU-time medians)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
