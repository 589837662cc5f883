"""Inverse kinematics time per pose: the closed form one pose per call and batched.

Poses: the tool poses (default tool point) of `--poses` joint states drawn uniformly from
the joint limits of the right arm (seed `--seed`), so every one is reachable; each is
solved from the zero pose as the current state. Timed per run:
- single: `ArmSolver.solve` called once per pose (what a teleoperation loop does);
- batched: one `ArmSolver.solve_many` call over all the poses;
- FK, for scale: `Chain.fk` once per pose.
Reported: runs, the median time per pose and its spread (lowest and highest run), as
wall time and as this process' CPU time (on a machine shared with other work the wall
time also counts the waits for a core), and the largest FK(IK(x)) - x error over all
poses (position and angle) as the check that what was timed solved the poses.

Run: python -m aharobot.bench.ik_speed [--poses 2000] [--runs 7] [--seed 1]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from aharobot.kinematics import arm_kinematics
from aharobot.kinematics.transforms import rotation_angle


@dataclass(frozen=True)
class Spread:
    median_us: float  # per pose
    min_us: float
    max_us: float

    @classmethod
    def of(cls, values: Sequence[float]) -> Spread:
        return cls(statistics.median(values), min(values), max(values))

    def text(self) -> str:
        return f"{self.median_us:8.2f} us ({self.min_us:.2f}-{self.max_us:.2f})"


@dataclass(frozen=True)
class Timing:
    name: str
    runs: int
    wall: Spread
    cpu: Spread


def sample_poses(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint states uniform in the limits and their tool poses (count, 4, 4)."""
    arm = arm_kinematics("right")
    rng = np.random.default_rng(seed)
    states = rng.uniform(arm.chain.lower, arm.chain.upper, (count, len(arm.names)))
    return states, np.stack([arm.fk(q) for q in states])


def time_per_pose(work: Callable[[], object], count: int, runs: int) -> tuple[Spread, Spread]:
    """Wall and CPU time per pose (us) of `runs` calls of `work`."""
    wall, cpu = [], []
    for _ in range(runs):
        start, start_cpu = time.perf_counter(), time.process_time()
        work()
        cpu.append((time.process_time() - start_cpu) / count * 1e6)
        wall.append((time.perf_counter() - start) / count * 1e6)
    return Spread.of(wall), Spread.of(cpu)


def run(count: int, runs: int, seed: int) -> tuple[list[Timing], float, float]:
    arm = arm_kinematics("right")
    _, poses = sample_poses(count, seed)
    solver = arm.solver
    solver.solve_many(poses[:10])  # warm up numpy's paths before timing
    cases = {
        "closed form, single": lambda: [solver.solve(p) for p in poses],
        f"closed form, batched ({count})": lambda: solver.solve_many(poses),
        "FK, single (for scale)": lambda: [arm.fk(q) for q in np.zeros((count, 6))],
    }
    timings = []
    for name, work in cases.items():
        timings.append(Timing(name, runs, *time_per_pose(work, count, runs)))
    solved = solver.solve_many(poses)
    if not solved.ok.all():
        raise RuntimeError(f"{int((~solved.ok).sum())} reachable poses did not solve")
    reached = np.stack([arm.fk(q) for q in solved.q])
    position_error = float(np.linalg.norm(reached[:, :3, 3] - poses[:, :3, 3], axis=1).max())
    angle_error = float(
        rotation_angle(reached[:, :3, :3] @ np.swapaxes(poses[:, :3, :3], 1, 2)).max()
    )
    return timings, position_error, angle_error


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=2000, help="poses per run")
    parser.add_argument("--runs", type=int, default=7, help="runs per case")
    parser.add_argument("--seed", type=int, default=1, help="seed of the joint states")
    args = parser.parse_args(argv)
    if args.poses < 1 or args.runs < 1:
        parser.error("--poses and --runs must be at least 1")
    timings, position_error, angle_error = run(args.poses, args.runs, args.seed)
    print(
        f"right arm, {args.poses} reachable poses (seed {args.seed}), {args.runs} runs; "
        "time per pose: median (lowest-highest run)"
    )
    for t in timings:
        print(f"{t.name:>30}: wall {t.wall.text()}  CPU {t.cpu.text()}")
    print(
        f"largest FK(IK(x)) - x: {position_error * 1e3:.2e} mm, {np.degrees(angle_error):.2e} deg"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
