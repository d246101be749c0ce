"""Cost of sampling a reference chunk every control cycle (exo_control.trajectory; a benchmark, not
a test).

Prints us per Chunk.sample (quintic, cubic, linear; with a preallocated ``out``) for a chunk as the
model node publishes it (11 points, 10 ms apart, 4 joints), each as a ratio against baselines
measured in the same run: numpy.interp of the positions alone (one call per joint -- what the
positions-only linear reference costs done plainly) and scipy's BPoly (position, velocity and
acceleration of the same quintic). Also us per chunk_from_msg (once per message, <= 50 Hz).
Goal: a sample well under 2 % of a 1 kHz cycle (20 us).

    .venv/bin/python benchmarks/trajectory_sample.py [--samples N]
"""
import argparse
import time
from types import SimpleNamespace as NS

import numpy as np
from scipy.interpolate import BPoly

from exo_common import contract
from exo_control.trajectory import Chunk, chunk_from_msg

JOINTS = contract.JOINTS


def per_call(fn, whens, repeat=5):
    """Best-of-``repeat`` seconds per call of fn(when) over ``whens``."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for w in whens:
            fn(w)
        best = min(best, time.perf_counter() - t0)
    return best / len(whens)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=20_000)
    n = ap.parse_args().samples
    rng = np.random.default_rng(0)
    start = time.time()
    t = np.arange(11) * 0.01
    pos, vel, acc, eff = (rng.normal(size=(11, 4)) for _ in range(4))
    rel = rng.uniform(0.0, t[-1], n)
    whens = (start + rel).tolist()
    rel = rel.tolist()
    chunks = {"quintic": Chunk(JOINTS, start, t, pos, vel, acc, eff), "cubic": Chunk(JOINTS, start, t, pos, vel, None, eff),
              "linear": Chunk(JOINTS, start, t, pos, None, None, eff)}
    cols = [np.ascontiguousarray(pos[:, j]) for j in range(4)]
    t_interp = per_call(lambda r: [np.interp(r, t, c) for c in cols], rel)
    bp = BPoly.from_derivatives(t, np.stack([pos, vel, acc], axis=1))
    t_bpoly = per_call(lambda r: (bp(r), bp(r, 1), bp(r, 2)), rel[: n // 10], 3)
    print(f"chunk: 11 points, 10 ms apart, 4 joints; {n} random times")
    print(f"baseline numpy.interp, positions only: {t_interp * 1e6:7.2f} us/sample")
    print(f"baseline scipy BPoly, pos/vel/acc    : {t_bpoly * 1e6:7.2f} us/sample")
    for name, c in chunks.items():
        out = c.buffer()
        t_s = per_call(lambda w: c.sample(w, out), whens)
        print(f"Chunk.sample {name:8s} (out=)        : {t_s * 1e6:7.2f} us/sample  ({t_s / t_interp:5.2f} x numpy.interp, "
              f"{t_bpoly / t_s:5.1f} x faster than BPoly; goal 20 us: {'met' if t_s < 20e-6 else 'NOT met'})")
    c = chunks["quintic"]
    t_alloc = per_call(lambda w: c.sample(w), whens)
    print(f"Chunk.sample quintic (no out)        : {t_alloc * 1e6:7.2f} us/sample  ({t_alloc / t_interp:5.2f} x numpy.interp)")
    stamp = NS(sec=int(start), nanosec=int((start % 1) * 1e9))
    msg = NS(header=NS(stamp=stamp), joint_names=list(JOINTS),
             points=[NS(positions=list(pos[i]), velocities=list(vel[i]), accelerations=list(acc[i]), effort=list(eff[i]),
                        time_from_start=NS(sec=0, nanosec=int(round(t[i] * 1e9)))) for i in range(11)])
    t_msg = per_call(lambda _: chunk_from_msg(msg, JOINTS, 0.1, start), range(500), 3)
    print(f"chunk_from_msg, 11 points            : {t_msg * 1e6:7.1f} us/message ({t_msg / t_interp:5.0f} x numpy.interp; "
          f"at 50 Hz {t_msg * 50 * 100:.2f} % of a CPU)")


if __name__ == "__main__":
    main()
