"""``exo-model`` command line: ``exo-model report --speed 0.8 --load ground --out DIR``.

``--load`` chooses the model the requirements are computed from: ``ground`` (default, the ground
reaction in the model) or ``ground_paper`` (the paper's pinned-ankle models). Writes
DIR/summary.json (module and joint requirements, reference ranges, knee-linkage end points, the
load, ``left_cycle_offset``, and ``published_comparison``: r / RMS / peak ratio of the models
against the data set's published moments), 
DIR/cycle.csv (time series over one gait cycle), DIR/ankle_workspace.csv, DIR/torso_com.csv,
DIR/torque_speed_envelope.csv and PNG figures analogous to the paper's Figs. 4, 11, 12, 13, 14 plus
model_comparison.png (paper model, ground model, published moments), and prints a short table.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from exo_common import contract

from . import kinematics, params, plots, published_comparison
from .gait import JOINT_NAMES, LEFT_PHASE_OFFSET, SUPPORT_NAMES, GaitReference
from .ground_loads import MeasuredLoads
from .knee_linkage import KneeLinkage
from .requirements import MODULES, check_load, compute_cycle, summarize, torque_speed_envelope
from .segments import total_mass
from .torso_path import torso_com_path


def _write_csv(path: Path, header, rows):
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def build_report(speed: float, out: Path, samples: int = 1000, param_file=None, load: str = "ground") -> dict:
    p = params.load(param_file)
    check_load(load)
    ref = GaitReference.from_parameters(p, speed=speed)
    out.mkdir(parents=True, exist_ok=True)
    linkage = KneeLinkage.from_parameters(p)
    cycle = compute_cycle(ref, p, n=samples, linkage=linkage, load=load)
    summary = summarize(cycle)
    summary["load"] = load
    summary["left_cycle_offset"] = LEFT_PHASE_OFFSET
    summary["left_cycle_offset_from_pelvis_tilt"] = MeasuredLoads(p).left_offset_from_pelvis_tilt()
    curves = published_comparison.comparison_curves(p)
    summary["published_comparison"] = {
        "speed_m_s": float(p["gait"]["source_speed_m_s"]), "subject_mass_kg": float(p["subject"]["mass_kg"]),
        **published_comparison.compare(curves),
        "steps_at_support_switches_Nm": {
            k: {ev: dict(zip(JOINT_NAMES, map(float, v))) for ev, v in per.items()}
            for k, per in published_comparison.event_steps(
                curves, GaitReference.from_parameters(p, speed=float(p["gait"]["source_speed_m_s"])).events).items()}}
    # the reference as followed (after the Table 1 limits), both legs pooled
    summary["reference_range_deg"] = {mod: summary["joints"][mod]["range_deg"] for mod in MODULES}
    summary["knee_linkage"] = {"assist_range": linkage.endpoints(),
                               "motion_range": linkage.endpoints(0.0, np.deg2rad(-90.0)),
                               "l_EF_m": linkage.l_EF}
    t_com, fwd, up = torso_com_path(ref, p)
    summary["gait"] = {"speed_m_s": speed, "stride_time_s": ref.stride_time,
                       "cadence_steps_per_min": ref.cadence, "events_phase": ref.events,
                       "clipped_to_assist_range": ref.clip_report,
                       "torso_com_mean_speed_m_s": float((fwd[-1] - fwd[0]) / (t_com[-1] - t_com[0])),
                       "torso_com_vertical_excursion_m": float(up.max() - up.min())}
    summary["system_mass_kg"] = total_mass(p)

    header = ["t_s", "phase", "support"]
    cols = []
    for name in JOINT_NAMES:
        header += [f"{name}_angle_rad", f"{name}_speed_rad_s", f"{name}_torque_Nm"]
        cols += [cycle.angle[:, cycle.column(name)], cycle.speed[:, cycle.column(name)],
                 cycle.torque[:, cycle.column(name)]]
    for name in contract.JOINTS:   # the actuated joints (a module each)
        header += [f"{name}_module_angle_rad", f"{name}_module_speed_rad_s", f"{name}_module_torque_Nm"]
        i = cycle.column(name)
        cols += [cycle.motor_angle[:, i], cycle.motor_speed[:, i], cycle.motor_torque[:, i]]
    rows = [[f"{cycle.t[k]:.5f}", f"{cycle.phase[k]:.5f}", SUPPORT_NAMES[int(cycle.support[k])]]
            + [f"{c[k]:.6g}" for c in cols] for k in range(len(cycle.t))]
    _write_csv(out / "cycle.csv", header, rows)

    ws = kinematics.ankle_workspace(p)
    _write_csv(out / "ankle_workspace.csv", ["hip_deg", "knee_deg", "forward_m", "up_m"],
               zip(np.rad2deg(ws["hip_rad"]).ravel().round(3), np.rad2deg(ws["knee_rad"]).ravel().round(3),
                   ws["forward_m"].ravel().round(6), ws["up_m"].ravel().round(6)))
    _write_csv(out / "torso_com.csv", ["t_s", "forward_m", "up_m"],
               zip(t_com.round(5), fwd.round(6), up.round(6)))
    envelopes, env_rows = {}, []
    for mod in MODULES:
        idx = [cycle.column(f"{l}_{mod}") for l in ("left", "right")]
        envelopes[mod] = torque_speed_envelope(cycle.motor_speed[:, idx], cycle.motor_torque[:, idx])
        env_rows += [[mod, f"{s:.4f}", f"{tq:.3f}"] for s, tq in zip(*envelopes[mod])]
        summary["modules"][mod]["envelope"] = [[float(s), float(tq)] for s, tq in zip(*envelopes[mod])]
    _write_csv(out / "torque_speed_envelope.csv", ["module", "speed_rad_s", "max_abs_torque_Nm"], env_rows)

    figures = [plots.ankle_workspace(ws, out / "fig04_ankle_workspace.png"),
               plots.joint_torque(cycle, "hip", out / "fig11_hip_torque.png", "Hip torque"),
               plots.joint_torque(cycle, "knee", out / "fig12_knee_torque.png", "Knee torque"),
               plots.torso_com(t_com, fwd, up, out / "fig13_torso_com.png", speed),
               plots.module_speed(cycle, out / "fig14_module_speed.png"),
               plots.torque_speed(cycle, envelopes, out / "torque_speed_envelope.png"),
               plots.knee_linkage_map(linkage, out / "knee_linkage_map.png"),
               plots.model_comparison(curves, out / "model_comparison.png",
                                      f"Joint torques at {p['gait']['source_speed_m_s']} m/s against the published moments")]
    summary["figures"] = [f.name for f in figures]
    with open(out / "summary.json", "w", encoding="utf-8") as fh:
        json.dump(summary, fh, indent=2)
    return summary


def format_table(summary: dict) -> str:
    lines = [f"model: {summary['load']}", f"{'':14s}{'peak N m':>10s}{'RMS N m':>10s}{'peak rad/s':>12s}{'peak rpm':>10s}{'peak W':>9s}"]
    for side, label in (("joints", "joint"), ("modules", "module")):
        for mod in MODULES:
            s = summary[side][mod]
            lines.append(f"{mod + ' ' + label:14s}{s['peak_torque_Nm']:10.1f}{s['rms_torque_Nm']:10.1f}"
                         f"{s['peak_speed_rad_s']:12.2f}{s['peak_speed_rpm']:10.1f}{s['peak_power_W']:9.0f}")
    k = summary["knee_linkage"]["assist_range"]
    g = summary["gait"]
    lines.append(f"knee linkage: knee {k['knee_deg'][0]:.0f} -> {k['knee_deg'][1]:.0f} deg gives module "
                 f"{k['motor_deg'][0]:.1f} -> {k['motor_deg'][1]:.1f} deg, rod AF "
                 f"{k['crank_AF_deg'][0]:.1f} -> {k['crank_AF_deg'][1]:.1f} deg")
    lines.append(f"gait: {g['speed_m_s']:.2f} m/s, stride {g['stride_time_s']:.3f} s, cadence "
                 f"{g['cadence_steps_per_min']:.1f} steps/min; torso COM mean speed "
                 f"{g['torso_com_mean_speed_m_s']:.3f} m/s")
    clipped = {n: r for n, r in g["clipped_to_assist_range"].items() if r["clipped_fraction"] > 0}
    for n, r in clipped.items():
        lines.append(f"reference clipped to the Table 1 assist range: {n} over "
                     f"{100 * r['clipped_fraction']:.1f} % of the cycle, by up to {r['max_excess_deg']:.2f} deg")
    lines.append(f"against the published moments at {summary['published_comparison']['speed_m_s']} m/s:")
    lines.append(published_comparison.format_table(summary["published_comparison"]))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="exo-model", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    rp = sub.add_parser("report", help="motor-module requirements over a gait cycle")
    rp.add_argument("--speed", type=float, default=None, help="walking speed, m/s (default: parameter file)")
    rp.add_argument("--out", type=Path, default=Path("out/report"), help="output directory")
    rp.add_argument("--samples", type=int, default=1000, help="samples over the gait cycle")
    rp.add_argument("--params", type=Path, default=None, help="parameter file (default: the package's)")
    rp.add_argument("--load", default="ground", help="model: ground (default) or ground_paper")
    args = ap.parse_args(argv)
    speed = args.speed if args.speed is not None else params.load(args.params)["gait"]["speed_m_s"]
    try:
        summary = build_report(float(speed), args.out, args.samples, args.params, args.load)
    except ValueError as exc:
        print(f"exo-model: {exc}", file=sys.stderr)
        return 2
    print(format_table(summary))
    print(f"wrote {args.out}/summary.json, CSV series and {len(summary['figures'])} figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
