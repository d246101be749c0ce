"""Waiting for a condition by polling it (rclpy-free): the demo's, the tests' and the HIL tests'."""
from __future__ import annotations

import time


def poll_until(pred, timeout_s: float, step_s: float = 0.02, not_yet: tuple = (), check=None) -> bool:
    """Call ``pred()`` every ``step_s`` s until it is true (-> True) or ``timeout_s`` s have passed
    (-> whether it holds at that last look). ``not_yet``: exception types that count as false (a
    message or a diagnostic that has not arrived). ``check()``, called before each look, may raise to
    end the wait early (a process of the graph that died)."""
    def holds() -> bool:
        if check is not None:
            check()
        try:
            return bool(pred())
        except not_yet:
            return False
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if holds():
            return True
        time.sleep(step_s)
    return holds()
