import sys, time, os, tempfile, pathlib
sys.path.insert(0, "tests/hil")
from graph import Graph
d = pathlib.Path(tempfile.mkdtemp())
g = Graph(9, log_dir=d, emulator_args=sys.argv[1:], driver_args=sys.argv[1:])
g.call("init"); g.call("enable")
def cpu(pid):
    f = open(f"/proc/{pid}/stat").read().split(); return (int(f[13]) + int(f[14])) / os.sysconf("SC_CLK_TCK")
pids = {k: p.pid for k, (p, _) in g.procs.items()}; pids["test"] = os.getpid()
c0 = {k: cpu(p) for k, p in pids.items()}; n0 = len(g.states); t0 = time.monotonic()
time.sleep(5)
dt = time.monotonic() - t0
print({k: f"{100 * (cpu(p) - c0[k]) / dt:.0f}%" for k, p in pids.items()}, "states Hz", (len(g.states) - n0) / dt)
print(g.diag_value("exo_can_driver: bus vcan0", "cycle_p50_ms"), g.diag_value("exo_can_driver: bus vcan0", "overruns"))
g.close()
