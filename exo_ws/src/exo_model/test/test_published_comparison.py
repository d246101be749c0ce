"""The models against the data set's published joint moments (an independent inverse dynamics) and
the continuity of the torque at the support switches against the published moments' own steps."""
import numpy as np
import pytest

from exo_model import published_comparison as pc
from exo_model.gait import GaitReference
from exo_model import params


@pytest.fixture(scope="module")
def curves():
    return pc.comparison_curves()


@pytest.fixture(scope="module")
def result(curves):
    r = pc.compare(curves)
    print("\n" + pc.format_table(r))
    return r


def test_ground_model_follows_the_published_moments_and_the_paper_model_does_not(result):
    for name in result["ground"]:
        g, bare, paper = result["ground"][name], result["ground_bare"][name], result["ground_paper"][name]
        assert g["r"] > 0.9 and bare["r"] > 0.9, name
        assert paper["r"] < 0.6, name                           # the pinned-ankle model's shape is off
        assert g["rms_Nm"] < 0.6 * paper["rms_Nm"], name
        assert bare["rms_Nm"] < g["rms_Nm"], name               # the exo's masses account for part of it
    for leg in ("left", "right"):
        knee = f"{leg}_knee"
        assert result["ground_bare"][knee]["peak_ratio"] < 1.6
        assert result["ground"][knee]["peak_ratio"] < result["ground_paper"][knee]["peak_ratio"]
        assert result["ground_paper"][knee]["peak_ratio"] > 2.0
        hip = f"{leg}_hip"
        assert 0.8 < result["ground_bare"][hip]["peak_ratio"] < 1.25


def test_published_curves_in_the_papers_signs_and_the_exo_share(curves, result, gait_csv):
    """The published curves against the CSV read here: knee + extensor = -(flexor moment), hip as
    published, x the subject's mass; left leg half a cycle later."""
    mass = params.load()["subject"]["mass_kg"]
    r, l = gait_csv("right"), gait_csv("left")
    assert curves["published"][:, 4] == pytest.approx(-r["knee_moment_Nm_per_kg"][:100] * mass)
    assert curves["published"][:, 3] == pytest.approx(r["hip_moment_Nm_per_kg"][:100] * mass)
    assert curves["published"][50, 1] == pytest.approx(-l["knee_moment_Nm_per_kg"][0] * mass)
    d = curves["ground"][:, 4] - curves["ground_bare"][:, 4]
    assert result["exo_share_rms_Nm"]["right_knee"] == pytest.approx(np.sqrt(np.mean(d**2)))


@pytest.mark.parametrize("model", ["ground", "ground_bare"])
def test_no_step_at_the_support_switches_beyond_the_published_moments(curves, model):
    """Per support event, the largest 1 %-sample change of any hip or knee torque within +-3 % of
    the event: the ground model's is at most the published moments' there; the paper model's
    support switch is several times larger."""
    p = params.load()
    events = GaitReference.from_parameters(p, speed=p["gait"]["source_speed_m_s"]).events
    steps = pc.event_steps(curves, events)
    actuated = [0, 1, 3, 4]
    for ev in events:
        pub = steps["published"][ev][actuated].max()
        print(f"{ev:18s} published {pub:5.1f}  {model} {steps[model][ev][actuated].max():5.1f}  "
              f"paper {steps['ground_paper'][ev][actuated].max():6.1f} N m per 1 %")
        assert steps[model][ev][actuated].max() <= pub, ev
        assert steps["ground_paper"][ev][actuated].max() > 3 * pub, ev
