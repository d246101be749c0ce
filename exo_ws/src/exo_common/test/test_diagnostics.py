"""The /diagnostics counting rules shared by the nodes (exo_common.diagnostics)."""
from exo_common import diagnostics


def test_lost_counts_frames_that_stay_missing_not_late_ones():
    lost = diagnostics.Lost()
    # (frames due so far - frames received) at successive reports, and the loss each should report
    readings = [(0, 0),
                (25, 0),    # a catch-up burst of 25 SYNCs whose answers are still in flight ...
                (0, 0),     # ... arrived by the next report: nothing lost
                (40, 0),    # 40 frames missing ...
                (41, 40),   # ... still missing one report later (+1 in flight): 40 lost
                (40, 0),
                (140, 0),   # 100 more, reported at the next call
                (140, 100)]
    assert [lost("m", due) for due, _ in readings] == [want for _, want in readings]
    assert lost("other", 7) == 0   # per name; the first reading is the baseline
