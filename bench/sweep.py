"""The paper's claims over a family of simulated plants, configurations side by side.

    python -m aharobot.bench.sweep --out runs/sweep --n 48 --seed 1
    python -m aharobot.bench.sweep --out runs/sweep --family plants.toml --configs paper,no_dither
    python -m aharobot.bench.sweep --out runs/cal --n 12 --seed 7777 --configs default,calibrated

For every plant of the family (sim/family.py) and every configuration (JOINT_CONFIG
changes on top of the board's defaults) it runs the 2-count stair, the +-256 square
at the board's default gains and at the bench's kp, and the repeatability test, each on a
fresh SIL board, in parallel over the CPU cores. Every claim is judged on the simulated
shaft (the firmware's reading beside it in the JSON):

    stair_8of8      all 8 steps end with the shaft within +-1 count (steady error)
    stair_le2of8    at most 2 of 8 steps do (the claim for dither off)
    square_default  every half after the first: shaft limit cycle <= 1 count p-p, steady
                    error <= 1 count and not stuck (default gains)
    square_kp20     the same at the bench's square kp

The "calibrated" configuration (not run unless named) first runs `aha calibrate` on each
plant and then uses the u_s and u_b it proposed (the plants' mounts and offsets are the
configured ones already); a plant whose calibration stops has no runs under it and is
listed in the JSON's calibrations.

Files: sweep.md (tables), sweep.json (every plant's numbers), heatmap_<claim>.png.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
import tomllib
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from aharobot.calibration.limits import LIMIT_CYCLE_OK_COUNTS
from aharobot.errors import UsageError
from aharobot.sim import family as fam

from . import catalogue, runner
from . import experiments as ex
from .session import SimSetup

JOINT = catalogue.SWEEP_JOINT
TOLERANCE_COUNTS = 1.0
STAIR_STEPS = 8  # 4 up, 4 down
STAIR_FEW_STEPS = 2  # "dither off: at most 2 of 8 steps tracked"

CONFIGS = catalogue.SWEEP_CONFIGS
KINDS = catalogue.SWEEP_KINDS
CLAIMS = {
    "stair_8of8": "2-count stairs: 8/8 steps end with the shaft within +-1 count",
    "stair_le2of8": "2-count stairs: at most 2/8 steps end with the shaft within +-1 count",
    "square_default": "square at default gains: shaft limit cycle <= 1 p-p and steady <= 1",
    "square_kp20": f"square at kp {ex.SQUARE_KP:g}: shaft limit cycle <= 1 p-p and steady <= 1",
}
CLAIM_KIND = {"stair_8of8": "stair", "stair_le2of8": "stair",
              "square_default": "square_default", "square_kp20": "square_kp20"}  # fmt: skip
# The targets of the precision work: (claim, configuration).
TARGETS = (("stair_8of8", "default"), ("square_default", "default"),
           ("square_kp20", "default"), ("stair_le2of8", "no_dither"))  # fmt: skip


@dataclass(frozen=True)
class Durations:
    """Experiment lengths (shorter for quick checks)."""

    stair_dwell_s: float = 2.0
    square_cycles: int = 3
    repeat_n: int = 15


def experiment(kind: str, d: Durations, tick_s: float = ex.TICK_S) -> ex.Experiment:
    """A sweep experiment, sampled at the board's tick."""
    if kind == "stair":
        return ex.stair(dwell_s=d.stair_dwell_s, tick_s=tick_s)
    if kind == "square_default":
        return ex.square(cycles=d.square_cycles, kp_pwm_per_count=None, tick_s=tick_s)
    if kind == "square_kp20":
        return ex.square(cycles=d.square_cycles, tick_s=tick_s)
    if kind == "repeat":
        return ex.repeat(n=d.repeat_n, tick_s=tick_s)
    if kind == "step":
        return ex.step(tick_s=tick_s)
    raise UsageError(f"unknown experiment {kind!r} (choose from {', '.join(KINDS)}, step)")


def setup_of(plant: fam.FamilyPlant) -> SimSetup:
    return SimSetup(seed=plant.seed, overrides=plant.overrides())


