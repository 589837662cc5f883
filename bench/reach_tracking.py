"""Cartesian path-tracking error of the simulated arm: `Robot.reach` on the simulated robot
(the arm and lift boards' firmware on their simulated servos and rails), its straight
lines streamed at the default rate (a sample every arm tick, 15 ms).

Lines: `--lines` straight moves of the left arm's tool, each from where the previous one
ended by an offset drawn uniformly in a +-`--span` m cube (seed `--seed`), orientation
kept; the first starts at the zero pose with the lift at 0.3 m. Measured on the plant's
true joints (shaft angles, carriage heights), every 15 ms of simulated time while each line
runs: the tool point's distance from the line segment (the path error), and at the end
its distance from the target. Reported per line and as the median and the largest over
the lines. Simulated figures.

Run: python -m aharobot.bench.reach_tracking [--lines 6] [--span 0.06] [--seed 1]
"""

from __future__ import annotations

import argparse
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from aharobot.kinematics import Unreachable
from aharobot.robot import Robot

SAMPLE_S = 0.015
START_LIFT_M = 0.3


@dataclass(frozen=True)
class LineResult:
    length_m: float
    duration_s: float
    max_path_error_m: float
    rms_path_error_m: float
    final_error_m: float


def distance_to_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Each point's distance (m) from the segment a-b."""
    direction = b - a
    length = float(np.linalg.norm(direction))
    if length == 0.0:
        return np.linalg.norm(points - a, axis=1)
    unit = direction / length
    along = np.clip((points - a) @ unit, 0.0, length)
    return np.linalg.norm(points - (a + along[:, None] * unit), axis=1)


def true_tool(robot: Robot, side: str) -> np.ndarray:
    arm = robot.arm(side)
    truth = robot.sim.true_joints()
    return arm.fk(np.array([truth[d.board][d.joint] for d in arm.drives]))


def run_line(robot: Robot, side: str, target: np.ndarray) -> LineResult:
    start = true_tool(robot, side)
    points: list[np.ndarray] = []
    recording = [True]

    def record() -> None:
        if recording[0]:
            points.append(true_tool(robot, side)[:3, 3])

    robot.sim.every(SAMPLE_S, record)
    try:
        result = robot.reach(side, target)
    finally:
        recording[0] = False
    errors = distance_to_segment(np.array(points), start[:3, 3], target[:3, 3])
    final = true_tool(robot, side)
    return LineResult(
        float(np.linalg.norm(target[:3, 3] - start[:3, 3])),
        float(result.stream.t[-1]),
        float(errors.max()),
        float(np.sqrt(np.mean(errors**2))),
        float(np.linalg.norm(final[:3, 3] - target[:3, 3])),
    )


def measure(lines: int, span: float, seed: int, side: str = "left") -> list[LineResult]:
    rng = np.random.default_rng(seed)
    results = []
    with Robot.simulated(seed=seed) as robot:
        robot.enable()
        robot.move({f"{side}.lift": START_LIFT_M})
        while len(results) < lines:
            target = true_tool(robot, side).copy()
            target[:3, 3] += rng.uniform(-span, span, 3)
            try:
                results.append(run_line(robot, side, target))
            except Unreachable:
                continue  # a draw outside the workspace: draw again
    return results


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lines", type=int, default=6)
    parser.add_argument("--span", type=float, default=0.06, help="m, half the cube's side")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    results = measure(args.lines, args.span, args.seed)
    print(f"simulated left arm, {len(results)} straight lines, stream every "
          f"{SAMPLE_S * 1000:.0f} ms (errors at the plant's true joints)")
    print(" line  length   time   path max   path rms   final")
    for k, r in enumerate(results):
        print(f" {k:4d}  {r.length_m * 1000:5.0f} mm {r.duration_s:5.2f} s "
              f"{r.max_path_error_m * 1000:7.2f} mm {r.rms_path_error_m * 1000:7.2f} mm "
              f"{r.final_error_m * 1000:6.2f} mm")
    for label, pick in (("path max", lambda r: r.max_path_error_m),
                        ("path rms", lambda r: r.rms_path_error_m),
                        ("final", lambda r: r.final_error_m)):
        values = [pick(r) * 1000 for r in results]
        print(f"{label:>9}: median {statistics.median(values):.2f} mm, "
              f"largest {max(values):.2f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
