"""The main job: a simulated walk on the full node graph with emulated modules.

    exo-demo [--strides N] [--speed V] [--out DIR] [--profile NAME] [--rate HZ] [--buses 1|2] [--no-record]
             [--panel [--panel-port P]] [--hold]

Starts the graph (bringup.py: model, controller, CAN driver, emulated modules; vcan0 where the
kernel has it, else python-can's virtual bus with the emulator in the driver's process), waits
for the modules to be OPERATION ENABLED, enables the controller, starts walking, prints progress
per stride, stops after N strides (ramping out), and writes DIR/summary.json. The recorder records
the walk as a rosbag2 bag in DIR/bag/ and the driver logs the CAN bus to DIR/can.log (candump
format); the figures and CSV tables (DIR/*.png, DIR/csv/) are made from the bag by exo-plot's code,
as a user would from any recorded walk. The emulated plant is the exo on a test stand
(legs in the air), so the feed-forward is the model's "suspended" load.
Tracking figures are taken after the ramp-in (blend = 1) until the stop request. The exit status
says whether the walk met its bounds (``verdict``): 1 on a fault, a joint's tracking RMS at or
beyond TRACKING_BOUND_DEG or a recording gap, the reason on the last line.
``--panel`` adds the operator panel (exo_panel) on 127.0.0.1:P and prints its URL and token file;
``--hold`` keeps the graph standing after the strides (controller enabled, model ramped out) until
Ctrl-C, so that a person can use the panel; the summary is of the strides.
SIGTERM is Ctrl-C: during the walk either stops the graph (every process, in order) and ends the
demo with status 130 and no summary; during ``--hold`` either ends the hold (the summary follows).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import SetBool, Trigger

from exo_can_driver.sync_cycle import SKIP_CAUSES
from exo_common import contract
from exo_common import profile as graph_profile
from exo_panel import access

from . import bag_plot
from .bringup import BIN, Graph, effective_rate_hz, have_vcan, node_commands, ros_args, ros_env, watch_hint
from .graph_probe import Collector, joint_series, reference_points, start_walking, wait


TRACKING_BOUND_DEG = 8.0   # RMS per joint after the ramp-in, this VM's stalls included (docs/testing.md)


def verdict(s: dict) -> list[str]:
    """Why the walk of summary ``s`` missed its bounds (empty: it met them): a fault (a status that
    went to ERROR), a joint's tracking RMS at or beyond TRACKING_BOUND_DEG, a recording gap."""
    why = []
    if s["faults"]:
        why.append(f"{len(s['faults'])} fault{'s' if len(s['faults']) > 1 else ''}, the first {s['faults'][0]}")
    over = {j: v for j, v in s["tracking_rms_deg"].items() if not v < TRACKING_BOUND_DEG}
    if over:
        why.append("tracking RMS beyond " + f"{TRACKING_BOUND_DEG:g} deg: "
                   + ", ".join(f"{j} {v:.1f} deg" for j, v in over.items()))
    rec = s.get("recording")
    if rec and rec["errors"]:
        why.append("recording: " + "; ".join(rec["errors"]))
    return why


def summarize(c: Collector, t_from: float, t_to: float, strides: int, bus: str) -> dict:
    # one pass over each topic's messages, decoded one at a time (a long walk's, decoded at once,
    # took the demo's process past the one-CPU guest's memory)
    ref = reference_points((m for _, m in c.stream("ref")), len(c.joints))
    ref_t = np.array([r[0] for r in ref])
    ref_q = np.array([r[1] for r in ref])
    js_t, js = joint_series(c.stream("js"), ("position", "effort"), t_from, t_to)
    if not js_t.size or ref_t.size < 2:
        raise RuntimeError("no joint states or references were recorded during the walk")
    q, tau_j = js["position"], js["effort"]
    ref_at = np.stack([np.interp(js_t, ref_t, ref_q[:, i]) for i in range(len(c.joints))], axis=1)
    err = np.rad2deg(q - ref_at)
    tau_m = joint_series(c.stream("ms"), ("effort",), t_from, t_to)[1]["effort"]
    out = {"strides": strides, "bus": bus,
           "tracking_rms_deg": {j: float(np.sqrt(np.mean(err[:, i] ** 2))) for i, j in enumerate(c.joints)},
           "tracking_max_deg": {j: float(np.abs(err[:, i]).max()) for i, j in enumerate(c.joints)},
           "peak_joint_torque_Nm": {j: float(np.nanmax(np.abs(tau_j[:, i]))) for i, j in enumerate(c.joints)},
           "peak_motor_torque_Nm": {j: float(np.nanmax(np.abs(tau_m[:, i]))) for i, j in enumerate(c.joints)}}
    bus_diag = [n for n in c.diag if contract.is_driver_bus_status(n)]
    # the bus cycle (the driver's SYNC), the one clock of the control path
    out["sync_period_ms"] = {k: max((float(c.value(n, f"cycle_{k}_ms") or "nan") for n in bus_diag),
                                    default=float("nan")) for k in ("p50", "p99", "max")}
    for key in ("commands_rejected", "expired_command_cycles", "missed", "feedback_late", "monitor_dropped"):
        out[key] = max((int(c.value(n, key) or 0) for n in bus_diag), default=0)
    out["cycles_skipped"] = out.pop("missed")   # the bus cycle's: late cycles skipped (sync_cycle)
    # of those, the skips of a late start by what made it late (sync_cycle.late_start_cause)
    out["skipped_by"] = {cause: max((int(c.value(n, f"skipped_by_{cause}") or 0) for n in bus_diag), default=0)
                         for cause in SKIP_CAUSES}
    # where a cycle's time goes: wake-up after the deadline, waiting for the TPDO1s, update, write
    out["cycle_phases_ms"] = {ph: {k: max((float(c.value(n, f"{ph}_{k}_ms") or "nan") for n in bus_diag),
                                         default=float("nan")) for k in ("p50", "p99", "max")}
                              for ph in ("wake", "read", "update", "write")}
    out["command_age_ms"] = {k: max((float(c.value(n, f"command_age_{k}_ms") or "nan") for n in bus_diag),
                                    default=float("nan")) for k in ("p50", "p99", "max")}
    out["faults"] = list(c.transitions)
    return out


