"""PNG plots of a simulated walk: reference vs measured joint angles, and torques."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def walk(c, t_from: float, t_to: float, out: Path):
    t_ref = np.array([r[0] for r in c.ref])
    q_ref = np.rad2deg(np.array([r[1] for r in c.ref]))
    t_js = np.array([r[0] for r in c.js])
    q = np.rad2deg(np.array([r[1] for r in c.js]))
    tau_j = np.array([r[2] for r in c.js])
    t_ms = np.array([r[0] for r in c.ms])
    tau_m = np.array([r[1] for r in c.ms])
    t0 = t_ref[0]
    figs = []
    fig, axes = plt.subplots(len(c.joints), 1, figsize=(10, 2.2 * len(c.joints)), sharex=True)
    for i, (ax, j) in enumerate(zip(axes, c.joints)):
        ax.plot(t_ref - t0, q_ref[:, i], "k--", lw=1, label="reference")
        ax.plot(t_js - t0, q[:, i], "C0", lw=1, label="measured")
        ax.axvspan(t_from - t0, t_to - t0, color="0.93", zorder=0)
        ax.set_ylabel(f"{j} (deg)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("Joint angles: reference vs measured (grey: evaluated walk)")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out / "walk_angles.png", dpi=110)
    plt.close(fig)
    figs.append(out / "walk_angles.png")
    fig, axes = plt.subplots(len(c.joints), 1, figsize=(10, 2.2 * len(c.joints)), sharex=True)
    for i, (ax, j) in enumerate(zip(axes, c.joints)):
        ax.plot(t_js - t0, tau_j[:, i], "C1", lw=1, label="joint torque (measured)")
        ax.plot(t_ms - t0, tau_m[:, i], "C2", lw=1, label="module torque (measured)")
        ax.set_ylabel(f"{j} (N m)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("Torques")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out / "walk_torques.png", dpi=110)
    plt.close(fig)
    figs.append(out / "walk_torques.png")
    return figs
