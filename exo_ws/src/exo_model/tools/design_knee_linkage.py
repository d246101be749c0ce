"""How the default knee-linkage geometry in config/exo_model.yaml was chosen (run it to redo).

The paper gives no link lengths, only the map's end points: over the knee assist range 0 -> -68 deg
the crank AF turns -38 -> -83 deg and the module output 0 -> -45 deg. This search fixes the crank
mounting angle zeta1 = -38 deg, closes the loop at the straight knee (which fixes l_EF) and looks,
on a grid of thigh-sized lengths, for the geometry that hits -83 deg at -68 deg, stays monotonic
with no dead point to -90 deg and keeps the transmission angle as close to 90 deg as possible, with
all hinges within 60 mm of the thigh axis (the module sits mid-thigh, A is 0.20 m above the knee).

    .venv/bin/python exo_ws/src/exo_model/tools/design_knee_linkage.py
"""
import itertools

import numpy as np

from exo_model.knee_linkage import KneeLinkage

ZETA1 = np.deg2rad(-38.0)
KNEE = np.deg2rad(np.linspace(0.0, -90.0, 181))


def score(geom: KneeLinkage):
    try:
        crank = geom.crank_angle(KNEE)
        ratio = geom.ratio(KNEE)
    except ValueError:
        return None
    if not np.all(np.isfinite(ratio)) or np.any(ratio <= 0.05) or np.any(ratio > 20):
        return None
    err = abs(np.rad2deg(geom.crank_angle(np.deg2rad(-68.0))) + 83.0)
    mu = np.rad2deg(geom.transmission_angle(KNEE))
    b2 = np.rad2deg(geom.crank_coupler_angle(KNEE))
    worst = min(mu.min(), 180 - mu.max(), b2.min(), 180 - b2.max())
    pts = np.concatenate([geom.point_E(KNEE), geom.point_F(crank)])
    if np.abs(pts[:, 1]).max() > 0.06:
        return None
    return err, worst


def main():
    best = None
    for l_BC, l_CD, l_DE, l_AF in itertools.product(
            [0.03, 0.035, 0.04, 0.045], np.arange(0.00, 0.061, 0.005),
            np.arange(-0.05, 0.051, 0.005), np.arange(0.02, 0.061, 0.0025)):
        g = KneeLinkage.from_lengths(0.20, l_BC, l_CD, l_DE, l_AF, ZETA1)
        s = score(g)
        if s is None or s[0] > 0.5:
            continue
        if best is None or s[1] > best[0][1]:
            best = (s, g)
    (err, worst), g = best
    print(f"best: crank error at -68 deg {err:.3f} deg, worst transmission margin {worst:.1f} deg")
    print(g)
    print(g.endpoints())


if __name__ == "__main__":
    main()