def recording(out: Path) -> dict:
    """What the recorder and the CAN log hold after the graph stopped; a gap is an error."""
    rec = {"bag": "bag", "can_log": "can.log", "errors": []}
    report = out / "bag" / "exo_recording.json"
    if not report.exists():
        rec["errors"].append(f"the recorder did not close the bag; run `exo-bag recover {out / 'bag'}`")
    else:
        rec["topics"] = json.loads(report.read_text())
        rec["bag_messages"] = sum(c["written"] for c in rec["topics"].values())
        rec["errors"] += [f"{t}: received {c['received']}, written {c['written']}"
                          for t, c in rec["topics"].items() if c["received"] != c["written"]]
        rec["errors"] += [f"{t}: not recorded (no publisher seen)" for t, c in rec["topics"].items()
                          if not c["received"] and not c.get("optional")]
    log = out / "can.log"
    rec["can_frames"] = sum(1 for _ in open(log)) if log.exists() else 0
    if not rec["can_frames"]:
        rec["errors"].append(f"no CAN frames in {log}")
    return rec


def _record_to(out: Path, commands: dict, namespace: str = contract.NAMESPACE) -> None:
    """Add the recorder (bag in out/bag) and the driver's CAN log (out/can.log) to ``commands``."""
    for old in (out / "bag", out / "can.log"):   # this directory is the demo's own output
        if old.is_dir():
            shutil.rmtree(old)
        elif old.exists():
            old.unlink()
    commands["control_process"] += ["-p", f"can_log:={out / 'can.log'}"]
    # below the control loops in CPU priority (as on the exo computer): it only has to keep up on
    # average (its subscriptions queue 1000 messages); a starved 500 Hz loop faults. In the one-CPU
    # HIL guest the recorder at equal priority stalled the driver past its feedback timeout.
    commands["recorder"] = ["nice", "-n", "10", str(BIN / "recorder"), *ros_args(namespace),
                            "-p", f"output:={out / 'bag'}"]


def _hold(graph: Graph) -> None:
    """Until Ctrl-C (or a process of the graph ends): the graph stands, the panel can be used."""
    print("exo-demo: holding: the graph stands and the panel stays up; Ctrl-C ends the demo", flush=True)
    try:
        while not graph.dead():
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("exo-demo: Ctrl-C: ending", flush=True)
    dead = graph.dead()
    if dead:
        raise RuntimeError(f"while holding, a process of the graph ended: {', '.join(dead)}")


# the processes started one by one ahead of the rest, each waited for by its status on /diagnostics
STAGED_START = (("recorder", contract.RECORDER_STATUS), ("model_node", contract.MODEL_STATUS),
                ("module_emulator", contract.EMULATOR_BUS_STATUS))


