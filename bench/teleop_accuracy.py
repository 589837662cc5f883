"""Handle tracking accuracy and rate on SIMULATED camera images (aharobot.teleop.render).

    python -m aharobot.bench.teleop_accuracy [--out DIR] [--quick]
    aha teleop bench [--out DIR] [--quick]

1. rotation: each handle turns a full circle on a plate (about the plate's vertical axis)
   in front of the camera; per frame the unfiltered pose's position and rotation error
   against the rendered truth, the 6-faced cube against the 26-faced handle.
2. resolution: the 26-faced handle (and the cube) moved in 1 mm steps at 80 cm, sideways
   and in depth, each position rendered with fresh noise: the measured steps and the
   spread of repeated measurements.
3. rate: frames/s of HandleTracker.update at 1920x1080 and 640x360 (the rotation frames).
Writes report.md (the tables), results.json, rotation.png and resolution.png.
`--readme` copies the committed report's tables into host/teleop/README.md (between its
generated markers, as bench/readme.py does for README.md).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from aharobot.bench import readme
from aharobot.teleop.camera import CameraIntrinsics
from aharobot.teleop.filter import quat_from_matrix, rotation_angle
from aharobot.teleop.geometry import HandleModel, load_handle
from aharobot.teleop.render import Scene, render_handle
from aharobot.teleop.tracker import HandleTracker

HANDLES = ("handle6", "handle26")
FULL_HD = (1920, 1080)
LOW_RES = (640, 360)
SCENE = Scene(blur_sigma_px=0.7, noise_sigma=2.0)  # a slightly soft, slightly noisy webcam
ROTATION_DISTANCE_M = 0.5  # camera to the handle's centre
ROTATION_ELEVATION_DEG = 20.0  # the camera looks down on the plate at this angle
ROTATION_TILT_DEG = 15.0  # the handle leans on the plate (a hand rarely holds it upright)
RESOLUTION_DISTANCE_M = 0.8
STEP_M = 0.001
RESULTS = readme.REPO_ROOT / "bench" / "results" / "teleop"
TELEOP_README = readme.REPO_ROOT / "host" / "teleop" / "README.md"


@dataclass
class Settings:
    rotation_frames: int = 180  # a full turn: 2 degrees a frame
    resolution_steps: int = 10  # 1 mm steps from the start: steps + 1 positions
    repeats: int = 5  # renders (fresh noise) per resolution position
    resolutions: tuple[tuple[int, int], ...] = (FULL_HD, LOW_RES)
    seed: int = 1


@dataclass
class Progress:
    quiet: bool = False
    started: float = field(default_factory=time.perf_counter)

    def say(self, text: str) -> None:
        if not self.quiet:
            sys.stderr.write(f"[{time.perf_counter() - self.started:6.1f} s] {text}\n")


def camera_at(width: int, height: int) -> CameraIntrinsics:
    """One lens (70 degrees across) at both resolutions."""
    return CameraIntrinsics.from_fov(*FULL_HD).scaled(width, height)


def _axis_rotation(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def plate_pose(yaw_rad: float, distance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Handle to camera: the handle leaning ROTATION_TILT_DEG, turned by `yaw` about the
    plate's vertical axis, seen from ROTATION_ELEVATION_DEG above the plate."""
    # World: z up (the plate's axis); camera frame: x right, y down, z forward.
    world_to_camera_level = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    look_down = _axis_rotation(0, -np.radians(ROTATION_ELEVATION_DEG))
    handle_to_world = _axis_rotation(2, yaw_rad) @ _axis_rotation(0, np.radians(ROTATION_TILT_DEG))
    rotation = look_down @ world_to_camera_level @ handle_to_world
    return rotation, np.array([0.0, 0.0, distance_m])


