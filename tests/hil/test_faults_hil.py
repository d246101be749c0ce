"""Faults that need the modules outside the driver's process, over a real SocketCAN vcan0: the
driver frozen or killed, foreign and malformed CAN traffic, a flood, the bus down and up. Checked
on the emulated modules themselves (their /diagnostics: state, applied torque, error code) and on
the driver's. Each writes a row of docs/faults.md (tests/conftest.py's fault_record)."""
import os
import signal
import subprocess
import time

import can
import pytest
from exo_can_driver import config
from exo_can_driver.bus_load import frame_bits
from graph import ALL, BUS, HB_TIMEOUT_S, ZERO, boot, drv, drv_state, emu, holding, message
FLOOD_TASKS = 8   # broadcast-manager tasks sharing the flood (one in the guest reached ~4,800 frames/s)


def wire_frames(channel: str = "vcan0") -> int:
    """Frames the interface has carried (the kernel's counter: vcan counts each frame once as sent)."""
    with open(f"/sys/class/net/{channel}/statistics/tx_packets") as fh:
        return int(fh.read())


def tpdo1_counts(g) -> dict:
    """Per module: SYNCs the driver sent minus TPDO1 frames it received (one per SYNC expected), as
    one /diagnostics report of the driver gives them (counted at about the same moment)."""
    syncs = int(g.diag_value(BUS, "syncs"))
    return {m: syncs - int(g.diag_value(drv(m), "tpdo1_frames")) for m in ALL}


def applied(g, name) -> float:
    """The torque the emulated module applies (N m, no sensor noise)."""
    return float(g.diag_value(emu(name), "torque_Nm"))


def recovered(g, attempts: int = 1):
    """~/recover (retried up to ``attempts`` times, as an operator would after a timeout) and every
    module OPERATION ENABLED again, on both sides."""
    for i in range(attempts):
        r = g.call("recover")
        if r.success:
            break
        time.sleep(0.5)
    assert r.success, r.message
    assert g.wait(lambda: all(message(g, emu(n)) == "OPERATION ENABLED" for n in ALL), 5.0), \
        {n: message(g, emu(n)) for n in ALL}
    assert g.wait(lambda: all(drv_state(g, n) == "OPERATION ENABLED" for n in ALL), 5.0)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["SIGKILL", "SIGSTOP"])
def test_driver_stopped_stops_every_motor(graph_factory, fault_record, sig):
    g = graph_factory()
    boot(g)
    for _ in range(50):
        g.command({**ZERO, "left_hip_motor": 15.0})
        time.sleep(0.01)
    assert g.wait(lambda: applied(g, "left_hip_motor") > 14.0)
    proc = g.procs["can_driver_node"][0]
    # the modules' EMCYs as the kernel time-stamps them on vcan0 (the socket filters all else)
    ids = {config.load().module(n).node_id: n for n in ALL}
    with can.Bus(interface="socketcan", channel="vcan0",
                 can_filters=[{"can_id": 0x080 + i, "can_mask": 0x7FF} for i in ids]) as wire:
        t0 = time.time()
        proc.send_signal(sig)   # no goodbye: SYNC, RPDOs and the host heartbeat just stop
        assert g.wait(lambda: all(message(g, emu(n)) == "FAULT" for n in ALL), HB_TIMEOUT_S + 3.0), \
            {n: message(g, emu(n)) for n in ALL}
        emcy = {}
        end = time.monotonic() + 3.0   # every module's EMCY, however the busy guest spaces them
        while len(emcy) < len(ids) and (f := wire.recv(max(0.0, end - time.monotonic()))) is not None:
            # frames queued between the socket's bind and its filter (python-can sets it after) pass too
            if f.arbitration_id - 0x080 in ids and f.timestamp >= t0:
                emcy.setdefault(ids[f.arbitration_id - 0x080], (f.timestamp - t0, int.from_bytes(f.data[:2], "little")))
    assert g.wait(lambda: all(abs(applied(g, n)) < 0.05 for n in ALL))
    assert set(emcy) == set(ALL), emcy                    # every module announced its quick stop on the bus
    codes = {code for _, code in emcy.values()}
    assert codes <= {0x8130, 0x8250}, codes               # heartbeat lost / RPDO timeout
    t_fault = max(t for t, _ in emcy.values())
    # documented: 0.4 s host-heartbeat / RPDO timeout (graph.HB_TIMEOUT_S) + the stalls of the one-CPU
    # guest (measured there on the wire: 0.41-0.57 s, once 1.43 s) or of this 2-core VM
    assert t_fault < HB_TIMEOUT_S + (1.6 if os.environ.get("UML_GUEST") else 0.4), \
        {n: f"{t:.3f} s" for n, (t, _) in emcy.items()}
    how = "all modules FAULT (heartbeat lost 0x8130 / RPDO timeout 0x8250), zero torque"
    if sig == signal.SIGSTOP:
        proc.send_signal(signal.SIGCONT)
        # thawed, the driver reads what happened: every module in fault, none enabled behind its back
        assert g.wait(lambda: all(g.diag[drv(n)].level == b"\x02" for n in ALL), 5.0), \
            {n: message(g, drv(n)) for n in ALL}
        # and ~/recover brings them back in the same processes, the host's command applied again
        with holding(g, {"left_hip_motor": 10.0}):
            recovered(g)
            assert g.wait(lambda: abs(applied(g, "left_hip_motor") - 10.0) < 0.5, 3.0)
        how += "; SIGCONT: the driver reports every module faulted, ~/recover -> OPERATION ENABLED, commands applied"
    fault_record("stale stream", f"CAN driver {'frozen' if sig == signal.SIGSTOP else 'killed'} ({sig.name})",
                 f"kill -{sig.name[3:]} can_driver_node", how, last_emcy_on_wire_s=f"{t_fault:.3f}",
                 error_codes="/".join(sorted(f"0x{c:04X}" for c in codes)))


