"""The bus cycle with an update attached (read -> update -> write in the cycle thread), against the
emulated modules on python-can's virtual bus; judged on the CAN log, decoded here by COB-ID alone."""
import bisect
import math
import time

import numpy as np
import pytest

from exo_can_driver import cia402, driver


def enabled(drv):
    drv.init()
    drv.enable()
    assert all(s.cia402 == cia402.ENABLED for s in drv.state.values())


def frames(log_path):
    """(time s, COB-ID, data) of every frame of a candump log, in file order."""
    out = []
    for line in open(log_path):
        stamp, _, frame, *_ = line.split()
        ident, data = frame.split("#")
        out.append((float(stamp[1:-1]), int(ident, 16), bytes.fromhex(data)))
    return out


@pytest.mark.inline
@pytest.mark.can_log(".log")
def test_update_sees_this_syncs_feedback_and_its_commands_go_out_before_the_next_sync(rig, tmp_path):
    drv, emu = rig
    seen = []

    def update(fb):
        # what the update got: the SYNC count and whether every module's TPDO1 of it was in
        seen.append((fb.cycle, bool(fb.fresh.all())))
        return np.zeros(4), np.full(4, 1.5)   # 1.5 N m on every module, in the driver's order

    drv.update = update
    enabled(drv)
    time.sleep(1.0)
    stopped = time.time()
    drv.close()   # the orderly stop's cycles (zero torque to disabled modules) come after ``stopped``
    # after the boot and the CiA 402 walk: every module's TPDO1 of the SYNC in most cycles (the
    # rest missed the read window: this VM's thread wake-ups; 0.89-1.0 measured)
    steady = [f for _, f in seen[-300:]]
    assert len(seen) > 300 and np.mean(steady) > 0.8, (np.mean(steady), seen[-5:])
    log = frames(next(tmp_path.glob("bus*")))
    ids = [m.node_id for m in drv.cfg.modules]
    cycles, cur = [], None
    for t, cob, data in log:
        if t > stopped:
            break
        if cob == 0x080:
            if cur is not None:
                cycles.append(cur)
            cur = []
        elif cur is not None and cob in [0x180 + i for i in ids] + [0x200 + i for i in ids]:
            cur.append((cob, data))
    in_order = [c for c in cycles if [cob for cob, _ in c] == [0x180 + i for i in ids] + [0x200 + i for i in ids]]
    assert len(in_order) > 0.9 * len(cycles), (len(in_order), len(cycles), cycles[-3:])
    # the RPDO1s carry the update's torque (0x6071 in per mille of the rated torque, bytes 2-3)
    torque = [int.from_bytes(d[2:4], "little", signed=True) for c in in_order[-50:] for cob, d in c if cob >= 0x200]
    rated = {m.node_id: m.scaling.rated_torque_Nm for m in drv.cfg.modules}
    assert sorted(set(torque)) == sorted({round(1000 * 1.5 / r) for r in rated.values()})


def test_a_failing_update_sends_zero_torque_and_the_cycle_goes_on(rig):
    drv, emu = rig
    calls = []

    def update(fb):
        calls.append(fb.cycle)
        if len(calls) > 50:
            raise ZeroDivisionError("controller bug")
        return np.zeros(4), np.full(4, 20.0)

    drv.update = update
    enabled(drv)
    time.sleep(0.5)
    n = drv.syncs
    time.sleep(0.3)
    assert drv.syncs > n + 50 and drv.update_errors > 50
    assert all(abs(v["torque_Nm"]) < 2.0 for v in emu.snapshot().values()), emu.snapshot()
    assert drv.expired_cycles > 0


def test_sync_on_the_wire_is_never_closer_than_0_8_periods(rig):
    drv, emu = rig
    enabled(drv)
    time.sleep(1.0)
    t = np.array(list(drv.sync_times))
    assert t.size > 300 and np.diff(t).min() >= 0.8 * drv.cfg.sync_period_s - 1e-6
    timing = drv.cycle_timing()
    assert math.isfinite(timing["read_p50_ms"]) and timing["missed"] >= 0


def test_the_cycle_figures_are_the_last_cycles_and_their_statistics_are_the_callers(rig):
    """/diagnostics takes the raw windows out of the cycle's process (cycle_samples) and computes
    the percentiles itself (cycle_timing_of): each window must be the newest cycles in order, and
    the figures those of np.percentile over them."""
    drv, emu = rig
    enabled(drv)
    time.sleep(0.5)
    drv.stop_cycle()   # the windows hold still for the comparison
    s = drv.cycle_samples(last=100)
    for key, q in [("sync_times", drv.sync_times), ("sync_to_rpdo", drv.write_delays),
                   *((k, drv.phases[k]) for k in driver.PHASES)]:
        assert s[key].tolist() == list(q)[-100:], key
    t = driver.cycle_timing_of(s)
    period = np.diff(list(drv.sync_times)[-100:])
    assert t["p50_ms"] == pytest.approx(np.percentile(period, 50) * 1e3)
    assert t["max_ms"] == pytest.approx(period.max() * 1e3)
    assert t["read_p99_ms"] == pytest.approx(np.percentile(list(drv.phases["read"])[-100:], 99) * 1e3)
    assert t["missed"] == drv.schedule.skipped and t["overruns"] == drv.overruns
    assert drv.cycle_samples(last=10**6)["sync_times"].size == len(drv.sync_times)


