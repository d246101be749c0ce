"""exo-plot: figures and CSV tables of a walk from its bag (any bag the recorder wrote, a recovered one too).

    exo-plot BAG [--out DIR] [--namespace NS]   (DIR defaults to BAG/../plots; NS: the graph's, exo)

The bag is read with rosbags' AnyReader (metadata.yaml and every split file). Time axes: seconds
from the bag's first message, on the log time (the recorder's receive time). Figures (PNG):
  walk_angles.png    reference (/exo/reference) vs measured (/exo/joint_states) joint angles, deg
  walk_torques.png   feed-forward (reference effort) and measured joint torque (/exo/joint_states) -- the
                     paper's Figs. 11-12 from a run -- and the module torques (/exo/motor_states), N m
  module_speeds.png  module output speeds (/exo/motor_states velocity), rad/s -- the paper's Fig. 14
  loop_timing.png    inter-arrival of /exo/reference and /exo/motor_states; the controller's period
                     and the driver's measurement -> command delay from /diagnostics, ms
  modules.png        module temperatures (deg C) and the level of every /diagnostics status on a time
                     line (OK / WARN / ERROR / STALE), with the fault messages
CSV: DIR/csv/<topic>.csv, one row per message (t_s = log time since the epoch, stamp_s = header).
A figure whose topics are not in the bag is left out and said so. The topics are the graph's
(exo_common.contract) in its namespace, /exo unless told otherwise (a graph started with another).
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import matplotlib
import numpy as np
from rosbags.highlevel import AnyReader

from exo_common import contract, diagnostics
from exo_common.stamps import stamp_s

from .bag import closed_bag_problem

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

LEVELS = diagnostics.NAMES
LEVEL_COLORS = {0: "tab:green", 1: "gold", 2: "tab:red", 3: "0.6"}


def read(bag: Path) -> dict[str, list[tuple[float, object]]]:
    """topic -> [(log time s since the epoch, deserialized message)] of every message in the bag."""
    out: dict[str, list] = {}
    with AnyReader([Path(bag)]) as reader:
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns * 1e-9, reader.deserialize(raw, conn.msgtype)))
    return out


# -- CSV ---------------------------------------------------------------------------------------
def _rows(msgs) -> tuple[list[str], list[list]]:
    """Header and rows of one topic's messages, by message type; ([], []) for a type not tabulated."""
    t0, m0 = msgs[0]
    kind = type(m0).__name__
    if kind == "sensor_msgs__msg__JointState":
        head = ["t_s", "stamp_s"] + [f"{n}/{f}" for n in m0.name for f in ("position", "velocity", "effort")]
        return head, [[t, stamp_s(m.header)] + [v for i in range(len(m.name)) for v in (
            _at(m.position, i), _at(m.velocity, i), _at(m.effort, i))] for t, m in msgs]
    if kind == "trajectory_msgs__msg__JointTrajectory":
        head = ["t_s", "stamp_s"] + [f"{n}/{f}" for n in m0.joint_names
                                     for f in ("position", "velocity", "acceleration", "effort")]
        rows = []
        for t, m in msgs:
            p = m.points[0] if len(m.points) else None
            rows.append([t, stamp_s(m.header)] + [v for i in range(len(m.joint_names)) for v in (
                (_at(p.positions, i), _at(p.velocities, i), _at(p.accelerations, i), _at(p.effort, i))
                if p is not None else (np.nan,) * 4)])
        return head, rows
    if kind == "std_msgs__msg__Float64MultiArray":
        labels = m0.layout.dim[0].label.split(",") if len(m0.layout.dim) else []
        n = len(m0.data)
        names = labels if len(labels) == n else [f"data_{i}" for i in range(n)]
        return ["t_s"] + names, [[t] + list(m.data) for t, m in msgs]
    if kind == "diagnostic_msgs__msg__DiagnosticArray":
        return (["t_s", "stamp_s", "name", "level", "message", "values"],
                [[t, stamp_s(m.header), s.name, LEVELS.get(int(s.level), s.level), s.message,
                  ";".join(f"{kv.key}={kv.value}" for kv in s.values)] for t, m in msgs for s in m.status])
    return [], []


def _at(seq, i):
    return float(seq[i]) if i < len(seq) else np.nan