def pose_errors(m, rotation: np.ndarray, position: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error rad) of an unfiltered pose (a Measurement)."""
    angle = rotation_angle(quat_from_matrix(m.rotation), quat_from_matrix(rotation))
    return float(np.linalg.norm(m.position - position)), angle


def rotation_experiment(model: HandleModel, size, settings: Settings, progress: Progress) -> dict:
    camera = camera_at(*size)
    tracker = HandleTracker(model, camera)
    rng = np.random.default_rng(settings.seed)
    yaws = np.linspace(0.0, 2 * np.pi, settings.rotation_frames, endpoint=False)
    position_err, rotation_err, tags, latency, cpu = [], [], [], [], []
    for k, yaw in enumerate(yaws):
        rotation, position = plate_pose(yaw, ROTATION_DISTANCE_M)
        image = render_handle(model, camera, rotation, position, SCENE, rng)
        start, start_cpu = time.perf_counter(), time.process_time()
        pose = tracker.update(image, k / 30.0)
        latency.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        errors = pose_errors(pose.measurement, rotation, position) if pose else (np.nan, np.nan)
        position_err.append(errors[0])
        rotation_err.append(errors[1])
        tags.append(len(pose.measurement.tag_ids) if pose else 0)
    progress.say(f"rotation {model.name} {size[0]}x{size[1]}: {len(yaws)} frames")
    return {"yaw_deg": np.degrees(yaws).tolist(), "position_err_m": position_err,
            "rotation_err_rad": rotation_err, "tags": tags, "latency_s": latency,
            "cpu_s": cpu}  # fmt: skip


def summary(run: dict) -> dict:
    pos = np.array(run["position_err_m"])
    rot = np.array(run["rotation_err_rad"])
    seen = ~np.isnan(pos)
    latency = np.array(run["latency_s"])

    def stats(values: np.ndarray, scale: float) -> dict:
        v = values[seen] * scale
        if not v.size:
            return {"mean": float("nan"), "p95": float("nan"), "max": float("nan")}
        return {"mean": float(v.mean()), "p95": float(np.percentile(v, 95)), "max": float(v.max())}

    return {
        "found": float(seen.mean()),
        "position_mm": stats(pos, 1000.0),
        "rotation_deg": stats(rot, float(np.degrees(1.0))),
        "mean_tags": float(np.mean(run["tags"])),
        "fps": float(1.0 / latency.mean()),
        "latency_median_ms": float(np.median(latency) * 1000.0),
        "cpu_fps": float(1.0 / np.mean(run["cpu_s"])),
    }


def resolution_experiment(model: HandleModel, settings: Settings, progress: Progress) -> dict:
    """Measured displacement of each 1 mm step, sideways (camera x) and in depth (z)."""
    camera = camera_at(*FULL_HD)
    tracker = HandleTracker(model, camera)
    rng = np.random.default_rng(settings.seed + 1)
    rotation, centre = plate_pose(np.radians(30.0), RESOLUTION_DISTANCE_M)
    result = {}
    for axis_name, axis in (("x", 0), ("z", 2)):
        measured = np.full((settings.resolution_steps + 1, settings.repeats), np.nan)
        for step in range(settings.resolution_steps + 1):
            position = centre.copy()
            position[axis] += step * STEP_M
            for r in range(settings.repeats):
                image = render_handle(model, camera, rotation, position, SCENE, rng)
                m = tracker.measure(image)
                if m is not None:
                    measured[step, r] = m.position[axis] - centre[axis]
        means = np.nanmean(measured, axis=1)
        steps = np.diff(means)
        result[axis_name] = {
            "true_mm": (np.arange(settings.resolution_steps + 1) * STEP_M * 1000).tolist(),
            "measured_mm": (measured * 1000).tolist(),
            "step_mean_mm": float(np.nanmean(steps) * 1000),
            "step_std_mm": float(np.nanstd(steps) * 1000),
            "repeat_std_mm": float(np.nanmean(np.nanstd(measured, axis=1)) * 1000),
            "steps_resolved": float(np.mean(np.abs(steps - STEP_M) < STEP_M / 2)),
        }
        progress.say(f"resolution {model.name} along {axis_name}: done")
    return result


def _plots(out: Path, rotation: dict, resolution: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    size = next(iter(rotation))  # the first resolution (1920x1080 unless told otherwise)
    for name, run in rotation[size].items():
        axes[0].plot(run["yaw_deg"], np.array(run["position_err_m"]) * 1000, label=name)
        axes[1].plot(run["yaw_deg"], np.degrees(run["rotation_err_rad"]), label=name)
    axes[0].set_ylabel("position error (mm)")
    axes[1].set_ylabel("rotation error (deg)")
    axes[1].set_xlabel("turn on the plate (deg)")
    axes[0].set_title(f"SIMULATED {size}, {ROTATION_DISTANCE_M} m: unfiltered pose error per frame")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(out / "rotation.png", dpi=100)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, axis_name in zip(axes, ("x", "z"), strict=True):
        for name, result in resolution.items():
            r = result[axis_name]
            measured = np.array(r["measured_mm"])
            relative = np.nanmean(measured, axis=1) - np.nanmean(measured[0])
            ax.errorbar(r["true_mm"], relative, yerr=np.nanstd(measured, axis=1),
                        fmt="o-", capsize=3, label=name)  # fmt: skip
        ax.plot(r["true_mm"], r["true_mm"], "k:", label="true")
        ax.set_xlabel(f"true displacement along camera {axis_name} (mm)")
        ax.set_ylabel("measured (mm)")
        ax.legend()
    axes[0].set_title("SIMULATED 1 mm steps at 0.8 m, 1920x1080")
    fig.tight_layout()
    fig.savefig(out / "resolution.png", dpi=100)
    plt.close(fig)


def _report(rotation: dict, resolution: dict, command: str) -> str:
    lines = [
        "# Handle tracking on SIMULATED images",
        "",
        f"`{command}`: pinhole camera, 70 degrees across, rendered tags (blur sigma "
        f"{SCENE.blur_sigma_px} px, noise sigma {SCENE.noise_sigma} grey levels), unfiltered "
        "per-frame poses against the rendered truth.",
        "",
        f"## Rotation on a plate ({ROTATION_DISTANCE_M} m, camera {ROTATION_ELEVATION_DEG:g} "
        f"deg above the plate, handle leaning {ROTATION_TILT_DEG:g} deg)",
        "",
        "| image | handle | found | tags used | position mean / p95 / max (mm) | "
        "rotation mean / p95 / max (deg) | frames/s (wall) | median latency (ms) | "
        "frames/s (CPU time) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for size, runs in rotation.items():
        for name, run in runs.items():
            s = summary(run)
            p, r = s["position_mm"], s["rotation_deg"]
            lines.append(
                f"| {size} | {name} | {s['found']:.0%} | {s['mean_tags']:.1f} | "
                f"{p['mean']:.2f} / {p['p95']:.2f} / {p['max']:.2f} | "
                f"{r['mean']:.2f} / {r['p95']:.2f} / {r['max']:.2f} | {s['fps']:.0f} | "
                f"{s['latency_median_ms']:.1f} | {s['cpu_fps']:.0f} |"
            )
    lines += [
        "",
        "Error of the 26-faced handle / error of the cube (below 1: the 26-faced is better; "
        "0.2 would be the 80 % cut):",
        "",
        "| image | error | mean | p95 | max |",
        "| --- | --- | --- | --- | --- |",
    ]
    for size, runs in rotation.items():
        six, many = summary(runs["handle6"]), summary(runs["handle26"])
        for what in ("position_mm", "rotation_deg"):
            ratios = [many[what][k] / six[what][k] for k in ("mean", "p95", "max")]
            lines.append(f"| {size} | {what.split('_')[0]} | "
                         + " | ".join(f"{r:.2f}" for r in ratios) + " |")  # fmt: skip
    lines += [
        "",
        f"## 1 mm steps at {RESOLUTION_DISTANCE_M} m, 1920x1080",
        "",
        "| handle | axis | measured step mean +- std (mm) | steps within 0.5 mm of 1 mm | "
        "spread of repeats (std, mm) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, result in resolution.items():
        for axis_name, r in result.items():
            lines.append(f"| {name} | {axis_name} | {r['step_mean_mm']:.2f} +- "
                         f"{r['step_std_mm']:.2f} | {r['steps_resolved']:.0%} | "
                         f"{r['repeat_std_mm']:.2f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def run(out: Path, settings: Settings, progress: Progress, command: str) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    models = {name: load_handle(name) for name in HANDLES}
    rotation = {
        f"{w}x{h}": {name: rotation_experiment(m, (w, h), settings, progress)
                     for name, m in models.items()}
        for w, h in settings.resolutions
    }  # fmt: skip
    resolution = {name: resolution_experiment(m, settings, progress) for name, m in models.items()}
    _plots(out, rotation, resolution)
    report = _report(rotation, resolution, command)
    (out / "report.md").write_text(report)
    results = {"rotation": rotation, "resolution": resolution}
    (out / "results.json").write_text(json.dumps(results, indent=1))
    return results


QUICK = Settings(rotation_frames=12, resolution_steps=2, repeats=2)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m aharobot.bench.teleop_accuracy",
                                description=__doc__.split("\n\n")[0])  # fmt: skip
    p.add_argument("--out", default=str(RESULTS), help="output folder")
    p.add_argument("--quick", action="store_true", help="a few frames only (a smoke test)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--readme", action="store_true",
                   help="only copy the report's tables into host/teleop/README.md")  # fmt: skip
    a = p.parse_args(argv)
    if a.readme:
        TELEOP_README.write_text(readme.render(TELEOP_README.read_text()))
        return 0
    command = "aha teleop bench" + (" --quick" if a.quick else "")
    run(Path(a.out), QUICK if a.quick else Settings(), Progress(a.quiet), command)
    sys.stdout.write((Path(a.out) / "report.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