def test_foreign_and_malformed_traffic(graph_factory, fault_record):
    g = graph_factory()
    boot(g)
    with can.Bus(interface="socketcan", channel="vcan0") as bus, holding(g, {"left_hip_motor": 10.0}):
        assert g.wait(lambda: abs(applied(g, "left_hip_motor") - 10.0) < 0.5)
        # unknown ids (standard and extended), ~500 frames/s for 2 s
        end, n, t0 = time.monotonic() + 2.0, 0, time.monotonic()
        counted = tpdo1_counts(g)
        while time.monotonic() < end:
            for arb, ext in ((0x123, False), (0x6E5, False), (0x18FF1234, True)):
                bus.send(can.Message(arbitration_id=arb, is_extended_id=ext, data=bytes(8)))
                n += 1
            time.sleep(0.006)
        span = time.monotonic() - t0
        time.sleep(0.3)
        lost = {m: v - counted[m] for m, v in tpdo1_counts(g).items()}
        assert all(drv_state(g, m) == "OPERATION ENABLED" for m in ALL), {m: message(g, drv(m)) for m in ALL}
        assert abs(applied(g, "left_hip_motor") - 10.0) < 0.5     # the commands still get through
        fault_record("CAN traffic", "unknown CAN ids (0x123, 0x6E5, extended 0x18FF1234)",
                     f"{n} frames in {span:.1f} s from another socket", "ignored; modules enabled, commands "
                     "applied; feedback frames lost meanwhile reported (module WARN)", frames_per_s=f"{n / span:.0f}",
                     tpdo1_not_received=f"{min(lost.values())}-{max(lost.values())} per module",
                     left_hip_applied_Nm=f"{applied(g, 'left_hip_motor'):.2f}")
        # a command frame (RPDO1 of node 1) of the wrong length: the module drops it
        for _ in range(20):
            bus.send(can.Message(arbitration_id=0x201, is_extended_id=False, data=b"\xff\xff\x7f"))
            time.sleep(0.005)
        time.sleep(0.3)
        assert message(g, emu("left_hip_motor")) == "OPERATION ENABLED"
        assert abs(applied(g, "left_hip_motor") - 10.0) < 0.5
        fault_record("CAN traffic", "RPDO1 of node 1 with 3 bytes (expects 8)", "20 frames from another socket",
                     "the module drops them (never decoded); its command stays the host's",
                     left_hip_applied_Nm=f"{applied(g, 'left_hip_motor'):.2f}")
        # a module's feedback frame (TPDO1 of node 2) of the wrong length: the driver cannot trust
        # that module's feedback -> that module faults (zero torque), the others carry on
        bus.send(can.Message(arbitration_id=0x182, is_extended_id=False, data=b"\x01\x02"))
        assert g.wait(lambda: g.diag[drv("left_knee_motor")].level == b"\x02", 3.0)
        assert "malformed" in message(g, drv("left_knee_motor"))
        assert g.wait(lambda: abs(applied(g, "left_knee_motor")) < 0.05)
        assert drv_state(g, "left_hip_motor") == "OPERATION ENABLED"
        fault_record("CAN traffic", "TPDO1 of node 2 with 2 bytes (expects 8)", "1 frame from another socket",
                     "driver: left_knee_motor ERROR 'malformed frame', zero torque to it; the others carry on",
                     malformed_frames=g.diag_value(BUS, "malformed_frames"))
        recovered(g)
        # a flood of the highest-priority id for 2 s that fills what the walk's traffic leaves of the
        # 1 Mbit/s (its budget, as the driver computes it): sent by the kernel's broadcast manager
        # (python-can's send_periodic on SocketCAN, FLOOD_TASKS tasks; a Python loop sent only ~1,900
        # frames/s in the guest). What crossed the bus is read from the interface's own counter.
        bitrate = config.load().bitrate
        walk_load = float(g.diag_value(BUS, "budget_load"))
        flood_hz = (1.0 - walk_load) * bitrate / frame_bits(8)
        tx0, t0 = wire_frames(), time.monotonic()
        time.sleep(1.0)
        walk_hz = (wire_frames() - tx0) / (time.monotonic() - t0)
        warned, processed, missing_seen, flood_s = set(), [], set(), 2.0

        def look():   # what the driver says meanwhile: its bus status, its modules' missing feedback
            time.sleep(0.05)
            st = g.diag.get(BUS)
            if st is not None:
                warned.add((st.level, st.message.split(";")[0]))
                processed.append(float(g.diag_value(BUS, "load")))
            missing_seen.update(m for m in ALL if "feedback frames missing" in (message(g, drv(m)) or ""))
        counted = tpdo1_counts(g)
        msg = can.Message(arbitration_id=0x001, is_extended_id=False, data=bytes(8))
        period = FLOOD_TASKS / flood_hz
        tx0, t0 = wire_frames(), time.monotonic()
        tasks = [bus.send_periodic(msg, period) for _ in range(FLOOD_TASKS)]
        try:
            time.sleep(0.5)   # a busy host's timers fall short of the period (the guest: by 20-30 %): top up
            sent_hz = (wire_frames() - tx0) / (time.monotonic() - t0) - walk_hz
            extra = max(0, round(FLOOD_TASKS * (flood_hz / max(sent_hz, 1.0) - 1.0)))
            tasks += [bus.send_periodic(msg, period) for _ in range(min(extra, FLOOD_TASKS))]
            tx0, t0 = wire_frames(), time.monotonic()
            while time.monotonic() < t0 + flood_s - 0.5:
                look()
            flood_sent_hz = (wire_frames() - tx0) / (time.monotonic() - t0) - walk_hz
        finally:
            for task in tasks:
                task.stop()
        wire_load = walk_load + flood_sent_hz * frame_bits(8) / bitrate
        end = time.monotonic() + 1.5   # a loss is reported once it stays missing one report later
        while time.monotonic() < end:
            look()
        # TPDO1 frames the driver did not get (its socket's queue overflowed) while SYNCs went out
        lost = {m: v - counted[m] for m, v in tpdo1_counts(g).items()}
        # safe either way: enabled with the host's command applied, or faulted at zero torque
        for m in ALL:
            state = message(g, emu(m))
            assert state in ("OPERATION ENABLED", "FAULT"), state
            if state == "FAULT":
                assert abs(applied(g, m)) < 0.05
        states = {m: message(g, emu(m)) for m in ALL}
        if any(s == "FAULT" for s in states.values()):
            recovered(g)
        levels = sorted({lvl[0] for lvl, _ in warned})
        fault_record("CAN traffic", "flood of id 0x001 (highest priority), 8 bytes, filling the bus",
                     f"{flood_hz:.0f} frames/s for {flood_s:.0f} s from the kernel's broadcast manager "
                     f"({len(tasks)} tasks), on top of the walk's traffic",
                     "bus status WARN with the load; modules enabled or faulted at zero torque (never an old "
                     "torque); ~/recover after", flood_frames_per_s=f"{flood_sent_hz:.0f}",
                     load=f"walk {walk_load:.0%} + flood {wire_load - walk_load:.0%} = {wire_load:.0%}",
                     driver_processed_load=f"{max(processed, default=0):.0%}",
                     tpdo1_not_received=f"{min(lost.values())}-{max(lost.values())} per module",
                     modules_warned_missing=len(missing_seen),
                     bus_levels_seen="/".join(str(v) for v in levels), modules_after=";".join(
                         sorted({s for s in states.values()})))
        assert 1 in levels, warned   # the driver said so: WARN (the load) on its bus status
        # ... and per module when feedback went missing (its socket's queue overflowed)
        assert {m for m, n in lost.items() if n > 0.05 * flood_s * flood_hz} <= missing_seen, (lost, missing_seen)
        # the flood was one: the bus near its capacity (measured in the guest: 92-112 %)
        assert wire_load > 0.85, (walk_hz, flood_sent_hz, len(tasks))


