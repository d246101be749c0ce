"""PNG figures of the model report, analogous to the paper's Figs. 4, 11-14 (matplotlib, Agg)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .gait import DOUBLE  # noqa: E402


def _shade_double_support(ax, t, support):
    ds = support == DOUBLE
    edges = np.flatnonzero(np.diff(np.r_[0, ds.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color="0.9", zorder=0)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def ankle_workspace(ws: dict, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 6))
    sc = ax.scatter(ws["forward_m"].ravel(), ws["up_m"].ravel(), s=3,
                    c=np.rad2deg(ws["hip_rad"]).ravel(), cmap="viridis")
    for k in (0, -1):  # boundary curves at the knee limits
        ax.plot(ws["forward_m"][:, k], ws["up_m"][:, k], "k-", lw=1)
    ax.plot(0, 0, "r+", ms=12, label="hip joint")
    fig.colorbar(sc, ax=ax, label="swing hip angle (deg)")
    ax.set(xlabel="forward of the hip (m)", ylabel="above the hip (m)", aspect="equal",
           title="Swing-ankle workspace (Table 1 motion ranges)")
    ax.legend(loc="lower left")
    return _save(fig, path)


def joint_torque(cycle, joint: str, path: Path, title: str) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for leg, style in (("left", "C0"), ("right", "C1")):
        i = cycle.column(f"{leg}_{joint}")
        axes[0].plot(cycle.t, cycle.torque[:, i], style, label=f"{leg} {joint} (joint)")
        axes[1].plot(cycle.t, cycle.motor_torque[:, i], style, label=f"{leg} {joint} module output")
    for ax in axes:
        _shade_double_support(ax, cycle.t, cycle.support)
        ax.axhline(0, color="k", lw=0.5)
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set(ylabel="joint torque (N m)", title=title + " (grey: double support)")
    axes[1].set(ylabel="module torque (N m)", xlabel="time from right heel strike (s)")
    return _save(fig, path)


def torso_com(t, forward, up, path: Path, speed: float) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(8, 6))
    axes[0].plot(t, forward, label="torso COM")
    axes[0].plot(t, forward[0] + speed * (t - t[0]), "k--", lw=0.8, label=f"{speed:.2f} m/s")
    axes[0].set(ylabel="forward (m)", title="Torso centre of mass, sagittal plane")
    axes[0].legend()
    axes[1].plot(t, up)
    axes[1].set(ylabel="height (m)", xlabel="time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, path)


def module_speed(cycle, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, style in (("left_hip", "C0-"), ("right_hip", "C1-"), ("left_knee", "C0--"),
                        ("right_knee", "C1--")):
        i = cycle.column(name)
        ax.plot(cycle.t, cycle.motor_speed[:, i] * 60 / (2 * np.pi), style, label=f"{name} module")
    _shade_double_support(ax, cycle.t, cycle.support)
    ax.set(xlabel="time from right heel strike (s)", ylabel="module output speed (rpm)",
           title="Motor-reduction module speeds")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def torque_speed(cycle, envelopes: dict, path: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, mod in zip(axes, ("hip", "knee")):
        for leg in ("left", "right"):
            i = cycle.column(f"{leg}_{mod}")
            ax.plot(cycle.motor_speed[:, i], cycle.motor_torque[:, i], ".", ms=2, label=leg)
        edges, tq = envelopes[mod]
        ax.step(np.r_[0, edges], np.r_[tq[0], tq], "k-", where="pre", label="required envelope")
        ax.set(title=f"{mod} module", xlabel="speed (rad/s)", ylabel="torque (N m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def knee_linkage_map(linkage, path: Path) -> Path:
    knee = np.deg2rad(np.linspace(0, -90, 181))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].plot(np.rad2deg(knee), np.rad2deg(linkage.motor_angle(knee)), label="module output")
    axes[0].plot(np.rad2deg(knee), np.rad2deg(linkage.crank_angle(knee)), label="rod AF")
    axes[0].axvline(-68, color="k", ls=":", lw=0.8)
    axes[0].set(xlabel="knee angle (deg)", ylabel="angle (deg)", title="Knee linkage map")
    axes[0].legend()
    axes[1].plot(np.rad2deg(knee), linkage.ratio(knee), label="d theta_k / d alpha_k")
    ax2 = axes[1].twinx()
    ax2.plot(np.rad2deg(knee), np.rad2deg(linkage.transmission_angle(knee)), "C1", label="transmission")
    axes[1].set(xlabel="knee angle (deg)", ylabel="ratio")
    ax2.set(ylabel="transmission angle (deg)")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, path)


def model_comparison(curves: dict, path: Path, title: str) -> Path:
    """Hip and knee of both legs over the right cycle: the paper's model, the ground model and the
    published moments (published_comparison.comparison_curves), double support shaded."""
    from .gait import JOINT_NAMES

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    ph = curves["phase"]
    for r, joint in enumerate(("hip", "knee")):
        for c, leg in enumerate(("left", "right")):
            ax, i = axes[r, c], JOINT_NAMES.index(f"{leg}_{joint}")
            ax.plot(ph, curves["ground_paper"][:, i], "C3-", label="paper model (pinned ankle)")
            ax.plot(ph, curves["ground"][:, i], "C0-", label="ground model (human + exo)")
            ax.plot(ph, curves["ground_bare"][:, i], "C0:", label="ground model, bare subject")
            ax.plot(ph, curves["published"][:, i], "k--", label="published moment x subject mass")
            _shade_double_support(ax, ph, curves["support"])
            ax.axhline(0, color="k", lw=0.5)
            ax.grid(alpha=0.3)
            ax.set(title=f"{leg} {joint}", ylabel="torque (N m, + flexion / extension)" if c == 0 else None)
    for ax in axes[1]:
        ax.set(xlabel="phase of the right cycle (right heel strike = 0)")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(title + " (grey: double support)")
    return _save(fig, path)
