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

With `--plants N` the end error is measured over a plant family instead (sim/family.py:
the default plant and N drawn ones, seed `--family-seed`, every range; `--lines` per plant,
each plant its own robot and draw seed): per plant the median and worst end error, whether
the lone wrist came to rest (the finish's stop reasons), then the median and worst over
all runs, over the plants whose wrists rest and over those whose wrists hunt.

Run: python -m aharobot.bench.reach_tracking [--lines 6] [--span 0.06] [--seed 1]
     python -m aharobot.bench.reach_tracking --plants 8 --lines 6 [--family-seed 3]
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from aharobot.errors import NotSettledError
from aharobot.kinematics import Unreachable
from aharobot.robot import REACH_TOLERANCE_M, Robot
from aharobot.sim import family

SAMPLE_S = 0.015
START_LIFT_M = 0.3
NOT_SETTLED = "not settled"  # reach raised NotSettledError
HUNTING = {"not still", NOT_SETTLED}  # the lone wrist did not come to rest


@dataclass(frozen=True)
class LineResult:
    length_m: float
    duration_s: float
    max_path_error_m: float
    rms_path_error_m: float
    final_error_m: float
    finish: str = ""  # why the lone servos' corrections ended (ReachResult.finish)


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
        duration, finish = float(result.stream.t[-1]), result.finish
    except NotSettledError:  # a wrist hunting across its gap: measured all the same
        duration, finish = math.nan, NOT_SETTLED
    finally:
        recording[0] = False
    errors = distance_to_segment(np.array(points), start[:3, 3], target[:3, 3])
    final = true_tool(robot, side)
    return LineResult(
        float(np.linalg.norm(target[:3, 3] - start[:3, 3])),
        duration,
        float(errors.max()),
        float(np.sqrt(np.mean(errors**2))),
        float(np.linalg.norm(final[:3, 3] - target[:3, 3])),
        finish,
    )


def measure(lines: int, span: float, seed: int, side: str = "left",
            params: object = None) -> list[LineResult]:  # fmt: skip
    rng = np.random.default_rng(seed)
    results = []
    with Robot.simulated(seed=seed, params=params, base=False) as robot:
        robot.enable()
        robot.move({f"{side}.lift": START_LIFT_M})
        while len(results) < lines:
            target = true_tool(robot, side).copy()
            target[:3, 3] += rng.uniform(-span, span, 3)
            try:
                results.append(run_line(robot, side, target))
            except Unreachable:
                continue  # a draw outside the workspace: draw again
        if any(r.finish in HUNTING for r in results):
            robot.estop()  # a hunting wrist does not settle: no park on the way out
    return results


def measure_family(plants: int, lines: int, span: float, family_seed: int
                   ) -> list[tuple[family.FamilyPlant, list[LineResult]]]:  # fmt: skip
    """The default plant and `plants` drawn ones, `lines` reaches each."""
    out = []
    for k, plant in enumerate([family.default_plant(), *family.draw(plants, family_seed)]):
        print(f"plant {k + 1}/{plants + 1}: {plant}", flush=True)
        out.append((plant, measure(lines, span, plant.seed % 1000 + k, params=plant.params())))
    return out


def _summary(label: str, values_m: Sequence[float]) -> str:
    if not values_m:
        return f"{label}: none"
    values = [v * 1000 for v in values_m]
    within = sum(v < REACH_TOLERANCE_M * 1000 for v in values)
    return (f"{label}: median {statistics.median(values):.2f} mm, worst {max(values):.2f} mm, "
            f"{within}/{len(values)} within {REACH_TOLERANCE_M * 1000:.0f} mm")


def report_family(runs: Sequence[tuple[family.FamilyPlant, list[LineResult]]],
                  lines: int, span: float) -> None:  # fmt: skip
    print(f"simulated left arm, end error of reach at the plant's true joints over "
          f"{len(runs)} plants x {lines} lines (+-{span * 100:.0f} cm draws)")
    print(" plant   gap   friction noise  median   worst   finish")
    resting: list[float] = []
    hunting: list[float] = []
    for plant, results in runs:
        finals = [r.final_error_m for r in results]
        hunts = any(r.finish in HUNTING for r in results)
        (hunting if hunts else resting).extend(finals)
        stops = ", ".join(sorted({r.finish for r in results}))
        print(f" {plant.name:<7} {plant.backlash_deg:4.2f}  x{plant.friction_scale:4.2f}  "
              f"{plant.noise_counts:4.2f}  {statistics.median(finals) * 1000:5.2f} mm "
              f"{max(finals) * 1000:5.2f} mm  {stops}")
    print(_summary("all runs", resting + hunting))
    print(_summary("wrist at rest", resting))
    print(_summary("wrist hunting", hunting))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lines", type=int, default=6)
    parser.add_argument("--span", type=float, default=0.06, help="m, half the cube's side")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--plants", type=int, default=0,
                        help="end error over the default plant and this many drawn ones")
    parser.add_argument("--family-seed", type=int, default=3)
    args = parser.parse_args(argv)
    if args.plants > 0:
        report_family(measure_family(args.plants, args.lines, args.span, args.family_seed),
                      args.lines, args.span)
        return 0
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
