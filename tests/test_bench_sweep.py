"""The sweep's truthful metrics (steady error, stuck, the shaft beside the firmware's
reading) on constructed traces, and a tiny sweep end to end through the SIL firmware."""

from __future__ import annotations

import json

import numpy as np
import pytest
from aharobot.bench import catalogue, metrics, sweep
from aharobot.bench import experiments as ex
from aharobot.bench.session import Trace
from aharobot.sim import family as fam
from conftest import need_sil_library

CPR = ex.COUNTS_PER_RAD
TICK_S = 0.015


def trace_of(reference: np.ndarray, measured: np.ndarray, shaft: np.ndarray) -> Trace:
    """A Trace from counts: reference, firmware reading and shaft, one sample per tick."""
    n = reference.size
    zeros = np.zeros(n)
    return Trace(joint="elbow", counts_per_rad=CPR, tick=np.arange(n), time_us=np.arange(n),
                 q_r=reference / CPR, q_s=reference / CPR, v_s=zeros, q=measured / CPR,
                 u_o=zeros, status=zeros, fault=zeros, pwm=np.zeros((n, 4)),
                 q_true=shaft / CPR, tick_s=TICK_S)  # fmt: skip


def plateau(level: float, ticks: int = 100, lead: int = 20) -> np.ndarray:
    return np.concatenate([np.zeros(lead), np.full(ticks, level)])


def test_plateaus_split_a_piecewise_constant_reference() -> None:
    ref = np.array([0, 0, 2, 2, 2, 4, 0.0])
    assert metrics.plateaus(ref) == [(0, 2, 0.0), (2, 5, 2.0), (5, 6, 4.0), (6, 7, 0.0)]
    assert metrics.plateaus(np.array([])) == []


def test_the_steady_error_is_the_mean_over_the_tail() -> None:
    e = np.concatenate([np.full(50, 5.0), np.full(10, 1.0), np.full(10, 2.0)])
    assert metrics.steady_error(e, 20) == pytest.approx(1.5)
    assert metrics.steady_error(e, 1000) == pytest.approx(np.mean(e))


def test_a_joint_stopped_off_target_is_stuck_with_no_limit_cycle() -> None:
    """The no-dither square's "0 counts": a joint at rest 1.5 counts short of its target."""
    ref = plateau(256.0)
    shaft = np.concatenate([np.zeros(20), np.linspace(0, 254.5, 30), np.full(70, 254.5)])
    per = ex.plateau_metrics(trace_of(ref, np.round(shaft), shaft), ref)
    (half,) = per["shaft"]
    assert half["stuck"] and not half["within"]
    assert half["limit_cycle_pp_counts"] == 0.0
    assert half["steady_error_counts"] == pytest.approx(1.5)
    assert per["firmware"][0]["steady_error_counts"] == pytest.approx(2.0)  # 254.5 rounds to 254


def test_a_joint_on_target_or_still_moving_is_not_stuck() -> None:
    ref = plateau(2.0)
    on_target = np.concatenate([np.zeros(20), np.full(100, 1.6)])
    creeping = np.concatenate([np.zeros(20), np.linspace(-3.0, 0.0, 100)])
    for shaft in (on_target, creeping):
        (step,) = ex.plateau_metrics(trace_of(ref, shaft, shaft), ref)["shaft"]
        assert not step["stuck"]
    (step,) = ex.plateau_metrics(trace_of(ref, on_target, on_target), ref)["shaft"]
    assert step["within"] and step["tracked"]


def test_the_shaft_can_miss_where_the_firmware_reading_is_within_a_count() -> None:
    """q is the mean of the encoders: within a count while the shaft sits 1.4 away."""
    ref = plateau(4.0)
    shaft = np.concatenate([np.zeros(20), np.full(100, 2.6)])
    firmware = np.concatenate([np.zeros(20), np.full(100, 3.0)])
    per = ex.plateau_metrics(trace_of(ref, firmware, shaft), ref)
    assert per["firmware"][0]["within"] and not per["shaft"][0]["within"]


def _stair_runs(within: int, steps: int = sweep.STAIR_STEPS) -> dict:
    return {"stair": {"shaft_within": within, "steps": steps}}


