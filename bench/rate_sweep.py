"""The joint loop's tick rate over a family of simulated plants: the same experiments at
each rate (the board built at that tick period), with the board's bus load and overruns.

    aha bench sweep --rates 66.7,100,200,400 --out runs/rates --n 8

Per rate, over the plants (shaft figures, the simulated plant's own angle):
    stair       2-count stair steps ending within +-1 count (of all plants' steps)
    square      +-256 square at the default gains passing (limit cycle and steady <= 1 count)
    step        200-count step: median settling time into +-2 counts, median |steady|
    repeat      median 3-sigma of the repeatability test
    bus         mean bus time per tick as a share of the period, the worst tick, overruns

Files: rates.md (the table) and rates.json (every run's summary).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from aharobot.errors import UsageError
from aharobot.sil.serve import tick_period_of
from aharobot.sim import family as fam

from . import runner
from . import sweep as sw

RATE_KINDS = ("stair", "square_default", "step", "repeat")


def parse_rates(text: str) -> list[float]:
    """`--rates 66.7,100,200,400`: tick rates in Hz."""
    try:
        rates = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError(f"--rates takes rates in Hz separated by commas, got {text!r}") from None
    if not rates:
        raise UsageError("--rates: name at least one rate")
    for r in rates:
        tick_period_of(r)  # out of range: a one-line error before anything runs
    return rates


def run_rates(plants: list[fam.FamilyPlant], rates: list[float], durations: sw.Durations,
              jobs: int | None, progress: runner.Progress,
              joint: str = sw.JOINT) -> dict[str, dict[str, dict[str, Any]]]:  # fmt: skip
    """results[rate label][plant][kind] = the run's summary."""
    results: dict[str, dict[str, dict[str, Any]]] = {
        f"{r:g}": {p.name: {} for p in plants} for r in rates
    }
    jobs = max(1, jobs or os.cpu_count() or 1)
    from aharobot.sil import native

    native.library_path()  # built once here, not by every worker at once
    items = [(f"{r:g}", sw.Task(p, "default", {}, k, durations, joint, tick_period_of(r)))
             for r in rates for p in plants for k in RATE_KINDS]  # fmt: skip
    progress(f"rates: {len(rates)} rates x {len(plants)} plants x {len(RATE_KINDS)} "
             f"experiments: {len(items)} runs on {jobs} processes")  # fmt: skip
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(sw.run_task, t): (label, t) for label, t in items}
        for done, future in enumerate(as_completed(futures), 1):
            label, t = futures[future]
            results[label][t.plant.name][t.kind] = future.result()
            progress(f"{done}/{len(items)} {label} Hz {t.plant.name} {t.kind}")
    return results


def _median(values: list[float]) -> float | None:
    finite = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(finite)) if finite else None


def rate_row(per_plant: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """One rate's figures over the plants."""
    runs = [r for plant in per_plant.values() for r in plant.values()]
    stairs = [p["stair"] for p in per_plant.values() if "stair" in p]
    squares = [p["square_default"] for p in per_plant.values() if "square_default" in p]
    steps = [p["step"] for p in per_plant.values() if "step" in p]
    repeats = [p["repeat"] for p in per_plant.values() if "repeat" in p]
    return {
        "stair_within": sum(s["shaft_within"] for s in stairs),
        "stair_steps": sum(s["steps"] for s in stairs),
        "square_pass": sum(bool(s["pass"]) for s in squares),
        "square_runs": len(squares),
        "square_pp_median_counts": _median([s["shaft_limit_cycle_pp_max_counts"] for s in squares]),
        "step_settling_median_s": _median([s["settling_time_s"] for s in steps]),
        "step_steady_median_counts": _median([abs(s["shaft_steady_counts"]) for s in steps]),
        "repeat_three_sigma_median_counts": _median(
            [s["shaft_three_sigma_counts"] for s in repeats]
        ),
        "bus_load_mean_pct": _median([r["bus_load_pct"] for r in runs]),
        "max_bus_us": max((r["max_bus_us"] for r in runs), default=0),
        "overruns": sum(r["overruns"] for r in runs),
    }


def markdown(data: Mapping[str, Any]) -> str:
    head = ("| rate (Hz) | tick (us) | stair steps within +-1 | square pass | square p-p median "
            "| step settling median (s) | step steady median | repeat 3-sigma median "
            "| bus load median | worst tick bus (us) | overruns |")  # fmt: skip
    lines = [
        f"# Tick rate sweep (SIMULATED: SIL firmware on {data['family']})", "",
        f"`{data['command']}`", "", head, "|" + "---|" * 11,
    ]  # fmt: skip
    for label, row in data["rows"].items():
        lines.append(
            f"| {label} | {tick_period_of(float(label))} "
            f"| {row['stair_within']}/{row['stair_steps']} "
            f"| {row['square_pass']}/{row['square_runs']} "
            f"| {sw._num(row['square_pp_median_counts'])} "
            f"| {sw._num(row['step_settling_median_s'])} "
            f"| {sw._num(row['step_steady_median_counts'])} "
            f"| {sw._num(row['repeat_three_sigma_median_counts'])} "
            f"| {sw._num(row['bus_load_mean_pct'])} % | {row['max_bus_us']} | {row['overruns']} |"
        )
    lines += ["", "Counts are encoder counts of the simulated shaft; "
              f"wall time {data['wall_time_s']:.0f} s."]  # fmt: skip
    return "\n".join(lines) + "\n"


def build(out: str | Path, plants: list[fam.FamilyPlant], rates: list[float],
          durations: sw.Durations, *, jobs: int | None, family: str, command: str,
          joint: str, progress: runner.Progress) -> dict[str, Any]:  # fmt: skip
    folder = runner.prepare_out(out)
    t0 = time.monotonic()
    results = run_rates(plants, rates, durations, jobs, progress, joint)
    data = {
        "command": command, "family": family, "joint": joint,
        "durations": asdict(durations), "kinds": list(RATE_KINDS),
        "wall_time_s": time.monotonic() - t0,
        "rows": {label: rate_row(per) for label, per in results.items()},
        "plants": [p.record() for p in plants], "results": results,
    }  # fmt: skip
    runner.write_json(folder / "rates.json", data)
    (folder / "rates.md").write_text(markdown(data))
    progress(f"rates written: {folder / 'rates.md'}")
    return data
