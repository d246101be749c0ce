"""Inverse-dynamics throughput of exo_model (a benchmark, not a test).

1. SingleSupportModel.inverse_dynamics vectorised over gait-cycle samples and per single (6,) call,
   each as a ratio against the textbook per-sample form H theta_dd + C theta_d + g with the (6, 6)
   matrices of Eq. 23 built for every sample. Goal: >= 1e6 samples/s vectorised.
2. The two walking feed-forwards over a gait cycle, both legs: the paper's models
   (requirements.InverseDynamics, "ground_paper") and the ground model with the measured ground
   reaction (ground_feed_forward.GroundFeedForward, "ground"), vectorised in samples/s, the ground
   model as a ratio to the paper model measured in the same run; and per sample as the model node
   calls them (one sample per WalkReference.step), against the 2 ms budget of 500 Hz.

    .venv/bin/python benchmarks/inverse_dynamics.py [--samples N]
"""
import argparse
import time

import numpy as np

from exo_model.dynamics import SingleSupportModel
from exo_model.gait import GaitReference
from exo_model.requirements import InverseDynamics, leg_columns, single_support_q
from exo_model.ground_feed_forward import GroundFeedForward
from exo_model.walk import WalkReference

BUDGET_S = 1.0 / 500.0


def best_of(fn, repeat=5):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def paper_kernel(n, ref):
    model = SingleSupportModel.from_parameters()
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
    print(f"single-support model, {n} samples per gait cycle")
    print(f"  baseline, per-sample matrix form : {1 / t_base:12.0f} samples/s  ({t_base * 1e6:7.1f} us/call)")
    print(f"  vectorised inverse_dynamics      : {1 / t_vec:12.0f} samples/s  "
          f"({t_base / t_vec:6.0f} x baseline; goal 1e6 samples/s: {'met' if 1 / t_vec >= 1e6 else 'NOT met'})")
    print(f"  single (6,) call                 : {t_one * 1e6:12.1f} us/call    ({t_base / t_one:6.2f} x baseline)")


def walking_models(n, ref):
    paper, ground = InverseDynamics(), GroundFeedForward()
    T = ref.stride_time
    t = np.linspace(0, T, n, endpoint=False)
    pos, vel, acc = ref.evaluate(t)
    ph = ref.phase(t)
    sup, hind = ref.support(ph), ref.hind_leg_is_right(ph)
    th, d1, d2 = ground.torso_phase(ph)
    torso = (th, d1 / T, d2 / T**2)
    t_paper = best_of(lambda: paper(pos, vel, acc, sup, hind)) / n
    t_ground = best_of(lambda: ground(pos, vel, acc, torso, ph, T)) / n
    nb = 1000
    t_paper1 = best_of(lambda: [paper(pos[k], vel[k], acc[k], sup[k], hind[k]) for k in range(nb)], 3) / nb
    t_ground1 = best_of(lambda: [ground(pos[k], vel[k], acc[k], (th[k], torso[1][k], torso[2][k]), ph[k], T)
                                 for k in range(nb)], 3) / nb
    steps = {}
    for load in ("ground_paper", "ground"):
        w = WalkReference()
        w.load = load
        w.start()
        steps[load] = best_of(lambda: [w.step(BUDGET_S) for _ in range(nb)], 3) / nb
    print(f"walking feed-forward, both legs, {n} samples per gait cycle")
    print(f"  paper model (ground_paper), vectorised : {1 / t_paper:12.0f} samples/s")
    print(f"  ground model (ground), vectorised      : {1 / t_ground:12.0f} samples/s  "
          f"({t_paper / t_ground:5.2f} x the paper model's rate)")
    print(f"  per sample, one call        paper {t_paper1 * 1e6:7.1f} us   ground {t_ground1 * 1e6:7.1f} us  "
          f"({t_ground1 / BUDGET_S * 100:4.1f} % of the 2 ms budget at 500 Hz)")
    print(f"  WalkReference.step          paper {steps['ground_paper'] * 1e6:7.1f} us   ground "
          f"{steps['ground'] * 1e6:7.1f} us  ({steps['ground'] / BUDGET_S * 100:4.1f} % of the 2 ms budget; "
          f"{'within' if steps['ground'] < BUDGET_S else 'OVER'} budget)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=200_000)
    n = ap.parse_args().samples
    ref = GaitReference.from_parameters()
    paper_kernel(n, ref)
    walking_models(n, ref)


if __name__ == "__main__":
    main()
