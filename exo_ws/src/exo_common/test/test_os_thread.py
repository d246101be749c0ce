"""exo_common.os_thread: the kernel sees a thread under its Python name (what top -H, ps -L, chrt
and the scheduler trace show), cut to the kernel's 15 bytes; a plain thread keeps the process's."""
import threading
from pathlib import Path

from exo_common import os_thread


def kernel_name(thread_cls, name):
    seen = {}

    def look():
        seen["comm"] = Path(f"/proc/self/task/{threading.get_native_id()}/comm").read_text().strip()
    t = thread_cls(target=look, name=name)
    t.start()
    t.join()
    return seen["comm"]


def test_the_kernel_knows_the_thread_by_its_name():
    assert kernel_name(os_thread.Thread, "can-cycle") == "can-cycle"
    assert kernel_name(os_thread.Thread, "object-host-accept") == "object-host-acc"
    assert kernel_name(threading.Thread, "can-cycle") != "can-cycle"
