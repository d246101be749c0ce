"""Motor commands from a sensor_msgs/JointState on /exo/motor_commands (the driver node alone,
without the composed controller), checked whole before any reaches the driver (rclpy-free).

The message: ``name`` module names (exo_common.contract.MOTORS, any order, each once), ``effort``
motor-side torque N m (one per name, required), ``position`` motor-side target rad (one per name,
or none: 0 rad, the CSP target the CST mode ignores), ``velocity`` not used (none, or one per name,
finite), ``header.stamp`` the time of the motor states the command was computed from. A message is
taken whole or refused whole, with a one-line reason: never a part of its modules.
"""
from __future__ import annotations

import math


class CommandRefused(ValueError):
    """A motor-command message refused whole; the text says why."""


def from_joint_state(msg, known, age_s: float, stale_s: float) -> list[tuple[str, float, float]]:
    """[(module, position rad, torque N m)] of ``msg`` (duck-typed JointState), for the modules
    ``known``; ``age_s`` s since its stamp (NaN: no stamp), ``stale_s`` the oldest taken. Raises
    CommandRefused for: no stamp, older than ``stale_s`` or more than ``stale_s`` in the future (a
    clock apart), no names, unknown or repeated names, lists of the wrong length, NaN or inf."""
    if not math.isfinite(age_s) or age_s > stale_s:
        raise CommandRefused(f"computed from motor states {age_s:.3f} s old (limit {stale_s} s)")
    if age_s < -stale_s:
        raise CommandRefused(f"stamped {-age_s:.3f} s in the future: are the clocks of the hosts apart?")
    names = list(msg.name)
    if not names:
        raise CommandRefused("no module names")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise CommandRefused(f"unknown names {unknown}; expected {list(known)}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise CommandRefused(f"names given twice {twice}")
    n = len(names)
    lists = {"position": list(msg.position), "velocity": list(msg.velocity), "effort": list(msg.effort)}
    for field, values in lists.items():
        if len(values) != n and not (field != "effort" and not values):
            need = f"{n} entries" if field == "effort" else f"{n} entries or none"
            raise CommandRefused(f"{field} must have {need}, got {len(values)}")
    if not all(math.isfinite(v) for values in lists.values() for v in values):
        raise CommandRefused("NaN or inf in position/velocity/effort")
    pos = lists["position"] or [0.0] * n
    return list(zip(names, pos, lists["effort"]))