def _walk(c: Collector, graph: Graph, strides: int, record: bool, hold: bool,
          start_timeout_s: float) -> tuple[float, float]:
    """start_walking (``start_timeout_s``: the graph profile's), walk ``strides`` strides after the
    ramp-in, ramp out, (``hold``: stand until Ctrl-C,) disable. Returns the wall-clock span (s since
    the epoch) of the strides."""
    t0 = start_walking(c, graph, record, start_timeout_s)
    t_from = time.time()
    last = 0
    while last < strides:
        wait(lambda: c.gait and c.gait_state.strides > last, 10, f"stride {last + 1}", graph)
        g = c.gait_state
        last = g.strides
        st = c.value(contract.CONTROLLER_STATUS, "state")
        print(f"  stride {last:3d}/{strides}  t {time.time() - t0:6.1f} s  speed {g.speed_m_s:.2f} m/s"
              f"  controller {st}  faults {len(c.transitions)}", flush=True)
    t_to = time.time()
    c.call(Trigger, contract.private(contract.MODEL_NODE, "stop"), Trigger.Request())
    wait(lambda: c.gait and not c.gait_state.walking, 30, "the ramp-out", graph)
    if hold:
        _hold(graph)
    c.call(SetBool, contract.ENABLE, SetBool.Request(data=False))
    time.sleep(0.6)  # one more diagnostics period of the controller (loop timing)
    return t_from, t_to


def run(strides: int, speed: float, out: Path, bus: str | None = None, rate_hz: float | None = None,
        extra: dict | None = None, record: bool = True, buses: int = 1, profile: str = "simulation",
        panel_port: int | None = None, hold: bool = False) -> dict:
    """The walk with the graph profile ``profile`` (exo_common.profile); ``rate_hz`` overrides its
    bus cycle's rate, ``buses`` 2 puts each leg on its own bus, ``extra`` adds arguments per process
    (bringup.node_commands); ``record``: bag, CAN log, figures; ``panel_port``: the operator panel
    on 127.0.0.1 at that port; ``hold``: stand after the strides until Ctrl-C."""
    bus = bus or ("vcan" if have_vcan() else "virtual")
    out.mkdir(parents=True, exist_ok=True)
    commands = node_commands(bus, speed, dict(extra or {}), profile=profile, rate_hz=rate_hz, buses=buses)
    rate = effective_rate_hz(rate_hz, profile)
    if record:
        _record_to(out, commands)
    if panel_port is not None:
        commands["exo_panel"] = [str(BIN / "exo_panel"), *ros_args(), "-p", f"port:={int(panel_port)}"]
    env = ros_env()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    print(f"exo-demo: simulated walk, {strides} strides at {speed} m/s, {rate:.0f} Hz on "
          f"{buses} bus{'es' if buses > 1 else ''}: "
          + ("SocketCAN vcan, emulator as its own process" if bus == "vcan"
             else "python-can virtual bus (no vcan on this kernel), emulator in the control process"))
    print(f"exo-demo: {watch_hint(env)}")
    start_timeout_s = graph_profile.load(profile).start_timeout_s
    graph = Graph({}, env, out / "logs")
    # Ctrl-C is the demo's to handle (a KeyboardInterrupt here, then the graph stopped in order);
    # rclpy's own handler would shut the probe's context down under it first
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    c = Collector(contract.JOINTS)
    try:
        # one process at a time, each up (its status on /diagnostics) before the next, the control
        # process last: the bag holds the graph from its start, and the others' start-up (imports,
        # DDS discovery) is over before the modules' watchdogs run (in the one-CPU guest processes
        # starting stalled the bus cycle 1.0-1.4 s past them)
        for name, status in STAGED_START:
            if name in commands:
                graph.add({name: commands.pop(name)})
                wait(lambda: status in c.diag, start_timeout_s, f"the {name}'s status", graph)
        graph.add(commands)
        if panel_port is not None:
            print(f"exo-demo: operator panel on http://127.0.0.1:{int(panel_port)}/ (its token: "
                  f"{access.default_token_file()}, made at its first start)", flush=True)
        t_from, t_to = _walk(c, graph, strides, record, hold, start_timeout_s)
        c.stop_recording()
        summary = summarize(c, t_from, t_to, strides, bus)
    finally:
        c.close()
        rclpy.shutdown()
        graph.stop()
    summary["cpu"] = {"cores": graph.cpu_cores(), "processes": graph.cpu}
    summary["rate_hz"], summary["buses"] = rate, buses
    summary["figures"] = []
    if record:
        summary["recording"] = recording(out)
        if (out / "bag" / "metadata.yaml").exists():
            made = bag_plot.plot_bag(out / "bag", out, span=(t_from, t_to))
            summary["figures"] = [f.name for f in made["figures"]]
    why = verdict(summary)
    summary["verdict"] = {"ok": not why, "reasons": why}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def skipped_by(s: dict) -> str:
    """What made the skipped cycles' starts late, for the summary line ("" when none was). A late
    start counts once, however many periods it lost, so they add up to at most the skipped cycles."""
    by = s.get("skipped_by", {})
    if not any(by.values()):
        return ""
    words = {"cycle": "the cycle before ran long", "serving": "serving ran long", "wakeup": "slept past it"}
    return (f" ({sum(by.values())} late starts: " + ", ".join(f"{words[c]} {by[c]}" for c in SKIP_CAUSES)
            + ")")


