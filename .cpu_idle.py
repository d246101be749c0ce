import sys, time, os, tempfile, pathlib
sys.path.insert(0, "tests/hil")
from graph import Graph
d = pathlib.Path(tempfile.mkdtemp())
g = Graph(9, log_dir=d)
time.sleep(4)
def cpu(pid):
    f = open(f"/proc/{pid}/stat").read().split(); return (int(f[13]) + int(f[14])) / os.sysconf("SC_CLK_TCK")
pids = {k: p.pid for k, (p, _) in g.procs.items()}; pids["test"] = os.getpid()
def measure(label, secs=4):
    c0 = {k: cpu(p) for k, p in pids.items()}; t0 = time.monotonic(); time.sleep(secs); dt = time.monotonic() - t0
    print(label, {k: f"{100 * (cpu(p) - c0[k]) / dt:.0f}%" for k, p in pids.items()}, flush=True)
measure("idle (no SYNC)")
g.call("init"); measure("cycling, PRE-OP/disabled")
g.call("enable"); measure("enabled")
g.close()
