"""PNG plots of a simulated walk: reference vs measured joint angles, and torques."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def walk(c, t_from: float, t_to: float, out: Path):
    # each Collector property builds its list from every message received: read them once
    ref, js, ms = c.ref, c.js, c.ms
    t_ref = np.array([r[0] for r in ref])
    q_ref = np.rad2deg(np.array([r[1] for r in ref]))
    t_js = np.array([r[0] for r in js])
    q = np.rad2deg(np.array([r[1] for r in js]))
    tau_j = np.array([r[2] for r in js])
    t_ms = np.array([r[0] for r in ms])
    tau_m = np.array([r[1] for r in ms])
    t0 = t_ref[0]

    def angles(ax, i):
        ax.plot(t_ref - t0, q_ref[:, i], "k--", lw=1, label="reference")
        ax.plot(t_js - t0, q[:, i], "C0", lw=1, label="measured")
        ax.axvspan(t_from - t0, t_to - t0, color="0.93", zorder=0)

    def torques(ax, i):
        ax.plot(t_js - t0, tau_j[:, i], "C1", lw=1, label="joint torque (measured)")
        ax.plot(t_ms - t0, tau_m[:, i], "C2", lw=1, label="module torque (measured)")

    return [_per_joint(c.joints, angles, "deg", "Joint angles: reference vs measured (grey: evaluated walk)",
                       out / "walk_angles.png"),
            _per_joint(c.joints, torques, "N m", "Torques", out / "walk_torques.png")]


def _per_joint(joints, draw, unit: str, title: str, path: Path) -> Path:
    """One panel per joint, ``draw(ax, joint_index)`` in each; saved as ``path``."""
    fig, axes = plt.subplots(len(joints), 1, figsize=(10, 2.2 * len(joints)), sharex=True)
    for i, (ax, j) in enumerate(zip(axes, joints)):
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