def test_the_stair_claims_count_the_shaft_steps() -> None:
    assert sweep.claims_of(_stair_runs(8)) == {"stair_8of8": True, "stair_le2of8": False}
    assert sweep.claims_of(_stair_runs(7)) == {"stair_8of8": False, "stair_le2of8": False}
    assert sweep.claims_of(_stair_runs(sweep.STAIR_FEW_STEPS))["stair_le2of8"]


def _halves(pp: float, steady: float, stuck: bool = False) -> list[dict]:
    half = {"limit_cycle_pp_counts": pp, "steady_error_counts": steady, "stuck": stuck}
    first = {"limit_cycle_pp_counts": 50.0, "steady_error_counts": 9.0, "stuck": False}
    return [first, half, half]


@pytest.mark.parametrize(
    ("pp", "steady", "stuck", "passes"),
    [(0.5, 0.5, False, True), (1.5, 0.2, False, False), (0.0, -1.5, True, False),
     (0.0, 0.5, True, False)],
)  # fmt: skip
def test_a_square_passes_on_a_small_cycle_and_a_small_steady_error_only(
    pp: float, steady: float, stuck: bool, passes: bool
) -> None:
    halves = _halves(pp, steady, stuck)
    summary = sweep.square_summary({"shaft": halves}, {"limit_cycle_pp_counts": 0.0})
    assert summary["pass"] is passes  # the first half (from rest) does not count


def test_fractions_and_correlations_over_plants() -> None:
    plants = [sweep.fam.default_plant(f"p{k}") for k in range(3)]
    plants[2] = sweep.fam.FamilyPlant("p2", **{**plants[2].figures(), "friction_scale": 1.9})
    results = {p.name: {"paper": {"claims": {"stair_8of8": p.friction_scale < 1.5}}}
               for p in plants}  # fmt: skip
    assert sweep.fractions(results, ["paper"]) == {"paper": {"stair_8of8": pytest.approx(2 / 3)}}
    r = sweep.correlations(plants, results, ["paper"])["paper"]["stair_8of8"]
    assert r["friction_scale"] == pytest.approx(-1.0)
    assert r["backlash_deg"] is None  # constant over these plants


def test_configurations_come_from_the_built_ins_and_a_file(tmp_path) -> None:
    path = tmp_path / "configs.toml"
    path.write_text("[strong_dither]\nu_s = 90\n")
    chosen = sweep.load_configs("paper,strong_dither", str(path))
    assert chosen == {"paper": sweep.CONFIGS["paper"], "strong_dither": {"u_s": 90}}
    with pytest.raises(sweep.UsageError, match="unknown configuration 'fast'"):
        sweep.load_configs("fast", None)
    # Calibrating every plant takes ~15 s a plant: only when named.
    assert catalogue.CALIBRATED not in sweep.load_configs("", None)
    assert list(sweep.load_configs("default,calibrated", None)) == ["default", "calibrated"]


