"""benchmarks/control_cycle.py's weight of a ratio verdict (``excess_p``): how likely the wire's long
periods are if its true rate is just at the target (2 x the baseline's). Checked against closed
forms and against simulated walks of two Poisson processes, not against its own formula."""
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import control_cycle  # noqa: E402


def test_closed_forms():
    # equal lengths, 4 long periods against none: each of the 4 falls on the wire with p 2/3
    assert abs(control_cycle.excess_p(4, 30000, 0, 30000) - (2 / 3) ** 4) < 1e-12
    # 2 against 1, equal lengths: P(X >= 2), X ~ Bin(3, 2/3) = 3 (2/3)^2 (1/3) + (2/3)^3 = 20/27
    assert abs(control_cycle.excess_p(2, 1000, 1, 1000) - 20 / 27) < 1e-12
    # none on the wire weighs nothing against the target, whatever the baseline
    assert control_cycle.excess_p(0, 1000, 0, 1000) == 1.0
    assert control_cycle.excess_p(0, 1000, 9, 1000) == 1.0
    # a baseline twice as long halves its weight: 1 against 0 with base_n = 2 n gives p0 = 1/2
    assert abs(control_cycle.excess_p(1, 1000, 0, 2000) - 0.5) < 1e-12
    # no baseline measured: no weight at all, not a verdict
    assert math.isnan(control_cycle.excess_p(3, 1000, 0, 0))


def test_a_wire_at_the_target_is_seldom_called_over_it_and_one_far_over_it_is():
    rng = np.random.default_rng(12)
    n = base_n = 20000
    base_rate = 2.5e-4   # 5 long periods expected in the baseline's walk

    def rejected(wire_factor: float, walks: int = 2000) -> float:
        wire = rng.poisson(wire_factor * base_rate * n, walks)
        base = rng.poisson(base_rate * base_n, walks)
        return np.mean([control_cycle.excess_p(int(a), n, int(b), base_n) < 0.05 for a, b in zip(wire, base)])

    assert rejected(2.0) <= 0.05     # the exact conditional test keeps its size
    assert rejected(1.0) <= 0.01     # a wire as good as the baseline almost never
    assert rejected(8.0) >= 0.9      # as far over it as 1000 Hz on two buses has been (6-8 x)


def walk(name, count, base_count, n=30000):
    """A judged run of scenario ``name`` (the freeze kind: only its SYNC targets) with ``count``
    periods over 150 % of ``n`` against its baseline's ``base_count`` of ``n``; none over 300 %."""
    periods = lambda c: {"under_80": 0, "over_150": c, "over_150_frac": c / n, "over_300": 0,
                         "over_300_frac": 0.0, "n": n}
    r = {"name": name, "freeze": True, "wire": {"sync": {"exo": periods(count)}},
         "baseline": {"periods": periods(base_count)}}
    r["targets"] = control_cycle.judge(r)
    return r


def test_runs_of_a_scenario_are_judged_on_their_sums_and_a_single_run_on_its_own():
    # 1 against 0 fails the first run, 1 against 3 passes the second: together 2 against 3 pass
    runs = [walk("500", 1, 0), walk("500", 1, 3)]
    assert {t["target"]: t["ok"] for t in runs[0]["targets"]}["SYNC periods > 150 %"] is False
    (p150, p300) = control_cycle.pooled(runs)
    assert (p150["target"], p150["runs"], p150["count"], p150["n"], p150["baseline_count"]) == \
        ("SYNC periods > 150 %", 2, 2, 60000, 3)
    assert abs(p150["ratio"] - 2 / 3) < 1e-12 and p150["ok"] and p300["ok"]
    # the sums' weight is the same test on the sums: 2 against 3, equal lengths
    assert p150["excess_p"] == control_cycle.excess_p(2, 60000, 3, 60000)
    assert control_cycle.verdict(runs, control_cycle.pooled(runs))
    # 4 against 0 in one run and 0 against 0 in the other: the sums fail, with (2/3)^4's weight
    runs = [walk("500", 4, 0), walk("500", 0, 0)]
    pools = control_cycle.pooled(runs)
    assert not pools[0]["ok"] and abs(pools[0]["excess_p"] - (2 / 3) ** 4) < 1e-12
    assert not control_cycle.verdict(runs, pools)
    # a scenario run once keeps its own verdict beside pooled ones
    runs = [walk("500", 1, 0), walk("500", 1, 3), walk("load", 2, 0)]
    pools = control_cycle.pooled(runs)
    assert {p["scenario"] for p in pools} == {"500"}
    assert not control_cycle.verdict(runs, pools)
    assert "2 of 60000 against 3 of 60000 over 2 runs" in control_cycle.pooled_table(pools)