def error_frame(cls: int, data1: int = 0) -> can.Message:
    """An error frame as the host's CAN controller reports one (class bits of Linux can/error.h in
    the id, controller detail in data[1]): vcan passes those a process sends to every socket."""
    return can.Message(arbitration_id=cls, is_error_frame=True, data=bytes([0, data1, 0, 0, 0, 0, 0, 0]))


def test_error_frames(graph_factory, fault_record):
    g = graph_factory()
    boot(g)
    with can.Bus(interface="socketcan", channel="vcan0") as bus, holding(g, {"left_hip_motor": 10.0}):
        assert g.wait(lambda: abs(applied(g, "left_hip_motor") - 10.0) < 0.5)
        # warnings of a degrading bus: TX warning, TX error-passive, protocol violation, no ACK
        reports = [error_frame(0x004, 0x08), error_frame(0x004, 0x20), error_frame(0x008), error_frame(0x020)]
        for i in range(100):
            bus.send(reports[i % 4])
            time.sleep(0.005)
        assert g.wait(lambda: int(g.diag_value(BUS, "error_frames")) == 100, 3.0), \
            g.diag_value(BUS, "error_frames")
        assert g.diag_value(BUS, "last_error_frame") == "no ACK"
        warned = g.wait(lambda: g.diag[BUS].level == b"\x01" and "error frames" in message(g, BUS), 3.0)
        assert all(drv_state(g, m) == "OPERATION ENABLED" for m in ALL), {m: message(g, drv(m)) for m in ALL}
        assert abs(applied(g, "left_hip_motor") - 10.0) < 0.5     # the walk would go on
        fault_record("CAN traffic", "error frames: TX warning, TX error-passive, protocol violation, no ACK",
                     "100 error frames on vcan0 from another socket", "counted and decoded, bus status WARN "
                     "'N error frames (last: ...)'; modules enabled, commands applied",
                     error_frames=g.diag_value(BUS, "error_frames"), bus_warn=warned)
        assert warned
        # bus-off: the host's controller stops sending -> the driver faults every module at once
        t0 = time.monotonic()
        bus.send(error_frame(0x040))
        assert g.wait(lambda: all("bus-off" in message(g, drv(m)) for m in ALL), 3.0), \
            {m: message(g, drv(m)) for m in ALL}
        t_fault = time.monotonic() - t0
        assert g.wait(lambda: all(abs(applied(g, m)) < 0.05 for m in ALL), 2.0)
        t_zero = time.monotonic() - t0
        fault_record("CAN traffic", "bus-off error frame (the host's controller stopped sending)",
                     "1 error frame (class 0x040) from another socket", "driver: every module ERROR 'bus-off on "
                     "vcan0', zero torque commanded; ~/recover -> OPERATION ENABLED, commands applied",
                     modules_fault_s=f"{t_fault:.3f}", zero_torque_s=f"{t_zero:.3f}")
        recovered(g)
        assert g.wait(lambda: abs(applied(g, "left_hip_motor") - 10.0) < 0.5, 3.0)


