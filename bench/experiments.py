"""The bench experiments: reference generators (encoder counts from the start position,
one value per tick) and the metrics of each (counts unless a key says otherwise).

Error is reference minus measured (q_r - q): the profile q_s is the board's own
smoothing of the reference, so it is plotted but not what the joint is judged against.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from aharobot.units import RAD_PER_COUNT

from . import metrics
from .catalogue import CONFIGS, SQUARE_KP  # noqa: F401  (CONFIGS: re-exported)
from .session import Trace, counts_to_deg, counts_to_mm

COUNTS_PER_RAD = 1.0 / RAD_PER_COUNT
TICK_S = 0.015  # the firmware's default tick, the experiments' default sampling


@dataclass
class Experiment:
    name: str
    offsets: np.ndarray  # reference per tick, counts from the start position
    evaluate: Callable[[Trace], dict[str, Any]]
    summary_keys: tuple[str, ...]
    settings: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)  # JOINT_CONFIG changes for the run


def _bounds(durations: list[float], tick_s: float) -> list[int]:
    """Tick index of each piece's start, and the end: rounded on the cumulative time so
    that pieces of 2 s at 15 ms do not drift apart."""
    return [round(sum(durations[:k]) / tick_s) for k in range(len(durations) + 1)]


def _piecewise(pieces: list[tuple[float, float]], tick_s: float) -> tuple[np.ndarray, list[int]]:
    """(duration s, level counts) pieces, one sample per tick; and the piece boundaries."""
    b = _bounds([d for d, _ in pieces], tick_s)
    out = np.empty(b[-1])
    for k, (_, level) in enumerate(pieces):
        out[b[k] : b[k + 1]] = level
    return out, b


# -- step -----------------------------------------------------------------------------------
def step(size: float = 200.0, band: float = 2.0, lead_s: float = 0.5, hold_s: float = 3.0,
         tick_s: float = 0.015) -> Experiment:  # fmt: skip
    offsets, b = _piecewise([(lead_s, 0.0), (hold_s, size)], tick_s)

    def evaluate(tr: Trace) -> dict[str, Any]:
        t, y, e = tr.t_s, tr.counts(tr.q), tr.error_counts
        t0 = t[b[1]]
        after = t >= t0
        tail = t >= t[-1] - 0.3
        return {
            "step_counts": size,
            "band_counts": band,
            "rise_time_s": metrics.rise_time_s(t, y, 0.0, size, t0),
            "settling_time_s": metrics.settling_time_s(t, e, band, t0),
            "overshoot_counts": metrics.overshoot(y[after], 0.0, size),
            "steady_state_error_counts": float(np.mean(e[tail])),
            "iae_counts_s": metrics.iae(t[after], e[after]),
        }

    keys = ("rise_time_s", "settling_time_s", "overshoot_counts", "steady_state_error_counts",
            "iae_counts_s")  # fmt: skip
    return Experiment("step", offsets, evaluate, keys, {"size": size, "band": band})


# -- square ---------------------------------------------------------------------------------
def square(amplitude: float = 256.0, period_s: float = 4.0, cycles: int = 3, band: float = 2.0,
           kp_pwm_per_count: float | None = SQUARE_KP, lead_s: float = 0.5,
           tick_s: float = 0.015) -> Experiment:  # fmt: skip
    """The paper's square wave, at a high gain (the paper: backlash "under high-gain control
    can excite oscillations"; None keeps the joint's own kp). The limit cycle of a half
    period is the peak-to-peak of the measured position over its last 40 % (after the
    profile and the transient are over);
    the summary is the median over the half periods after the first (which starts at rest)."""
    half = period_s / 2
    pieces = [(lead_s, 0.0)]
    for _ in range(cycles):
        pieces += [(half, amplitude), (half, -amplitude)]
    offsets, b = _piecewise(pieces, tick_s)

    def evaluate(tr: Trace) -> dict[str, Any]:
        t, y, e = tr.t_s, tr.counts(tr.q), tr.error_counts
        halves = []
        for k in range(2 * cycles):
            lo, hi = b[k + 1], b[k + 2]
            target = amplitude if k % 2 == 0 else -amplitude
            prev = 0.0 if k == 0 else -target
            w = slice(lo, hi)
            late = slice(lo + round(0.6 * (hi - lo)), hi)
            settle = metrics.settling_time_s(t[w], e[w], band, t[lo])
            halves.append({
                "target_counts": target,
                "settling_time_s": settle,
                "overshoot_counts": metrics.overshoot(y[w], prev, target),
                "limit_cycle_pp_counts": metrics.peak_to_peak(y[late]),
            })  # fmt: skip
        later = halves[1:] or halves
        return {
            "amplitude_counts": amplitude,
            "band_counts": band,
            "halves": halves,
            "limit_cycle_pp_counts": float(np.median([h["limit_cycle_pp_counts"] for h in later])),
            "limit_cycle_pp_max_counts": max(h["limit_cycle_pp_counts"] for h in later),
            "overshoot_max_counts": max(h["overshoot_counts"] for h in halves),
            "settling_time_median_s": float(np.median([h["settling_time_s"] for h in later])),
            **truth(tr, offsets, skip=1),
        }

    keys = ("limit_cycle_pp_counts", "overshoot_max_counts", "settling_time_median_s",
            "steady_error_max_counts", "stuck", "shaft_limit_cycle_pp_counts",
            "shaft_steady_error_max_counts")  # fmt: skip
    config = {} if kp_pwm_per_count is None else {"kp": kp_pwm_per_count * COUNTS_PER_RAD}
    settings = {"amplitude": amplitude, "period_s": period_s, "cycles": cycles,
                "kp_pwm_per_count": kp_pwm_per_count}  # fmt: skip
    return Experiment("square", offsets, evaluate, keys, settings, config)


# -- stair ----------------------------------------------------------------------------------
def stair(step_counts: float = 2.0, up: int = 4, down: int = 4, dwell_s: float = 2.0,
          tolerance: float = 1.0, lead_s: float = 1.0,
          tick_s: float = 0.015) -> Experiment:  # fmt: skip
    """Steps of `step_counts`, `up` then `down`. A step is tracked when the joint gets within
    +-tolerance of its target and stays there to the end of the step; its time is when
    it got there for good."""
    levels = [step_counts * (k + 1) for k in range(up)]
    levels += [levels[-1] - step_counts * (k + 1) for k in range(down)] if up else []
    offsets, b = _piecewise([(lead_s, 0.0)] + [(dwell_s, v) for v in levels], tick_s)

    def evaluate(tr: Trace) -> dict[str, Any]:
        t, e = tr.t_s, tr.error_counts
        steps = []
        for k, target in enumerate(levels):
            w = slice(b[k + 1], b[k + 2])
            settle = metrics.settling_time_s(t[w], e[w], tolerance, t[b[k + 1]])
            steps.append({
                "target_counts": target,
                "tracked": bool(np.isfinite(settle)),
                "time_s": settle,
                "end_error_counts": float(e[w][-1]),
            })  # fmt: skip
        tracked = sum(s["tracked"] for s in steps)
        return {
            "step_counts": step_counts,
            "tolerance_counts": tolerance,
            "steps": steps,
            "tracked": tracked,
            "tracked_fraction": tracked / len(steps),
            "mean_abs_end_error_counts": float(
                np.mean([abs(s["end_error_counts"]) for s in steps])
            ),
            **truth(tr, offsets, skip=0),
        }

    keys = ("tracked", "mean_abs_end_error_counts", "stuck", "shaft_within",
            "shaft_steady_error_max_counts")
    settings = {"step_counts": step_counts, "up": up, "down": down, "dwell_s": dwell_s}
    return Experiment("stair", offsets, evaluate, keys, settings)


# -- sine -----------------------------------------------------------------------------------
def sine(amplitude: float = 100.0, period_s: float = 2.0, cycles: int = 3, lead_s: float = 0.5,
         tick_s: float = 0.015) -> Experiment:  # fmt: skip
    """Tracking error over the cycles after the first (the first includes the start-up)."""
    lead, n = _bounds([lead_s, cycles * period_s], tick_s)[1:]
    wave = amplitude * np.sin(2 * np.pi * np.arange(n - lead) * tick_s / period_s)
    offsets = np.concatenate([np.zeros(lead), wave])
    first = lead + (round(period_s / tick_s) if cycles > 1 else 0)

    def evaluate(tr: Trace) -> dict[str, Any]:
        e = tr.error_counts
        w = slice(first, None)
        return {
            "amplitude_counts": amplitude,
            "rms_error_counts": float(np.sqrt(np.mean(e[w] ** 2))),
            "max_error_counts": float(np.max(np.abs(e[w]))),
        }

    return Experiment("sine", offsets, evaluate, ("rms_error_counts", "max_error_counts"),
                      {"amplitude": amplitude, "period_s": period_s, "cycles": cycles})  # fmt: skip


# -- repeat ---------------------------------------------------------------------------------
def repeat(n: int = 15, offset_counts: float = -200.0, away_s: float = 1.0, hold_s: float = 1.5,
           sample_s: float = 0.15, radius_mm: float = 750.0,
           tick_s: float = 0.015) -> Experiment:  # fmt: skip
    """N approaches to the start position, each from `offset_counts` away (always the same
    side: unidirectional); the position of an approach is the mean over the last
    `sample_s` of its hold. 3-sigma is three sample standard deviations; the paper's
    "repeatability" of 0.72 mm is the +-3-sigma spread (6 sigma, 6 x 0.12 mm)."""
    pieces = []
    for _ in range(n):
        pieces += [(away_s, offset_counts), (hold_s, 0.0)]
    offsets, b = _piecewise(pieces, tick_s)
    sample = max(1, round(sample_s / tick_s))

    def positions(tr: Trace, q: np.ndarray) -> np.ndarray:
        y = tr.counts(q)
        return np.array([float(np.mean(y[b[2 * k + 2] - sample : b[2 * k + 2]])) for k in range(n)])

    def stats(x: np.ndarray, cpr: float) -> dict[str, Any]:
        std = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
        out: dict[str, Any] = {}
        for unit, f in (("counts", lambda c: c), ("deg", lambda c: counts_to_deg(c, cpr)),
                        ("mm", lambda c: counts_to_mm(c, cpr, radius_mm))):  # fmt: skip
            out[f"mean_{unit}"] = float(f(np.mean(x)))
            out[f"std_{unit}"] = float(f(std))
            out[f"three_sigma_{unit}"] = float(f(3 * std))
            out[f"spread_6sigma_{unit}"] = float(f(6 * std))
        return out

    def evaluate(tr: Trace) -> dict[str, Any]:
        x = positions(tr, tr.q)
        out: dict[str, Any] = {"n": n, "offset_counts": offset_counts, "radius_mm": radius_mm,
                               "positions_counts": x.tolist()}  # fmt: skip
        out.update(stats(x, tr.counts_per_rad))
        if tr.q_true is not None:  # the simulated shaft: what a dial indicator would see
            xt = positions(tr, tr.q_true)
            out["shaft"] = {"positions_counts": xt.tolist(), **stats(xt, tr.counts_per_rad)}
        return out

    keys = ("mean_counts", "std_counts", "three_sigma_counts", "three_sigma_deg", "three_sigma_mm")
    return Experiment("repeat", offsets, evaluate, keys,
                      {"n": n, "offset_counts": offset_counts, "radius_mm": radius_mm})  # fmt: skip


# In the order of catalogue.EXPERIMENT_NAMES; CONFIGS (re-exported) are in the catalogue.
EXPERIMENTS: dict[str, Callable[..., Experiment]] = {
    "step": step, "square": square, "stair": stair, "sine": sine, "repeat": repeat,
}  # fmt: skip


# -- truthful plateau metrics (the sweep's): the shaft beside the firmware's reading ---------
STUCK_MOTION_COUNTS = 0.25  # less shaft motion than this over a late window: not moving
STEADY_TAIL_S = 0.3  # the steady error is the mean error over a plateau's last 0.3 s


def truth(tr: Trace, offsets: np.ndarray, skip: int) -> dict[str, Any]:
    """What a stair or square run did beyond the firmware's own reading, over its plateaus
    after the first `skip`: the largest steady error and how many plateaus ended stuck
    (still, off target: a stuck joint must not score as good), and in simulation the same
    on the simulated shaft, its limit cycle, and how many plateaus the shaft ended within
    tolerance."""
    found = plateau_metrics(tr, offsets)
    firmware = found["firmware"][skip:] or found["firmware"]
    out: dict[str, Any] = {
        "steady_error_max_counts": max(abs(r["steady_error_counts"]) for r in firmware),
        "stuck": sum(r["stuck"] for r in firmware),
    }
    if "shaft" in found:
        shaft = found["shaft"][skip:] or found["shaft"]
        out["shaft_within"] = sum(r["within"] for r in shaft)
        out["shaft_steady_error_max_counts"] = max(abs(r["steady_error_counts"]) for r in shaft)
        out["shaft_limit_cycle_pp_counts"] = float(
            np.median([r["limit_cycle_pp_counts"] for r in shaft])
        )
    return out


def plateau_metrics(tr: Trace, offsets: np.ndarray, tolerance: float = 1.0,
                    late_fraction: float = 0.4) -> dict[str, list[dict[str, Any]]]:  # fmt: skip
    """Per plateau of a piecewise-constant reference (a stair step, a square half; the lead
    at the start left out), measured on the firmware's reading `q` ("firmware") and, in
    simulation, on the simulated shaft ("shaft"). The firmware's q is what the bench's
    own metrics use; it can sit within a count while the shaft does not (q averages the
    servos' encoders) and it can hold still with the joint off target.

    Each plateau: its target, the steady error at its end, `within` (|steady error| <=
    tolerance), `tracked` (within tolerance to the end, as the bench's stair), the limit
    cycle (peak-to-peak over the last `late_fraction`) and `stuck` (over that window no
    motion while the error stays beyond tolerance)."""
    pieces = metrics.plateaus(offsets)[1:]
    tail = max(1, round(STEADY_TAIL_S / tr.tick_s))
    measures = {"firmware": tr.q}
    if tr.q_true is not None:
        measures["shaft"] = tr.q_true
    out: dict[str, list[dict[str, Any]]] = {}
    for name, q in measures.items():
        y, e = tr.counts(q), (tr.q_r - q) * tr.counts_per_rad
        t = tr.t_s
        rows = []
        for lo, hi, level in pieces:
            late = slice(hi - max(1, round(late_fraction * (hi - lo))), hi)
            steady = metrics.steady_error(e[lo:hi], tail)
            settle = metrics.settling_time_s(t[lo:hi], e[lo:hi], tolerance, t[lo])
            rows.append({
                "target_counts": level,
                "steady_error_counts": steady,
                "within": abs(steady) <= tolerance,
                "tracked": bool(np.isfinite(settle)),
                "limit_cycle_pp_counts": metrics.peak_to_peak(y[late]),
                "stuck": metrics.stuck(y[late], e[late], tolerance, STUCK_MOTION_COUNTS),
            })  # fmt: skip
        out[name] = rows
    return out