def test_the_status_is_one_look_at_the_driver_with_no_frame_counted_lost_that_is_on_its_way(rig):
    """/diagnostics reads the driver in one status() (composed: one request to the cycle process).
    Taken while the cycle runs, a module's TPDO1 count is never above the SYNC count (read after
    the states: a frame on its way counts as missing for one look, never as one too many); the
    states are copies that stay as they were; held still, every figure is the driver's own."""
    drv, emu = rig
    enabled(drv)
    time.sleep(0.3)
    looks = []
    for _ in range(200):
        looks.append(drv.status())
        time.sleep(0.001)
    gaps = [s.syncs - st.tpdo1_frames for s in looks for st in s.state.values()]
    assert min(gaps) >= 0 and max(gaps) <= 3, (min(gaps), max(gaps))
    live = drv.state[drv.names[0]]
    assert looks[0].state[drv.names[0]] is not live and looks[0].state[drv.names[0]].stamp < live.stamp
    drv.stop_cycle()   # the cycle's figures hold still (the modules' heartbeats go on: their stamps move)
    s = drv.status()

    def cyclic(state):
        return {n: (st.tpdo1_frames, st.stamp, st.position, st.velocity, st.cia402, st.fault) for n, st in state.items()}
    assert s.syncs == drv.syncs and cyclic(s.state) == cyclic(drv.state)
    assert s.commands_expired == drv.commands_expired()
    assert (s.expired_cycles, s.update_errors, s.cycle_errors) == (drv.expired_cycles, drv.update_errors,
                                                                   drv.cycle_errors)
    assert s.samples["sync_times"].tolist() == drv.cycle_samples()["sync_times"].tolist()
    assert [b["channel"] for b in s.buses] == [b["channel"] for b in drv.bus_stats()]
    assert drv.module_faults() == tuple(drv.state[n].fault for n in drv.names) == ("",) * len(drv.names)


@pytest.mark.inline
@pytest.mark.rig_config(sync_period_s=0.004)
def test_a_receiver_slow_on_sync_in_the_send_does_not_push_the_next_sync(rig):
    """On the demo's inline bus the modules handle SYNC inside the driver's send; the frame was on
    the bus when the send began. A receiver taking 1.2 ms over it (0.3 of the period) must not
    delay or skip the next SYNC: the spacing counts from the send's start there. (Counted from the
    send's end, each SYNC went out 0.1 P later than the one before until one was skipped: a
    quarter of the cycles.)"""
    drv, emu = rig
    assert drv.buses[0].network.bus.delivers_in_send
    emu.network.subscribe(0x080, lambda *_: time.sleep(0.0012))
    enabled(drv)
    time.sleep(0.3)
    n0, skipped0 = drv.syncs, drv.schedule.skipped
    time.sleep(1.5)
    n, skipped = drv.syncs - n0, drv.schedule.skipped - skipped0
    t = np.array(list(drv.sync_times))[-n:]
    assert n > 250 and skipped <= 0.03 * (n + skipped), (n, skipped)
    assert np.diff(t).min() >= 0.8 * drv.cfg.sync_period_s - 1e-6


@pytest.mark.inline
@pytest.mark.rig_config(sync_period_s=0.004)
def test_a_sync_held_up_before_the_wire_pushes_the_next_one(rig):
    """A SYNC whose send waits before the frame is on the bus (a lock, the GIL held by another
    thread) goes out late; the next one keeps 0.8 P from it as the receivers saw it. Here every
    third SYNC waits 0.4 P in the send before it is stamped. (With the spacing counted from the
    send's start, the next SYNC came 0.43 P after the late one on the modules' clock.)"""
    drv, emu = rig
    bus = drv.buses[0].network.bus
    send, count = bus.send, [0]

    def held_up(msg, timeout=None):
        if msg.arbitration_id == 0x080:
            count[0] += 1
            if count[0] % 3 == 0:
                time.sleep(0.4 * drv.cfg.sync_period_s)
        send(msg, timeout)
    bus.send = held_up
    seen = []
    emu.network.subscribe(0x080, lambda can_id, data, stamp: seen.append(stamp))
    enabled(drv)
    time.sleep(0.3)
    n0 = len(seen)
    time.sleep(1.2)
    t = np.array(seen[n0:])
    assert len(t) > 150, len(t)
    assert np.diff(t).min() >= 0.8 * drv.cfg.sync_period_s - 50e-6, np.sort(np.diff(t))[:5]