def write_csv(data: dict, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, msgs in data.items():
        head, rows = _rows(msgs)
        if not head:
            print(f"exo-plot: {topic}: {type(msgs[0][1]).__name__} is not tabulated; no CSV", file=sys.stderr)
            continue
        path = out / (topic.strip("/").replace("/", "__") + ".csv")
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(head)
            w.writerows(rows)
        written.append(path)
    return written


# -- figures -----------------------------------------------------------------------------------
def _joint_series(msgs, field: str):
    """(t, names, values[n, joints]) of JointState messages' ``field``."""
    names = list(msgs[0][1].name)
    t = np.array([tt for tt, _ in msgs])
    v = np.array([[_at(getattr(m, field), i) for i in range(len(names))] for _, m in msgs])
    return t, names, v


def _reference_series(msgs, field: str):
    names = list(msgs[0][1].joint_names)
    keep = [(t, m.points[0]) for t, m in msgs if len(m.points)]
    return (np.array([t for t, _ in keep]), names,
            np.array([[_at(getattr(p, field), i) for i in range(len(names))] for _, p in keep]))


def _per_joint(names, draw, unit: str, title: str, path: Path) -> Path:
    """One panel per joint, ``draw(ax, joint_index)`` in each; saved as ``path``."""
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.2 * len(names)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for i, (ax, j) in enumerate(zip(axes, names)):
        draw(ax, i)
        ax.set_ylabel(f"{j} ({unit})")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _diag_values(data, name: str, key: str):
    """(t, value) of one key of one /diagnostics status over the bag."""
    pts = [(t, kv.value) for t, m in data.get(contract.DIAGNOSTICS, []) for s in m.status if s.name == name
           for kv in s.values if kv.key == key]
    t = np.array([p[0] for p in pts])
    v = np.array([float(p[1]) if p[1] not in ("", "nan", "never") else np.nan for p in pts])
    return t, v


def figures(data: dict, out: Path, span: tuple[float, float] | None = None,
            namespace: str = contract.NAMESPACE) -> list[Path]:
    """The figures the bag's topics (the graph's in ``namespace``) allow; ``span`` (epoch s) is
    shaded grey (the evaluated walk)."""
    out.mkdir(parents=True, exist_ok=True)
    ref, js, ms = (contract.resolve(t, namespace) for t in (contract.REFERENCE, contract.JOINT_STATES,
                                                             contract.MOTOR_STATES))
    t0 = min(msgs[0][0] for msgs in data.values())
    made = []

    def shade(ax):
        if span:
            ax.axvspan(span[0] - t0, span[1] - t0, color="0.93", zorder=0)

    have = lambda *topics: all(t in data for t in topics)   # noqa: E731
    if have(ref, js):
        tr, names, qr = _reference_series(data[ref], "positions")
        ffr = _reference_series(data[ref], "effort")[2]
        tj, _, q = _joint_series(data[js], "position")
        tau = _joint_series(data[js], "effort")[2]

        def angles(ax, i):
            ax.plot(tr - t0, np.rad2deg(qr[:, i]), "k--", lw=1, label="reference")
            ax.plot(tj - t0, np.rad2deg(q[:, i]), "C0", lw=1, label="measured")
            shade(ax)

        def torques(ax, i):
            ax.plot(tr - t0, ffr[:, i], "k--", lw=1, label="feed-forward (model)")
            ax.plot(tj - t0, tau[:, i], "C1", lw=1, label="joint torque (measured)")
            shade(ax)
        made.append(_per_joint(names, angles, "deg", "Joint angles: reference vs measured", out / "walk_angles.png"))
        if ms in data:
            tm, mnames, taum = _joint_series(data[ms], "effort")
            mi = {n: k for k, n in enumerate(mnames)}

            def torques_and_modules(ax, i):
                torques(ax, i)
                k = mi.get(contract.motor_name(names[i]))
                if k is not None:
                    ax.plot(tm - t0, taum[:, k], "C2", lw=0.8, label="module torque (measured)")
            made.append(_per_joint(names, torques_and_modules, "N m", "Torques (paper Figs. 11-12 from a run)",
                                   out / "walk_torques.png"))
    else:
        print(f"exo-plot: no {ref} or {js}: no angle and torque figures", file=sys.stderr)
    if have(ms):
        tm, mnames, w = _joint_series(data[ms], "velocity")

        def speeds(ax, i):
            ax.plot(tm - t0, w[:, i], "C3", lw=0.8, label="module output speed (measured)")
            shade(ax)
        made.append(_per_joint(mnames, speeds, "rad/s", "Module speeds (paper Fig. 14 from a run)",
                               out / "module_speeds.png"))
    made.append(_timing(data, t0, out / "loop_timing.png", (ref, ms)))
    if have(contract.DIAGNOSTICS):
        made.append(_modules(data, t0, out / "modules.png"))
    return made


def _timing(data, t0, path, topics) -> Path:
    """``topics``: the reference's and the motor states' (fully qualified)."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for topic, color in zip(topics, ("C0", "C1")):
        if topic in data:
            t = np.array([tt for tt, _ in data[topic]])
            a1.plot(t[1:] - t0, np.diff(t) * 1e3, color, lw=0.6, label=f"{topic} inter-arrival")
    a1.set_ylabel("ms")
    a1.set_yscale("log")
    a1.legend(fontsize=8)
    a1.set_title("Loop timing")
    for name, key, label in ((contract.CONTROLLER_STATUS, "period_p99_ms", "controller period p99"),
                             (contract.CONTROLLER_STATUS, "period_max_ms", "controller period max")):
        t, v = _diag_values(data, name, key)
        if t.size:
            a2.plot(t - t0, v, lw=1, label=label)
    buses = sorted({s.name for _, m in data.get(contract.DIAGNOSTICS, []) for s in m.status
                    if contract.is_driver_bus_status(s.name)})
    for name in buses:
        t, v = _diag_values(data, name, "command_age_p99_ms")
        if t.size:
            a2.plot(t - t0, v, lw=1, label=f"measurement -> command p99 (bus {contract.bus_of_status(name)})")
    a2.set_ylabel("ms (last diagnostics window)")
    a2.set_xlabel("time (s)")
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _modules(data, t0, path) -> Path:
    diag = data[contract.DIAGNOSTICS]
    names = sorted({s.name for _, m in diag for s in m.status})
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 3 + 0.35 * len(names)), sharex=True,
                                 gridspec_kw={"height_ratios": [1, max(1.0, 0.12 * len(names))]})
    for name in names:
        t, v = _diag_values(data, name, "temperature_c")
        if t.size:
            a1.plot(t - t0, v, lw=1, label=name.split(": ")[-1])
    a1.set_ylabel("temperature (deg C)")
    a1.set_title("Modules: temperature; /diagnostics levels (faults named)")
    if a1.lines:
        a1.legend(fontsize=8)
    faults = []
    for row, name in enumerate(names):
        pts = [(t, int(s.level), s.message) for t, m in diag for s in m.status if s.name == name]
        for (t, level, msg), nxt in zip(pts, pts[1:] + [None]):
            t_end = nxt[0] if nxt else t + 0.5
            a2.barh(row, t_end - t, left=t - t0, color=LEVEL_COLORS.get(level, "k"), height=0.8)
        prev = 0
        for t, level, msg in pts:
            if level == 2 and prev != 2:
                faults.append((t, name, msg))
            prev = level
    for t, name, msg in faults[:12]:
        a2.annotate(msg[:40], (t - t0, names.index(name)), fontsize=7, color="darkred")
    a2.set_yticks(range(len(names)), [f"driver: {contract.driver_status_subject(n)}" if contract.is_driver_status(n)
                                      else n for n in names], fontsize=8)
    a2.set_xlabel("time (s)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in LEVEL_COLORS.values()]
    a2.legend(handles, LEVELS.values(), fontsize=7, loc="upper right", ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_bag(bag: Path, out: Path, span: tuple[float, float] | None = None,
             namespace: str = contract.NAMESPACE) -> dict:
    data = read(bag)
    if not data:
        raise ValueError(f"{bag}: the bag holds no messages")
    return {"figures": figures(data, out, span, namespace), "csv": write_csv(data, out / "csv"),
            "messages": {t: len(m) for t, m in data.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="exo-plot", description="figures and CSV of a walk from its bag")
    ap.add_argument("bag", type=Path)
    ap.add_argument("--out", type=Path, default=None, help="default: BAG/../plots")
    ap.add_argument("--namespace", default=contract.NAMESPACE,
                    help=f"the recorded graph's ROS namespace (default {contract.NAMESPACE})")
    args = ap.parse_args(argv)
    out = args.out or args.bag.resolve().parent / "plots"
    problem = closed_bag_problem(args.bag)
    if problem:
        print(f"exo-plot: {problem}", file=sys.stderr)
        return 1
    try:
        r = plot_bag(args.bag, out, namespace=args.namespace)
    except ValueError as exc:
        print(f"exo-plot: {exc}", file=sys.stderr)
        return 1
    print(f"exo-plot: {sum(r['messages'].values())} messages of {len(r['messages'])} topics; wrote "
          f"{', '.join(p.name for p in r['figures'])} and {len(r['csv'])} CSV files in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