# -- one run (in a worker process) -----------------------------------------------------------
@dataclass(frozen=True)
class Task:
    plant: fam.FamilyPlant
    config: str
    changes: Mapping[str, Any]
    kind: str
    durations: Durations
    joint: str = JOINT
    tick_period_us: int | None = None  # None: the firmware's default, no bus figures


def run_task(task: Task) -> dict[str, Any]:
    """One experiment on one plant under one configuration; a compact summary (with the
    board's bus load and overruns when the task sets the tick)."""
    if task.tick_period_us is None:
        return _summary(task, setup_of(task.plant), None)
    setup = replace(setup_of(task.plant), tick_period_us=task.tick_period_us)
    stats: dict[str, int] = {}
    out = _summary(task, setup, stats)
    ticks = max(1, stats["ticks"])
    out["bus_load_pct"] = 100.0 * stats["sum_bus_us"] / (ticks * task.tick_period_us)
    out["max_bus_us"] = stats["max_bus_us"]
    out["overruns"] = stats["overruns"]
    return out


def _summary(task: Task, setup: SimSetup, stats: dict[str, int] | None) -> dict[str, Any]:
    tick_s = (task.tick_period_us or round(ex.TICK_S * 1e6)) * 1e-6
    exp = experiment(task.kind, task.durations, tick_s)
    trace, bench = runner.run_experiment(setup, exp, task.joint, dict(task.changes), stats)
    if task.kind == "step":
        shaft = ex.plateau_metrics(trace, exp.offsets, TOLERANCE_COUNTS)["shaft"][-1]
        return {"settling_time_s": bench["settling_time_s"],
                "overshoot_counts": bench["overshoot_counts"],
                "shaft_steady_counts": shaft["steady_error_counts"]}  # fmt: skip
    if task.kind == "repeat":
        shaft = bench["shaft"]
        return {"firmware_three_sigma_counts": bench["three_sigma_counts"],
                "shaft_three_sigma_counts": shaft["three_sigma_counts"],
                "shaft_mean_counts": shaft["mean_counts"]}  # fmt: skip
    per = ex.plateau_metrics(trace, exp.offsets, TOLERANCE_COUNTS)
    if task.kind == "stair":
        return stair_summary(per, bench)
    return square_summary(per, bench)


def stair_summary(per: Mapping[str, list[dict[str, Any]]], bench: Mapping[str, Any]) -> dict:
    shaft, firmware = per["shaft"], per["firmware"]
    return {
        "steps": len(shaft),
        "bench_tracked": bench["tracked"],  # what `aha bench stair` reports (firmware q)
        "firmware_within": sum(s["within"] for s in firmware),
        "shaft_within": sum(s["within"] for s in shaft),
        "shaft_tracked": sum(s["tracked"] for s in shaft),
        "shaft_stuck": sum(s["stuck"] for s in shaft),
        "shaft_steady_counts": [s["steady_error_counts"] for s in shaft],
    }


def square_summary(per: Mapping[str, list[dict[str, Any]]], bench: Mapping[str, Any]) -> dict:
    """Over the halves after the first (which starts at rest), the worst half."""
    later = per["shaft"][1:] or per["shaft"]
    worst_pp = max(h["limit_cycle_pp_counts"] for h in later)
    worst_steady = max(abs(h["steady_error_counts"]) for h in later)
    stuck = sum(h["stuck"] for h in later)
    return {
        "bench_limit_cycle_pp_counts": bench["limit_cycle_pp_counts"],  # firmware q, median
        "shaft_limit_cycle_pp_max_counts": worst_pp,
        "shaft_steady_max_counts": worst_steady,
        "shaft_stuck_halves": stuck,
        "pass": worst_pp <= TOLERANCE_COUNTS and worst_steady <= TOLERANCE_COUNTS and not stuck,
    }


def claims_of(runs: Mapping[str, dict[str, Any]]) -> dict[str, bool]:
    """The claims' verdicts for one plant under one configuration (missing runs: absent)."""
    out: dict[str, bool] = {}
    if "stair" in runs:
        within = runs["stair"]["shaft_within"]
        out["stair_8of8"] = within == runs["stair"]["steps"]
        out["stair_le2of8"] = within <= STAIR_FEW_STEPS
    for kind in ("square_default", "square_kp20"):
        if kind in runs:
            out[kind] = bool(runs[kind]["pass"])
    return out


