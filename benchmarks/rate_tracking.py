"""Tracking of the simulated walk against the bus rate and the PD gains, in simulated time.

tests/closed_loop.py's deterministic loop (the model's reference, the controller's update, the
emulator's plant; the emulator's one period of command delay) at each rate: per joint the
tracking RMS (deg) after the ramp-in, the peak knee speed (joint side, rad/s) and the
controller's fault if one came. What the rate and the gains do to the loop, without the machine.

    .venv/bin/python benchmarks/rate_tracking.py --rates 25 50 250 --strides 6
    .venv/bin/python benchmarks/rate_tracking.py --rates 25 --kp 40 25 40 25 --kd 4 1.5 4 1.5 --stalls 0.01
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from exo_common import contract

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import closed_loop  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=float, nargs="+", default=[25.0, 50.0, 250.0])
    ap.add_argument("--strides", type=int, default=6)
    ap.add_argument("--profile", default="guest", help="graph profile whose gains and stream are used")
    ap.add_argument("--stalls", type=float, default=0.0, help="fraction of SYNC periods lasting 2-3 periods")
    ap.add_argument("--kp", type=float, nargs=4, help="N m/rad per joint (contract order), over the profile's")
    ap.add_argument("--kd", type=float, nargs=4, help="N m s/rad per joint, over the profile's")
    a = ap.parse_args(argv)
    cp = closed_loop.control_parameters(a.profile, a.kp, a.kd)
    print(f"gains kp {cp['kp_Nm_per_rad']} kd {cp['kd_Nms_per_rad']}; overspeed limit of the controller: "
          f"see exo_control.yaml; {a.strides} strides at 0.8 m/s, profile {a.profile}")
    print(f"{'rate Hz':>8} " + " ".join(f"{j:>11}" for j in contract.JOINTS) + "  knee max rad/s  fault")
    for r in a.rates:
        f = closed_loop.walk(r, cp, a.strides, graph_profile=a.profile, stalls=a.stalls)
        print(f"{r:8g} " + " ".join(f"{f['rms_deg'][j]:11.2f}" for j in contract.JOINTS)
              + f"  {f['knee_speed_max']:14.2f}  {f['fault'] or '-'}")


if __name__ == "__main__":
    main()