@pytest.mark.inline
def test_the_cycle_tells_its_queue_buses_it_reads_them_while_it_runs(rig):
    """While the cycle thread runs it takes its virtual bus's frames itself, and says so to the bus
    (exo_module_sim's DriverVirtualBus then has its Notifier look only now and then); stopped, not.
    What the cycle does not wait for (the modules' heartbeats) it dispatches too: with the
    Notifier stopped, every module's heartbeat still reaches the driver."""
    drv, _ = rig
    bus = drv.buses[0].network.bus
    assert not bus.cycle_reads
    enabled(drv)
    assert drv._thread is not None and bus.cycle_reads
    drv.buses[0].network.notifier.stop()
    time.sleep(0.1)
    seen = {n: s.heartbeat_stamp for n, s in drv.state.items()}
    time.sleep(0.5)   # ten heartbeat periods of the modules (0x1017, 50 ms)
    assert all(s.heartbeat_stamp > seen[n] for n, s in drv.state.items()), (seen, drv.state)
    drv.stop_cycle()
    assert not bus.cycle_reads


class IdleRecorder:
    """Stands in for exo_common.object_host.serving(): what the cycle thread asks of it."""

    def __init__(self, fail_after: int | None = None):
        self.calls, self.released, self.fail_after = [], 0, fail_after

    def serve_until(self, until):
        self.calls.append((time.monotonic(), until))
        if self.fail_after is not None and len(self.calls) > self.fail_after:
            raise OSError("selector broke")

    def release(self):
        self.released += 1


def test_the_cycle_thread_serves_its_process_between_cycles_and_releases_it_when_it_ends(rig):
    """In the cycle process the cycle thread answers the ROS side's requests in the idle part of
    each period, up to SERVE_END of the period before the GIL's hold before SYNC, and gives the
    serving back when it stops; a failure there is counted and the cycle goes on."""
    drv, _ = rig
    drv.idle = idle = IdleRecorder()
    drv.gil_hold_s = 0.25 * drv.cfg.sync_period_s
    enabled(drv)
    time.sleep(0.5)
    n_sync = drv.syncs
    drv.stop_cycle()
    assert idle.released == 1
    assert len(idle.calls) >= n_sync > 50, (len(idle.calls), n_sync)
    # the serving before each SYNC was to end SERVE_END of the period before the hold before it
    called = [c for c, _ in idle.calls]
    before = drv.gil_hold_s + driver.SERVE_END * drv.cfg.sync_period_s
    for t_sync in list(drv.sync_times)[-200:]:
        k = bisect.bisect_left(called, t_sync) - 1
        assert k >= 0 and idle.calls[k][1] <= t_sync - before + 1e-6, (t_sync, idle.calls[k])
    drv.idle = IdleRecorder(fail_after=10)
    errors = drv.cycle_errors
    drv.start_cycle()
    time.sleep(0.3)
    n = drv.syncs
    time.sleep(0.3)
    assert drv.syncs > n + 20 and drv.cycle_errors > errors + 20
    drv.stop_cycle()
    assert drv.idle.released == 1


class SlowIdle(IdleRecorder):
    """Serving that runs ``past`` s beyond its end (a request answered late, the GIL taken back
    late after it) every ``every``-th time, ``times`` times."""

    def __init__(self, past, every=25, times=12):
        super().__init__()
        self.past, self.every, self.times = past, every, times

    def serve_until(self, until):
        super().serve_until(until)
        if len(self.calls) % self.every == 0 and self.times > 0:
            self.times -= 1
            time.sleep(max(0.0, until - time.monotonic()) + self.past)


@pytest.mark.parametrize("cause", ["cycle", "serving", "wakeup"])
def test_a_skipped_cycle_is_counted_by_what_made_its_start_late(rig, monkeypatch, cause):
    """Twelve times a cycle's start is made 0.8 of a period late, by the work of the cycle before it
    (a slow update), by the idle part of the period (serving) or by the sleep to it (a late
    wake-up): each is skipped, and /diagnostics's skipped_by_<cause> counts them under that cause
    (this VM's own stalls may add a few under any cause)."""
    drv, _ = rig
    period = drv.cfg.sync_period_s
    left = {"n": 12}
    if cause == "cycle":
        def update(fb):
            if fb.cycle % 25 == 0 and left["n"] > 0:
                left["n"] -= 1
                time.sleep(1.8 * period)   # past the next cycle's start by 0.8 P or more
            return np.zeros(4), np.zeros(4)
        drv.update = update
    elif cause == "serving":   # the serving ends SERVE_END and the GIL's hold before the start: past it by 0.8 P
        drv.idle = SlowIdle(drv._serve_end_s + drv.gil_hold_s + 0.8 * period)
    else:
        sleep_until = driver.realtime.sleep_until
        calls = {"n": 0}

        def late_sleep(deadline, hold_s=0.0):
            sleep_until(deadline, hold_s)
            calls["n"] += 1
            if calls["n"] % 25 == 0 and left["n"] > 0:
                left["n"] -= 1
                time.sleep(0.8 * period)
        monkeypatch.setattr(driver.realtime, "sleep_until", late_sleep)
    enabled(drv)
    time.sleep(1.5)
    drv.stop_cycle()
    t = drv.cycle_timing()
    by = {c: t[f"skipped_by_{c}"] for c in ("cycle", "serving", "wakeup")}
    assert by[cause] >= 12, by
    assert by[cause] > sum(by.values()) / 2, by
    assert t["missed"] >= sum(by.values()), (t["missed"], by)