def calibrate(plant: fam.FamilyPlant, joint: str = JOINT) -> dict[str, Any]:
    """`aha calibrate` (every step) on a fresh board of the plant: the JOINT_CONFIG changes
    it proposes for the tuning (u_s, u_b), or the error that stopped it."""
    from aharobot.bench.session import Session
    from aharobot.calibration.limits import CalibrationError
    from aharobot.calibration.run import run_calibration

    try:
        with Session.sim(setup_of(plant)) as session:
            result = run_calibration(session, joint)
    except CalibrationError as exc:
        return {"error": str(exc)}
    changes: dict[str, Any] = {}
    if result.u_s is not None:
        changes["u_s"] = result.u_s
    if result.u_b is not None:
        changes.update(u_b=result.u_b, counter_drive_enable=True)
    return {"changes": changes, "breakaway_pwm": result.breakaway_pwm,
            "dead_band_counts": [r.dead_band_mean_counts for r in result.motors],
            "noise_counts": result.noise_counts,
            "bias_limit_counts": result.bias_limit_counts}  # fmt: skip


def _calibrations(plants: list[fam.FamilyPlant], pool: ProcessPoolExecutor, joint: str,
                  progress: runner.Progress) -> dict[str, dict[str, Any]]:  # fmt: skip
    futures = {pool.submit(calibrate, p, joint): p for p in plants}
    out: dict[str, dict[str, Any]] = {}
    for done, future in enumerate(as_completed(futures), 1):
        plant = futures[future]
        out[plant.name] = future.result()
        progress(f"calibrated {done}/{len(plants)} {plant.name}: "
                 + str(out[plant.name].get("changes", out[plant.name].get("error"))))  # fmt: skip
    return out


# -- the sweep -------------------------------------------------------------------------------
def run_sweep(plants: list[fam.FamilyPlant], configs: Mapping[str, Mapping[str, Any]],
              kinds: tuple[str, ...] = KINDS, durations: Durations | None = None,
              jobs: int | None = None, progress: runner.Progress | None = None,
              joint: str = JOINT) -> dict[str, Any]:  # fmt: skip
    """Every (plant, configuration, experiment) on `jobs` processes; the results by plant
    name, then configuration, then experiment, each with its claims' verdicts."""
    durations = durations or Durations()
    progress = progress or runner.Progress()
    results: dict[str, dict[str, dict[str, Any]]] = {
        p.name: {c: {} for c in configs} for p in plants
    }
    jobs = max(1, jobs or os.cpu_count() or 1)
    from aharobot.sil import native

    native.library_path()  # built here once: workers building a stale library at once clash
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        calibrations = (_calibrations(plants, pool, joint, progress)
                        if catalogue.CALIBRATED in configs else {})  # fmt: skip
        tasks = [Task(p, c, {**ch, **calibrations[p.name]["changes"]}
                      if c == catalogue.CALIBRATED else dict(ch), k, durations, joint)
                 for p in plants for c, ch in configs.items() for k in kinds
                 if c != catalogue.CALIBRATED or "changes" in calibrations[p.name]]  # fmt: skip
        progress(f"sweep: {len(plants)} plants x {len(configs)} configurations x {len(kinds)} "
                 f"experiments: {len(tasks)} runs on {jobs} processes")  # fmt: skip
        futures = {pool.submit(run_task, t): t for t in tasks}
        for done, future in enumerate(as_completed(futures), 1):
            t = futures[future]
            summary = future.result()
            results[t.plant.name][t.config][t.kind] = summary
            progress(f"{done}/{len(tasks)} {t.plant.name} {t.config} {t.kind}: "
                     + _brief(t.kind, summary))  # fmt: skip
    for name, per_config in results.items():
        for runs in per_config.values():
            runs["claims"] = claims_of(runs)
        if name in calibrations:
            per_config[catalogue.CALIBRATED]["calibration"] = calibrations[name]
    return results


def _brief(kind: str, s: Mapping[str, Any]) -> str:
    if kind == "stair":
        return (f"shaft within {s['shaft_within']}/{s['steps']} (bench tracked "
                f"{s['bench_tracked']}), stuck {s['shaft_stuck']}")  # fmt: skip
    if kind == "repeat":
        return f"shaft 3 sigma {s['shaft_three_sigma_counts']:.3f} counts"
    return (f"shaft cycle {s['shaft_limit_cycle_pp_max_counts']:.2f}, steady "
            f"{s['shaft_steady_max_counts']:.2f}, pass {s['pass']}")  # fmt: skip


