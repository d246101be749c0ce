"""What the operator panel costs the control cycle (a benchmark, not a test).

Runs the demo in turns without and with the panel (``--panel``) and one connected browser (Debian's
headless chromium through tests/browser.py, the page open with its token, its live plots drawing
for the whole walk), ``--rounds`` times each so that this machine's changing load falls on both,
and reads each walk's CAN log with tests/can_wire.py (not with the driver's code): the SYNC period
p99 and max on the wire, the periods over 150 %, the cycle's delay (last TPDO1 -> first RPDO1, the
measurement -> command time on the wire) p99, and the graph's CPU from the demo's summary. Prints
the median over the rounds of each, and the ratio with / without.

    .venv/bin/python benchmarks/panel_cost.py [--rounds 2] [--strides 8] [--rate HZ] [--out out/panel_cost]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import can_wire  # noqa: E402
from browser import chromium, free_port  # noqa: E402


def walk(out: Path, strides: int, rate: float | None, panel: bool) -> dict:
    """One demo; with ``panel`` a browser on the page from the walk's start to its end."""
    demo = [str(Path(sys.executable).parent / "exo-demo"), "--strides", str(strides), "--out", str(out)]
    if rate:
        demo += ["--rate", f"{rate:g}"]
    token_dir = out / "panel"
    env = dict(os.environ, XDG_CONFIG_HOME=str(token_dir))   # the panel's token file in here
    port = free_port()
    if panel:
        demo += ["--panel", "--panel-port", str(port)]
    out.mkdir(parents=True, exist_ok=True)
    print(f"[panel_cost] {' '.join(demo[1:])}", flush=True)
    proc = subprocess.Popen(demo, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    browser, frames = None, None
    try:
        with open(out / "demo.out", "w") as log:
            for line in proc.stdout:
                log.write(line)
                if panel and browser is None and "walking" in line:
                    browser = chromium()
                    url = f"http://127.0.0.1:{port}/"
                    browser.get(url)
                    token = (token_dir / "exo_panel" / "token").read_text().strip()
                    browser.execute_script("localStorage.setItem('exo_panel_token', arguments[0]);"
                                           "localStorage.setItem('exo_panel_operator', 'benchmark');", token)
                    browser.get(url)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        proc.wait()
        if browser is not None:
            frames = browser.execute_script("return series.t.length")
            browser.quit()
    summary = json.loads((out / "summary.json").read_text())
    wire = can_wire.analyse(out / "can.log", nominal_s=1.0 / summary["rate_hz"])
    sync = list(wire["sync"].values())[0]
    delay = list(wire["tpdo_to_rpdo"].values())[0]
    r = {"sync_p99_ms": sync["p99_ms"], "sync_max_ms": sync["max_ms"], "over_150_pct": 100 * sync["over_150_frac"],
         "delay_p99_ms": delay["p99_ms"], "graph_cpu_cores": summary["cpu"]["cores"],
         "tracking_worst_deg": max(summary["tracking_rms_deg"].values()), "faults": len(summary["faults"])}
    if panel:
        r["browser_points"] = frames
        r["panel_cpu_cores"] = summary["cpu"]["processes"].get("exo_panel", {}).get("cpu_s", 0.0) / max(
            1e-9, summary["cpu"]["processes"].get("exo_panel", {}).get("wall_s", 1.0))
    print(f"[panel_cost]   {json.dumps({k: round(v, 3) for k, v in r.items()})}", flush=True)
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--strides", type=int, default=8)
    ap.add_argument("--rate", type=float, default=None, help="Hz (default: the demo's)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "panel_cost")
    a = ap.parse_args()
    runs = {"without": [], "with panel + browser": []}
    for k in range(a.rounds):
        for name in runs:
            runs[name].append(walk(a.out / f"{'panel' if 'panel' in name else 'plain'}_{k}", a.strides, a.rate,
                                   "panel" in name))
    keys = ("sync_p99_ms", "sync_max_ms", "over_150_pct", "delay_p99_ms", "graph_cpu_cores", "tracking_worst_deg")
    med = {n: {k: statistics.median(r[k] for r in rs) for k in keys} for n, rs in runs.items()}
    print(f"\nmedian of {a.rounds} walks of {a.strides} strides each, from the CAN log of each walk:")
    print(f"{'':28s}" + "".join(f"{k:>20s}" for k in keys))
    for n, m in med.items():
        print(f"{n:28s}" + "".join(f"{m[k]:20.3f}" for k in keys))
    base, with_ = med["without"], med["with panel + browser"]
    print(f"{'ratio with / without':28s}" + "".join(f"{with_[k] / base[k] if base[k] else float('nan'):20.2f}"
                                                     for k in keys))
    panel_runs = runs["with panel + browser"]
    print(f"panel process {statistics.median(r['panel_cpu_cores'] for r in panel_runs):.3f} cores; "
          f"points in the browser's 10 s window at the end {[r['browser_points'] for r in panel_runs]}; "
          f"faults {[r['faults'] for r in panel_runs]} (without: {[r['faults'] for r in runs['without']]})")


if __name__ == "__main__":
    main()