def format_table(s: dict) -> str:
    lines = [f"{'joint':12s}{'RMS err deg':>12s}{'max err deg':>12s}{'peak joint Nm':>15s}{'peak motor Nm':>15s}"]
    for j in s["tracking_rms_deg"]:
        lines.append(f"{j:12s}{s['tracking_rms_deg'][j]:12.2f}{s['tracking_max_deg'][j]:12.2f}"
                     f"{s['peak_joint_torque_Nm'][j]:15.1f}{s['peak_motor_torque_Nm'][j]:15.1f}")
    p = s["sync_period_ms"]
    lines.append(f"bus cycle: SYNC period p50 {p['p50']:.2f} ms, p99 {p['p99']:.2f} ms, max {p['max']:.1f} ms; "
                 f"cycles skipped {s['cycles_skipped']}{skipped_by(s)}; "
                 f"TPDO1s past the read window {s['feedback_late']}; "
                 f"bus {s['bus']} x {s.get('buses', 1)}\n"
                 f"measurement -> command (SYNC -> RPDO1) p50 {s['command_age_ms']['p50']:.2f} ms, p99 "
                 f"{s['command_age_ms']['p99']:.2f} ms, max {s['command_age_ms']['max']:.1f} ms; "
                 f"graph CPU {s.get('cpu', {}).get('cores', float('nan')):.2f} cores\n"
                 "cycle phases p50/p99 ms: " + ", ".join(f"{k} {v['p50']:.2f}/{v['p99']:.2f}"
                                                       for k, v in s.get("cycle_phases_ms", {}).items()) + "\n"
                 f"driver: {s['commands_rejected']} commands rejected, {s['expired_command_cycles']} module-cycles "
                 f"at zero torque because the command had expired; faults: {s['faults'] or 'none'}")
    rec = s.get("recording")
    if rec:
        lines.append(f"recorded: bag/ ({rec.get('bag_messages', 0)} messages), can.log ({rec['can_frames']} frames)"
                     + ("; ERRORS: " + "; ".join(rec["errors"]) if rec["errors"] else "; nothing lost"))
    return "\n".join(lines)


def _interrupt(_signum, _frame):
    """SIGTERM as Ctrl-C (a KeyboardInterrupt in the main thread): a `kill` of the demo, or the end of
    a job that runs it, stops the graph instead of leaving its processes walking."""
    raise KeyboardInterrupt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="exo-demo", description="simulated walk on the full node graph")
    ap.add_argument("--strides", type=int, default=5)
    ap.add_argument("--speed", type=float, default=0.8, help="m/s")
    ap.add_argument("--out", type=Path, default=Path("out/demo"))
    ap.add_argument("--bus", choices=("vcan", "virtual"), default=None, help="default: vcan0 if present")
    ap.add_argument("--profile", choices=graph_profile.names(), default="simulation",
                    help="the graph's rate and timeouts (exo_common/config/graph.yaml; default: simulation)")
    ap.add_argument("--rate", type=float, default=None,
                    help="control rate Hz (default: the profile's; simulation: the parameter files' 500 with "
                         ">= 4 cores, else 250)")
    ap.add_argument("--buses", type=int, choices=(1, 2), default=1,
                    help="CAN buses: 2 = one per leg (two channels), needed for 1 kHz")
    ap.add_argument("--no-record", action="store_true", help="no bag, CAN log or figures")
    ap.add_argument("--panel", action="store_true", help="serve the operator panel during the walk")
    ap.add_argument("--panel-port", type=int, default=8080, help="the panel's TCP port on 127.0.0.1 (default 8080)")
    ap.add_argument("--hold", action="store_true", help="after the strides keep the graph standing until Ctrl-C")
    args = ap.parse_args(argv)
    if args.strides < 1:
        ap.error("--strides must be at least 1")
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        s = run(args.strides, args.speed, args.out, args.bus, args.rate, record=not args.no_record,
                buses=args.buses, profile=args.profile, panel_port=args.panel_port if args.panel else None,
                hold=args.hold)
    except RuntimeError as exc:
        print(f"exo-demo: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:   # run() stopped the graph on the way out
        print("exo-demo: interrupted: the graph is stopped; no summary of an unfinished walk", file=sys.stderr)
        return 130
    print(format_table(s))
    print(f"exo-demo: wrote {args.out}/summary.json" + (f", {', '.join(s['figures'])} and csv/ (from the bag)"
                                                         if s["figures"] else ""))
    why = s["verdict"]["reasons"]
    print(f"exo-demo: FAILED: {'; '.join(why)}" if why else
          f"exo-demo: the walk met its bounds (no fault, tracking RMS < {TRACKING_BOUND_DEG:g} deg on every joint"
          + (", nothing lost in the recording)" if s.get("recording") else ")"))
    return 1 if why else 0


if __name__ == "__main__":
    sys.exit(main())
