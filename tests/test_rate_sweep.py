"""`aha bench sweep --rates`: the experiments at each tick rate, with bus figures."""

from __future__ import annotations

import pytest
from aharobot.bench import rate_sweep, runner
from aharobot.bench import sweep as sw
from aharobot.errors import UsageError
from aharobot.sil.serve import tick_period_of
from aharobot.sim import family as fam


def test_rates_are_parsed_and_checked() -> None:
    assert rate_sweep.parse_rates("66.7,200") == [66.7, 200.0]
    for bad in ("", "fast", "0.5,200"):
        with pytest.raises(UsageError):
            rate_sweep.parse_rates(bad)


def test_each_rate_runs_at_its_tick_with_bus_figures(tmp_path) -> None:
    plants = fam.draw(1, 1)
    rates = [66.7, 200.0]
    short = sw.Durations(stair_dwell_s=0.5, square_cycles=1, repeat_n=2)
    data = rate_sweep.build(tmp_path, plants, rates, short, jobs=1, family="test",
                            command="test", joint=sw.JOINT,
                            progress=runner.Progress(False))  # fmt: skip
    slow, fast = (data["rows"][f"{r:g}"] for r in rates)
    for row in (slow, fast):
        assert row["stair_steps"] == sw.STAIR_STEPS
        assert row["overruns"] == 0
    # The same bus work per tick, three times as many ticks a second.
    ratio = tick_period_of(rates[0]) / tick_period_of(rates[1])
    assert fast["bus_load_mean_pct"] == pytest.approx(ratio * slow["bus_load_mean_pct"], rel=0.1)
    assert (tmp_path / "rates.md").read_text().count("| 200 | 5000 |") == 1