# -- aggregation -----------------------------------------------------------------------------
def verdicts(results: Mapping[str, Any], config: str, claim: str) -> dict[str, bool]:
    """plant name -> verdict of `claim` under `config` (plants that lack the run left out)."""
    return {name: per[config]["claims"][claim] for name, per in results.items()
            if claim in per[config]["claims"]}  # fmt: skip


def fractions(results: Mapping[str, Any], configs: list[str]) -> dict[str, dict[str, float]]:
    """config -> claim -> fraction of plants where it holds."""
    out: dict[str, dict[str, float]] = {}
    for config in configs:
        out[config] = {}
        for claim in CLAIMS:
            v = list(verdicts(results, config, claim).values())
            if v:
                out[config][claim] = sum(v) / len(v)
    return out


def correlations(plants: list[fam.FamilyPlant], results: Mapping[str, Any],
                 configs: list[str]) -> dict[str, dict[str, dict[str, float | None]]]:  # fmt: skip
    """config -> claim -> figure -> Pearson r of the verdict (1 pass, 0 fail) with the
    figure over the plants (None when either is constant: nothing to correlate)."""
    by_name = {p.name: p for p in plants}
    out: dict[str, dict[str, dict[str, float | None]]] = {}
    for config in configs:
        out[config] = {}
        for claim in CLAIMS:
            v = verdicts(results, config, claim)
            if not v:
                continue
            passed = np.array([float(x) for x in v.values()])
            out[config][claim] = {
                key: _pearson(np.array([getattr(by_name[n], key) for n in v]), passed)
                for key in fam.LIMITS
            }
    return out


def _pearson(x: np.ndarray, y: np.ndarray) -> float | None:
    if x.size < 2 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    return float(np.corrcoef(x, y)[0, 1])


def bench_disagreements(results: Mapping[str, Any],
                        configs: list[str]) -> dict[str, dict[str, dict[str, int]]]:  # fmt: skip
    """config -> claim -> how often the bench's own verdict (firmware q: `aha bench stair`
    tracked 8/8, `aha bench square` limit cycle <= 1 count) and the shaft's disagree."""
    out: dict[str, dict[str, dict[str, int]]] = {}
    for config in configs:
        out[config] = {}
        for claim, kind in (("stair_8of8", "stair"), ("square_default", "square_default"),
                            ("square_kp20", "square_kp20")):  # fmt: skip
            pairs = [(_bench_pass(kind, per[config][kind]), per[config]["claims"][claim])
                     for per in results.values() if kind in per[config]]  # fmt: skip
            if pairs:
                out[config][claim] = {
                    "bench_pass_shaft_fail": sum(b and not s for b, s in pairs),
                    "bench_fail_shaft_pass": sum(s and not b for b, s in pairs),
                }
    return out


def _bench_pass(kind: str, summary: Mapping[str, Any]) -> bool:
    if kind == "stair":
        return summary["bench_tracked"] == summary["steps"]
    return summary["bench_limit_cycle_pp_counts"] <= TOLERANCE_COUNTS


def medians(results: Mapping[str, Any], configs: list[str]) -> dict[str, dict[str, float]]:
    """config -> a few medians over the plants (the numbers behind the verdicts)."""
    keys = (("stair", "shaft_within"), ("stair", "bench_tracked"), ("stair", "shaft_stuck"),
            ("square_default", "shaft_limit_cycle_pp_max_counts"),
            ("square_kp20", "shaft_limit_cycle_pp_max_counts"),
            ("square_kp20", "bench_limit_cycle_pp_counts"),
            ("repeat", "shaft_three_sigma_counts"))  # fmt: skip
    out: dict[str, dict[str, float]] = {}
    for config in configs:
        out[config] = {}
        for kind, key in keys:
            values = [per[config][kind][key] for per in results.values() if kind in per[config]]
            if values:
                out[config][f"{kind}.{key}"] = float(np.median(values))
    return out


