"""Running experiments and writing their files: telemetry CSV, PNG plot, metrics.json.

A target is a port (real board) or a `SimSetup` (a fresh simulated board per run, so the
runs of a comparison start from the same state and do not depend on each other).
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from aharobot.errors import UsageError

from . import plots
from .experiments import CONFIGS, Experiment
from .session import Session, SimSetup, Trace

Target = str | SimSetup
# The square wave's comparison plot shows the error within this band (counts): the
# limit cycle of a count or two is what the plot is for, not the 512-count swing.
SQUARE_ZOOM_COUNTS = 6.0


class Progress:
    """A line per run on stderr, with the elapsed wall time."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self.t0 = time.monotonic()

    def __call__(self, text: str) -> None:
        if self.enabled:
            print(f"[{time.monotonic() - self.t0:6.1f} s] {text}", file=sys.stderr, flush=True)


def open_session(target: Target) -> Session:
    return Session.sim(target) if isinstance(target, SimSetup) else Session.port(target)


def prepare_out(out: str | Path) -> Path:
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the directory ({exc.strerror})") from None
    return path


def run_experiment(
    target: Target, exp: Experiment, joint: str, changes: dict[str, Any] | None = None,
    board_stats: dict[str, int] | None = None,
) -> tuple[Trace, dict[str, Any]]:  # fmt: skip
    """One run: the experiment's own config changes, then `changes`, on `joint`. A
    simulated board's counters at the end go into `board_stats` when given."""
    with open_session(target) as session:
        session.check_joint(joint)
        session.configure(joint, **{**exp.config, **(changes or {})})
        trace = session.run(joint, exp.offsets)
        if board_stats is not None and session.sil is not None:
            board_stats.update(session.sil.stats().values)
    return trace, exp.evaluate(trace)


def label_of(target: Target) -> str | None:
    return target.label() if isinstance(target, SimSetup) else None


def write_csv(path: Path, trace: Trace) -> None:
    """One row per tick; positions in rad (joint frame), `*_counts` from the start position."""
    motors = trace.pwm.shape[1] if trace.pwm.ndim == 2 else 0
    head = ["t", "tick", "time_us", "q_r", "q_s", "v_s", "q", "u_o", "status", "fault"]
    head += [f"pwm{i + 1}" for i in range(motors)]
    head += ["q_r_counts", "q_counts", "error_counts"]
    if trace.q_true is not None:
        head.append("q_true")
    cols = [trace.t_s, trace.tick, trace.time_us, trace.q_r, trace.q_s, trace.v_s, trace.q,
            trace.u_o, trace.status, trace.fault]  # fmt: skip
    cols += [trace.pwm[:, i] for i in range(motors)]
    cols += [trace.counts(trace.q_r), trace.counts(trace.q), trace.error_counts]
    if trace.q_true is not None:
        cols.append(trace.q_true)
    ints = {"tick", "time_us", "status", "fault"} | {f"pwm{i + 1}" for i in range(motors)}
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for row in zip(*cols, strict=True):
            w.writerow([int(v) if h in ints else f"{float(v):.6g}" for h, v in zip(head, row,
                                                                                   strict=True)])


def _clean(value: Any) -> Any:
    """JSON without NaN/Infinity (not JSON): a time that never came is null."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    return value


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(_clean(data), indent=2) + "\n")


def single(target: Target, exp: Experiment, joint: str, out: Path, progress: Progress,
           changes: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """`aha bench EXPERIMENT`: files `<name>.csv`, `<name>.png`, `metrics.json`."""
    trace, result = run_experiment(target, exp, joint, changes)
    write_csv(out / f"{exp.name}.csv", trace)
    label = label_of(target)
    plots.plot_run(out / f"{exp.name}.png", trace, f"{exp.name} on {joint}", label)
    data = {"experiment": exp.name, "joint": joint, "settings": exp.settings,
            "config_changes": {**exp.config, **(changes or {})}, "simulated": label is not None,
            "plant": label, "metrics": result}  # fmt: skip
    write_json(out / "metrics.json", data)
    progress(f"{exp.name} on {joint}: " + summary_text(exp, result))
    return data


def compare(target: Target, exp: Experiment, joint: str, out: Path, progress: Progress,
            configs: list[str] | None = None) -> dict[str, Any]:  # fmt: skip
    """One experiment under several configurations: `<exp>_<config>.csv` each, one plot
    `compare_<exp>.png`, one `metrics.json` (or `compare_<exp>.json` via `name`)."""
    names = configs or list(CONFIGS)
    unknown = [n for n in names if n not in CONFIGS]
    if unknown:
        raise UsageError(f"unknown configuration {unknown[0]!r} (choose from {', '.join(CONFIGS)})")
    traces: dict[str, Trace] = {}
    rows: dict[str, Any] = {}
    for name in names:
        config_joint, changes = CONFIGS[name]
        j = config_joint or joint
        trace, result = run_experiment(target, exp, j, changes)
        traces[name] = trace
        rows[name] = {"joint": j, "changes": changes, "metrics": result}
        write_csv(out / f"{exp.name}_{name}.csv", trace)
        progress(f"compare {exp.name} / {name} ({j}): " + summary_text(exp, result))
    label = label_of(target)
    zoom = SQUARE_ZOOM_COUNTS if exp.name == "square" else None
    plots.plot_compare(out / f"compare_{exp.name}.png", traces,
                       f"{exp.name}: configurations compared", label, zoom)  # fmt: skip
    data = {"experiment": exp.name, "joint": joint, "settings": exp.settings,
            "experiment_config": exp.config, "simulated": label is not None, "plant": label,
            "configs": rows, "table": table(exp, rows)}  # fmt: skip
    write_json(out / f"compare_{exp.name}.json", data)
    return data


def summary_text(exp: Experiment, result: dict[str, Any]) -> str:
    return ", ".join(f"{k} {_fmt(result[k])}" for k in exp.summary_keys)


def table(exp: Experiment, rows: dict[str, Any]) -> str:
    """A Markdown table: one row per configuration, the experiment's summary columns."""
    keys = exp.summary_keys
    lines = ["| config | joint | " + " | ".join(keys) + " |", "|---" * (len(keys) + 2) + "|"]
    for name, row in rows.items():
        # Shaft columns exist only in simulation.
        values = " | ".join(_fmt(row["metrics"].get(k, "n/a")) for k in keys)
        lines.append(f"| {name} | {row['joint']} | {values} |")
    return "\n".join(lines)


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "never" if not math.isfinite(v) else f"{v:.3g}"
    return str(v)
