"""The SYNC schedule (sync_cycle.SyncSchedule): periodic on the grid, late cycles skipped, never a
burst -- simulated against random host lateness, judged on the resulting send times alone."""
import numpy as np
import pytest

from exo_can_driver.sync_cycle import LATE_TOLERANCE, MIN_SPACING, SKIP_CAUSES, SyncSchedule, late_start_cause

P = 0.002


def run(lateness):
    """Drive a schedule with a host that wakes ``lateness[i]`` s after the time it asked for;
    returns the SYNC send times and the schedule."""
    sched, sent = SyncSchedule(P, 0.0), []
    for late in lateness:
        now = sched.wake_at() + late
        if sched.late(now):
            sched.skip(now)
            continue
        sched.sent(now)
        sent.append(now)
    return np.array(sent), sched


@pytest.mark.parametrize("seed", range(5))
def test_no_two_syncs_closer_than_min_spacing_whatever_the_stalls(seed):
    rng = np.random.default_rng(seed)
    # mostly small jitter, now and then a stall of up to 20 periods
    lateness = np.where(rng.random(20000) < 0.02, rng.uniform(0, 20 * P, 20000), rng.exponential(0.05 * P, 20000))
    t, sched = run(lateness)
    d = np.diff(t)
    assert d.min() >= MIN_SPACING * P - 1e-12
    # each SYNC within the tolerance of a grid point: absolute deadlines, no drift
    phase = (t / P) - np.round(t / P)
    assert np.all(phase >= -1e-9) and np.all(phase <= LATE_TOLERANCE + 1e-9)
    # every grid point up to the end is either a SYNC or counted as skipped
    assert len(t) + sched.skipped == pytest.approx(round(t[-1] / P) + 1, abs=1)


def test_on_time_host_sends_every_period():
    t, sched = run(np.zeros(1000))
    assert sched.skipped == 0 and np.allclose(np.diff(t), P)


def test_a_stall_is_one_long_period_not_a_burst():
    lateness = np.zeros(100)
    lateness[50] = 7.5 * P          # the host stalls 7.5 periods
    t, sched = run(lateness)
    d = np.diff(t) / P
    assert sched.skipped == 8 and d.max() == pytest.approx(9.0) and d.min() == pytest.approx(1.0)


def test_late_within_tolerance_delays_the_next_instead_of_skipping_it():
    lateness = np.zeros(10)
    lateness[3] = 0.15 * P          # within the tolerance: sent, the next one still on its grid point
    t, sched = run(lateness)
    assert sched.skipped == 0 and np.diff(t).min() >= MIN_SPACING * P - 1e-12


def test_a_late_start_is_put_down_to_what_ran_past_its_due_time():
    due = 10.0
    assert late_start_cause(cycle_end=10.2, idle_end=10.3, due=due) == "cycle"     # the work ran past it
    assert late_start_cause(cycle_end=9.6, idle_end=10.1, due=due) == "serving"    # then the idle part
    assert late_start_cause(cycle_end=9.6, idle_end=9.7, due=due) == "wakeup"      # neither: the sleep
    assert late_start_cause(cycle_end=float("-inf"), idle_end=9.0, due=due) == "wakeup"   # the first cycle
    assert set(SKIP_CAUSES) == {"cycle", "serving", "wakeup"}