# -- files -----------------------------------------------------------------------------------
def markdown(data: Mapping[str, Any]) -> str:
    configs = list(data["configs"])
    frac, target = data["fractions"], data["target_fraction"]
    claims = [c for c in CLAIMS if any(c in frac[k] for k in configs)]
    lines = [
        "# Sweep over a plant family (SIMULATED)",
        "",
        f"{len(data['plants'])} plants ({data['family']}), joint `{data['joint']}`, "
        f"{data['jobs']} processes, wall time {data['wall_time_s']:.0f} s.",
        f"Command: `{data['command']}`",
        "",
        "## Fraction of plants where each claim holds (judged on the simulated shaft)",
        "",
        "| config | " + " | ".join(claims) + " |",
        "|---" * (len(claims) + 1) + "|",
    ]
    for config in configs:
        cells = " | ".join(_pct(frac[config].get(c)) for c in claims)
        lines.append(f"| {config} | {cells} |")
    cal = [per[catalogue.CALIBRATED].get("calibration", {}) for per in data["results"].values()
           if catalogue.CALIBRATED in per]  # fmt: skip
    if cal:
        stopped = sum("error" in c for c in cal)
        lines += ["", f"calibrated: `aha calibrate` on each plant first; it completed on "
                      f"{len(cal) - stopped} of {len(cal)} plants."]  # fmt: skip
        limits = [c["bias_limit_counts"] for c in cal if c.get("bias_limit_counts") is not None]
        if limits:
            wider = sum(x > LIMIT_CYCLE_OK_COUNTS for x in limits)
            lines[-1] += (f" The bias step's limit cycle bound, widened by the reading's noise at "
                          f"rest, was {min(limits):.2f}-{max(limits):.2f} counts (above "
                          f"{LIMIT_CYCLE_OK_COUNTS:g} on {wider}).")  # fmt: skip
    lines += ["", f"## Targets (a target is met when the fraction is >= {target:.0%})", "",
              "| target | config | measured | met |", "|---|---|---|---|"]  # fmt: skip
    for claim, config in data["targets"]:
        got = frac.get(config, {}).get(claim)
        met = "n/a" if got is None else ("yes" if got >= target else "NO")
        lines.append(f"| {CLAIMS[claim]} | {config} | {_pct(got)} | {met} |")
    lines += ["", "## Medians over the plants", ""]
    keys = sorted({k for config in configs for k in data["medians"][config]})
    lines += ["| config | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for config in configs:
        cells = " | ".join(_num(data["medians"][config].get(k)) for k in keys)
        lines.append(f"| {config} | {cells} |")
    lines += ["", "## The bench's verdict (firmware q) against the shaft's", "",
              "Plants where `aha bench` (stair: 8/8 tracked; square: limit cycle <= 1 count,"
              " both on q) passes and the shaft fails, and the reverse.", "",
              "| config | claim | bench pass, shaft fail | bench fail, shaft pass |",
              "|---|---|---|---|"]  # fmt: skip
    for config, per_claim in data["disagreements"].items():
        for claim, n in per_claim.items():
            lines.append(f"| {config} | {claim} | {n['bench_pass_shaft_fail']} | "
                         f"{n['bench_fail_shaft_pass']} |")  # fmt: skip
    lines += ["", "## Correlation of the verdict (1 pass) with the plant figures (Pearson r)", "",
              "| config | claim | " + " | ".join(fam.LIMITS) + " |",
              "|---" * (len(fam.LIMITS) + 2) + "|"]  # fmt: skip
    for config, per_claim in data["correlations"].items():
        for claim, rs in per_claim.items():
            lines.append(f"| {config} | {claim} | " + " | ".join(_num(r) for r in rs.values())
                         + " |")  # fmt: skip
    lines += ["", "Heat maps: " + ", ".join(f"![{c}](heatmap_{c}.png)" for c in claims), ""]
    return "\n".join(lines)


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{v:.0%}"


def _num(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.2f}"


def build(out: str | Path, plants: list[fam.FamilyPlant], configs: Mapping[str, Mapping],
          *, kinds: tuple[str, ...] = KINDS, durations: Durations | None = None,
          jobs: int | None = None, family: str = "", command: str = "",
          target_fraction: float = 1.0, joint: str = JOINT,
          progress: runner.Progress | None = None) -> dict[str, Any]:  # fmt: skip
    """Run the sweep and write sweep.md, sweep.json and the heat maps into `out`."""
    from . import sweep_plots

    folder = runner.prepare_out(out)
    progress = progress or runner.Progress()
    for p in plants:
        progress(f"plant {p}")
    t0 = time.monotonic()
    results = run_sweep(plants, configs, kinds, durations, jobs, progress, joint)
    names = list(configs)
    data = {
        "command": command, "family": family, "joint": joint,
        "jobs": max(1, jobs or os.cpu_count() or 1),
        "wall_time_s": time.monotonic() - t0,
        "durations": asdict(durations or Durations()), "kinds": list(kinds),
        "configs": {k: dict(v) for k, v in configs.items()},
        "claims": CLAIMS, "targets": [list(t) for t in TARGETS if t[1] in configs],
        "target_fraction": target_fraction,
        "plants": [p.record() for p in plants],
        "fractions": fractions(results, names),
        "medians": medians(results, names),
        "correlations": correlations(plants, results, names),
        "disagreements": bench_disagreements(results, names),
        "results": results,
    }  # fmt: skip
    runner.write_json(folder / "sweep.json", data)
    (folder / "sweep.md").write_text(markdown(data))
    for claim in CLAIMS:
        if any(claim in data["fractions"][c] for c in names):
            cells = {c: verdicts(results, c, claim) for c in names}
            sweep_plots.heatmap(folder / f"heatmap_{claim}.png", plants, cells,
                                CLAIMS[claim], target_fraction)  # fmt: skip
    progress(f"sweep written: {folder / 'sweep.md'} ({data['wall_time_s']:.1f} s)")
    return data


# -- command line ----------------------------------------------------------------------------
def load_configs(names: str, path: str | None) -> dict[str, dict[str, Any]]:
    """The chosen configurations: built-in names, and [name] tables from `path`."""
    known = dict(CONFIGS)
    if path is not None:
        try:
            with open(path, "rb") as f:
                extra = tomllib.load(f)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise UsageError(f"--config-file {path}: {exc}") from None
        for name, changes in extra.items():
            if not isinstance(changes, dict):
                raise UsageError(f"--config-file {path}: [{name}] must be a table of changes")
            known[name] = changes
    chosen = [n for n in names.split(",") if n] if names else list(known)
    known[catalogue.CALIBRATED] = {}  # only when named: it calibrates every plant first
    unknown = [n for n in chosen if n not in known]
    if unknown:
        raise UsageError(f"unknown configuration {unknown[0]!r} (choose from {', '.join(known)})")
    return {n: known[n] for n in chosen}


def run_args(a: argparse.Namespace, command: str = "") -> int:
    try:
        if a.family:
            plants, family = fam.load(a.family), a.family
        else:
            plants = fam.draw(a.n, a.seed, method=a.method)
            family = f"drawn: n {a.n}, seed {a.seed}, {a.method}"
    except fam.FamilyError as exc:
        raise UsageError(str(exc)) from None
    durations = Durations(a.stair_dwell, a.square_cycles, a.repeat_n)
    if a.rates:
        from . import rate_sweep

        rates = rate_sweep.parse_rates(a.rates)
        data = rate_sweep.build(a.out, plants, rates, durations, jobs=a.jobs, family=family,
                                command=command or " ".join(sys.argv), joint=a.joint,
                                progress=runner.Progress(not a.quiet))  # fmt: skip
        print(rate_sweep.markdown(data))
        return 0
    kinds = tuple(k for k in a.experiments.split(",") if k)
    for k in kinds:
        experiment(k, Durations())  # an unknown name fails before anything runs
    data = build(a.out, plants, load_configs(a.configs, a.config_file), kinds=kinds,
                 durations=durations,
                 jobs=a.jobs, family=family, command=command or " ".join(sys.argv),
                 target_fraction=a.target_fraction, joint=a.joint,
                 progress=runner.Progress(not a.quiet))  # fmt: skip
    print(markdown(data))
    return 0


def main(argv: list[str] | None = None) -> int:
    """`python -m aharobot.bench.sweep ...` is `aha bench sweep ...` (one error wrapper)."""
    from aharobot.cli.main import main as aha_main

    return aha_main(["bench", "sweep", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
