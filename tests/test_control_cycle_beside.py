"""benchmarks/control_cycle.py's ``--beside`` figures: the wire's long periods while the loop ran
against the loop's, as fractions of their own periods, in a run and summed over runs."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import control_cycle  # noqa: E402


def _run(wire: tuple[int, int, int], beside: tuple[int, int, int], name: str = "1000x2") -> dict:
    n, o150, o300 = wire
    bn, b150, b300 = beside
    return {"name": name, "beside_wire": {"exo0": {"n": n, "over_150": o150, "over_300": o300}},
            "demo": {"beside": {"periods": {"n": bn, "over_150": b150, "over_300": b300}}}}


def lines_of(results: list[dict]) -> list[str]:
    pools = control_cycle.pooled_beside(results)
    return control_cycle.pooled_beside_table(pools).splitlines() if pools else []


def test_the_runs_are_summed_before_the_ratio_is_taken():
    # 30 of 60,000 and 10 of 60,000 on the wire (40 of 120,000) against 5 and 15 of 40,000 each (20 of
    # 80,000): (40 / 120,000) / (20 / 80,000) = 1.33; the mean of the two runs' ratios would be 2.0
    lines = lines_of([_run((60000, 30, 3), (40000, 5, 0)), _run((60000, 10, 0), (40000, 15, 2))])
    assert len(lines) == 1
    assert "> 150 % 40 of 120000 against 20 of 80000, ratio 1.33" in lines[0]
    assert "> 300 % 3 of 120000 against 2 of 80000, ratio 1.00" in lines[0]
    assert "over 2 runs" in lines[0]


def test_a_scenario_run_once_or_without_the_loop_is_not_pooled():
    once = _run((60000, 30, 3), (40000, 5, 0), name="500")
    without = _run((60000, 30, 3), (40000, 5, 0))
    without["demo"] = {"beside": None}
    no_log = _run((60000, 30, 3), (40000, 5, 0))
    del no_log["beside_wire"]   # the demo wrote no CAN log
    assert control_cycle.pooled_beside([once, without, no_log]) == []


def test_a_loop_without_long_periods_gives_an_infinite_ratio_not_an_error():
    lines = lines_of([_run((60000, 4, 0), (40000, 0, 0)), _run((60000, 2, 0), (40000, 0, 0))])
    assert "> 150 % 6 of 120000 against 0 of 80000, ratio inf" in lines[0]
    assert "> 300 % 0 of 120000 against 0 of 80000, ratio 0.00" in lines[0]


def _loop(n: int, o150: int, o300: int, outlasted) -> dict:
    return {"rate_hz": 1000.0, "policy": "SCHED_FIFO 60", "seconds": 45.0, "outlasted_walk_s": outlasted,
            "periods": {"n": n, "over_150": o150, "over_150_frac": o150 / n, "over_300": o300,
                        "over_300_frac": o300 / n, "max_ms": 3.2}}


def test_a_run_sets_the_wire_meanwhile_against_the_loop():
    wire = {"exo0": {"n": 45000, "over_150": 90, "over_150_frac": 0.002, "over_300": 9, "over_300_frac": 0.0002}}
    line = control_cycle.beside_line(_loop(45000, 60, 0, 0.0), wire)
    assert "[exo0] 90 / 9 of 45000, ratio 1.50 / inf" in line
    assert "past the walk" not in line and "did not finish" not in line


def test_a_loop_that_outlasted_the_walk_or_a_walk_that_did_not_finish_is_said():
    assert "ran 8.3 s past the walk's last stride" in control_cycle.beside_line(_loop(45000, 6, 0, 8.3), {})
    assert "the walk did not finish" in control_cycle.beside_line(_loop(45000, 6, 0, None), {})
