"""Remove the shared-memory files that Fast DDS processes killed mid-run left behind (test
equipment; what ``fastdds shm clean`` does, which the PyPI wheels do not ship).

Fast DDS's shared-memory transport keeps, in /dev/shm, a segment per participant
(``fastrtps_<16 chars>``) and a port per listening port (``fastrtps_port<N>`` with its mutex
``sem.fastrtps_port<N>_mutex``). Beside each is a lock file (``..._el`` or ``..._sl``) that its
owner holds locked (flock) while it lives: a lock file that nobody holds belongs to a dead process.
The fault tests SIGKILL ROS processes, so every run leaves some; a writer that finds a port of a
dead reader runs its port health check (up to 1 s) and holds its publication meanwhile
(docs/known-issues.md). The files are removed at the start and the end of a test session.

    python tests/fastdds_shm.py [DIR]     # prints what it removed
"""
from __future__ import annotations

import fcntl
import os
import re
import sys
from pathlib import Path

SHM_DIR = Path("/dev/shm")
_LOCK = re.compile(r"^fastrtps_(?P<port>port\d{1,5}|[0-9a-z]{16})(?P<kind>_el|_sl)$")


def _held(path: Path) -> bool:
    """Whether a live process holds ``path`` locked (an exclusive flock of ours is refused)."""
    try:
        with open(path, "ab") as f:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)   # released when f closes
        return False
    except OSError:   # held, or not ours to open: leave it
        return True


def clean(shm_dir: Path = SHM_DIR) -> dict:
    """Removes every Fast DDS segment and port whose lock file no process holds.

    Returns ``{"segments": removed, "ports": removed, "in_use": lock files held}``."""
    removed = {"segments": 0, "ports": 0, "in_use": 0}
    try:
        names = os.listdir(shm_dir)
    except FileNotFoundError:
        return removed
    for name in names:
        m = _LOCK.match(name)
        if m is None:
            continue
        if _held(shm_dir / name):
            removed["in_use"] += 1
            continue
        base = f"fastrtps_{m['port']}"
        files = [name, base]
        if m["port"].startswith("port"):
            files.append(f"sem.{base}_mutex")
        for f in files:
            try:
                os.remove(shm_dir / f)
            except FileNotFoundError:
                pass
        removed["ports" if m["port"].startswith("port") else "segments"] += 1
    return removed


def summary(removed: dict) -> str:
    return (f"Fast DDS shared memory: removed {removed['segments']} segment(s) and {removed['ports']} port(s) "
            f"of dead processes, {removed['in_use']} in use")


if __name__ == "__main__":
    print(summary(clean(Path(sys.argv[1]) if len(sys.argv) > 1 else SHM_DIR)))
