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
