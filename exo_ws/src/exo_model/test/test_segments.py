"""Rod parameters: mass bookkeeping and the composite-body rules."""
import pytest

from exo_model import params
from exo_model.segments import combine, leg_and_torso_segments, total_mass


def test_system_mass_is_body_plus_every_exo_part():
    p = params.load()
    parts = p["exo"]["part_masses_kg"]
    exo = (2 * (parts["thigh_link"] + parts["shank_link"] + parts["foot_plate"] + parts["knee_module"])
           + 2 * parts["hip_module"] + parts["backpack_waist"])
    # Winter's fractions of HAT + two legs (thigh, leg, foot) sum to the whole body
    assert total_mass(p) == pytest.approx(p["subject"]["mass_kg"] + exo, rel=1e-3)


def test_combine_is_the_parallel_axis_rule():
    # two point masses 1 kg at 0 and 1 m: COM 0.5 m, inertia 2 * 0.25
    s = combine(1.0, [(1.0, 0.0, 0.0), (1.0, 1.0, 0.0)])
    assert (s.mass, s.com, s.inertia) == pytest.approx((2.0, 0.5, 0.5))
    assert s.flipped().com == pytest.approx(0.5)


def test_segments_use_the_exo_link_lengths():
    s = leg_and_torso_segments()
    assert s["thigh"].length == 0.463 and s["shank"].length == 0.372
    assert 0.3 * 0.463 < s["thigh"].com < 0.6 * 0.463