def test_bus_down_and_up(graph_factory, fault_record):
    g = graph_factory()
    boot(g)
    with holding(g, {"left_hip_motor": 10.0}):
        try:
            assert g.wait(lambda: abs(applied(g, "left_hip_motor") - 10.0) < 0.5)
            t0 = time.monotonic()
            subprocess.run(["ip", "link", "set", "vcan0", "down"], check=True)
            # the driver's sends fail: a bus error fault; the modules hear nothing: heartbeat lost
            assert g.wait(lambda: g.diag[BUS].level == b"\x02"
                          or any(g.diag[drv(m)].level == b"\x02" for m in ALL), 3.0), \
                {m: message(g, drv(m)) for m in ALL}
            t_detect = time.monotonic() - t0
            assert g.wait(lambda: all(message(g, emu(m)) == "FAULT" for m in ALL), 3.0)
            assert all(abs(applied(g, m)) < 0.05 for m in ALL)
            time.sleep(1.0)
            subprocess.run(["ip", "link", "set", "vcan0", "up"], check=True)
            t_up = time.monotonic()
            # the same processes hear each other again: fresh heartbeats at the driver, and the modules
            # take the fault reset of ~/recover (they leave FAULT)
            assert g.wait(lambda: all(float(g.diag_value(drv(m), "heartbeat_age_s")) < 0.3 for m in ALL), 5.0)
            heard = time.monotonic() - t_up
            recovered(g, attempts=2)   # then ~/recover: every module enabled again, the host's command applied
            assert g.wait(lambda: abs(applied(g, "left_hip_motor") - 10.0) < 0.5, 3.0)
            fault_record("CAN traffic", "bus down 1 s, then up (ip link set vcan0 down/up)", "ip link",
                         "driver ERROR (send errors / module timeouts), all modules FAULT at zero torque; after up: "
                         "reception and heartbeats resume in the same processes, ~/recover -> OPERATION ENABLED, "
                         "commands applied", detected_s=f"{t_detect:.3f}", heard_again_s=f"{heard:.2f}")
        finally:
            subprocess.run(["ip", "link", "set", "vcan0", "up"], check=False)