def test_aha_bench_sweep_parses_and_checks_its_options() -> None:
    from aharobot.cli.main import build_parser
    from aharobot.errors import UsageError

    a = build_parser().parse_args(["bench", "sweep", "--out", "x", "--n", "4"])
    assert a.experiment_command == "sweep" and a.n == 4 and a.configs == ""
    assert a.target_fraction == 0.95
    with pytest.raises(UsageError, match="--n: must be in"):
        build_parser().parse_args(["bench", "sweep", "--out", "x", "--n", "0"])


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--experiments", "stair,ramp"], "unknown experiment 'ramp'"),
     (["--configs", "fast"], "unknown configuration 'fast'"),
     (["--n", "0"], "--n: must be in [1, 10000]")],
)  # fmt: skip
def test_bad_sweeps_are_one_line_errors(capsys, tmp_path, argv, message) -> None:
    assert sweep.main(["--out", str(tmp_path), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_tiny_sweep_writes_the_table_the_json_and_the_heat_maps(capsys, tmp_path) -> None:
    need_sil_library()
    argv = ["--out", str(tmp_path), "--n", "2", "--configs", "paper", "--experiments",
            "stair,square_kp20", "--stair-dwell", "0.6", "--square-cycles", "1", "--jobs", "2",
            "--quiet"]  # fmt: skip
    assert sweep.main(argv) == 0
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert [p["name"] for p in data["plants"]] == ["p00", "p01"]
    for per in data["results"].values():
        runs = per["paper"]
        assert runs["stair"]["steps"] == sweep.STAIR_STEPS
        assert set(runs["claims"]) == {"stair_8of8", "stair_le2of8", "square_kp20"}
    assert set(data["fractions"]["paper"]) == {"stair_8of8", "stair_le2of8", "square_kp20"}
    table = (tmp_path / "sweep.md").read_text()
    assert "| paper |" in table and "Targets" in table
    for claim in ("stair_8of8", "square_kp20"):
        assert (tmp_path / f"heatmap_{claim}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "heatmap_square_default.png").exists()
    assert "| paper |" in capsys.readouterr().out


def test_the_bench_verdict_on_q_is_set_against_the_shaft() -> None:
    """A stuck square scores a 0-count cycle on q (the bench passes it); the shaft fails."""
    stuck = {"bench_limit_cycle_pp_counts": 0.0}
    stair = {"bench_tracked": 8, "steps": 8}
    results = {"p0": {"paper": {"stair": stair, "square_kp20": stuck,
                                "claims": {"stair_8of8": True, "square_kp20": False}}}}  # fmt: skip
    n = sweep.bench_disagreements(results, ["paper"])["paper"]
    assert n["square_kp20"] == {"bench_pass_shaft_fail": 1, "bench_fail_shaft_pass": 0}
    assert n["stair_8of8"] == {"bench_pass_shaft_fail": 0, "bench_fail_shaft_pass": 0}
    assert "square_default" not in n


# Noisy, high-friction plants of a family drawn apart from the report's (n 48, seed 2026:
# p45 friction x1.76, noise 0.78 counts; p06 x1.66, 0.92). With the level's decisions on
# the raw sample the noise bled the adapting dither at rest; the next half crept into its
# last count and the square failed on both.
NOISY_PLANTS = tuple(fam.draw(48, 2026)[k] for k in (45, 6))


@pytest.mark.parametrize("plant", NOISY_PLANTS, ids=lambda p: p.name)
def test_a_noisy_plant_holds_its_square_within_a_count_and_tracks_the_stair(plant) -> None:
    need_sil_library()
    square = sweep.run_task(sweep.Task(plant, "default", {}, "square_default", sweep.Durations()))
    assert square["shaft_limit_cycle_pp_max_counts"] <= sweep.TOLERANCE_COUNTS
    assert square["pass"]
    stair = sweep.run_task(sweep.Task(plant, "default", {}, "stair", sweep.Durations()))
    assert stair["shaft_within"] == sweep.STAIR_STEPS


# Noisy plants of the same draws where the square failed at the default gains until a
# joint at rest at its command held with the plain slope (firmware/lib/control/README.md):
# 2026 p04 friction x0.79, noise 1.00 counts and 123 p11 x0.70, 0.81 (the near slope's
# noise jostled the shaft about a count), 2026 p28 x1.44, 0.97 (stopped 0.9 count short and
# kicked the rest of the way by a noise peak late in the half).
HELD_PLANTS = (fam.draw(48, 2026)[4], fam.draw(48, 2026)[28], fam.draw(48, 123)[11])


@pytest.mark.parametrize("plant", HELD_PLANTS, ids=("2026_p04", "2026_p28", "123_p11"))
def test_a_noisy_plant_at_rest_holds_its_square_within_a_count(plant) -> None:
    need_sil_library()
    square = sweep.run_task(sweep.Task(plant, "default", {}, "square_default", sweep.Durations()))
    assert square["shaft_limit_cycle_pp_max_counts"] <= sweep.TOLERANCE_COUNTS
    assert square["pass"]


def test_without_dither_the_papers_law_tracks_few_stair_steps_even_on_low_friction() -> None:
    """The claim "stairs only with dither" is the paper's law's: on a low-friction plant
    (friction x0.74) the firmware's near-target slope alone (60 PWM at 2 counts) moves the
    joint a step, its one slope of 10 PWM/count does not."""
    need_sil_library()
    plant = fam.draw(48, 2026)[27]
    runs = {name: sweep.run_task(sweep.Task(plant, name, sweep.CONFIGS[name], "stair",
                                            sweep.Durations()))
            for name in ("no_dither", "default_no_dither")}  # fmt: skip
    assert runs["no_dither"]["shaft_within"] <= sweep.STAIR_FEW_STEPS
    assert runs["default_no_dither"]["shaft_within"] > sweep.STAIR_FEW_STEPS
