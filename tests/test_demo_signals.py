"""exo-demo ended by SIGTERM mid-walk (a `kill`, the end of a job or a service that runs it): every
process of its graph ends with it, and the demo exits with status 130 and one line, no traceback.
Before, SIGTERM ended the demo alone and left the graph walking, its processes orphaned."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (Linux's /proc/<pid>/task/<tid>/children)."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = {int(k) for k in (task / "children").read_text().split()}
            except OSError:
                continue
            todo += kids - out
            out |= kids
    return out


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] != "Z"
    except OSError:
        return False


def test_sigterm_mid_walk_stops_the_whole_graph(tmp_path):
    env = {**os.environ, "ROS_DOMAIN_ID": str(150 + os.getpid() % 50)}
    demo = subprocess.Popen([str(Path(sys.executable).with_name("exo-demo")), "--strides", "200", "--no-record",
                             "--out", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    graph = set()
    try:
        for line in demo.stdout:
            if "stride   2/200" in line:
                break
        graph = descendants(demo.pid)
        assert len(graph) >= 3, graph   # recorder-less graph: model node, control process, its cycle process
        demo.send_signal(signal.SIGTERM)
        out, err = demo.communicate(timeout=30)
    finally:
        if demo.poll() is None:
            demo.kill()
        for pid in graph:   # never leave a walking graph behind, whatever the test found
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert demo.returncode == 130, (demo.returncode, err[-2000:])
    assert "exo-demo: interrupted: the graph is stopped" in err and "Traceback" not in err, err[-2000:]
    deadline = time.monotonic() + 5.0
    while any(alive(p) for p in graph) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in graph if alive(p)], [Path(f"/proc/{p}/cmdline").read_bytes()[:80] for p in graph if alive(p)]
