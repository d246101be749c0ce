"""Inverse-dynamics throughput of exo_model.dynamics (a benchmark, not a test).

Prints samples/s of SingleSupportModel.inverse_dynamics vectorised over gait-cycle samples and us
per single (6,) call, each as a ratio against a baseline measured in the same run: the textbook
per-sample form H(theta) theta_dd + C(theta, theta_d) theta_d + g(theta) with the (6, 6) matrices
of Eq. 23 built for every sample. Goal: >= 1e6 samples/s vectorised.

    .venv/bin/python benchmarks/inverse_dynamics.py [--samples N]
"""
import argparse
import time

import numpy as np

from exo_model.dynamics import SingleSupportModel
from exo_model.gait import GaitReference
from exo_model.requirements import leg_columns, single_support_q


def best_of(fn, repeat=5):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=200_000)
    n = ap.parse_args().samples
    model = SingleSupportModel.from_parameters()
    ref = GaitReference.from_parameters()
    t = np.linspace(0, ref.stride_time, n, endpoint=False)
    q, qd, qdd = (single_support_q(leg_columns(a, "right"), leg_columns(a, "left")) for a in ref.evaluate(t))

    def baseline(k):
        th, thd, thdd = (model.theta_from_q(q[k]), qd[k] @ model.Xinv.T, qdd[k] @ model.Xinv.T)
        T = model.mass_matrix(th) @ thdd + model.coriolis(th, thd) @ thd + model.gravity(th)
        return T @ model.Xinv

    nb = 2000
    t_base = best_of(lambda: [baseline(k) for k in range(nb)], 3) / nb
    t_vec = best_of(lambda: model.inverse_dynamics(q, qd, qdd)) / n
    t_one = best_of(lambda: [model.inverse_dynamics(q[k], qd[k], qdd[k]) for k in range(nb)], 3) / nb
    assert np.allclose(baseline(123), model.inverse_dynamics(q[123], qd[123], qdd[123]))
    print(f"samples per gait cycle: {n}")
    print(f"baseline, per-sample matrix form : {1 / t_base:12.0f} samples/s  ({t_base * 1e6:7.1f} us/call)")
    print(f"vectorised inverse_dynamics      : {1 / t_vec:12.0f} samples/s  "
          f"({t_base / t_vec:6.0f} x baseline; goal 1e6 samples/s: {'met' if 1 / t_vec >= 1e6 else 'NOT met'})")
    print(f"single (6,) call                 : {t_one * 1e6:12.1f} us/call    ({t_base / t_one:6.2f} x baseline)")


if __name__ == "__main__":
    main()
