"""Motor-module requirements: power through the linkage, plausibility against the published
moments, and the report's contents."""
import json

import numpy as np
import pytest

from exo_model import report
from exo_model.gait import GaitReference
from exo_model.requirements import compute_cycle, summarize
from exo_model.segments import total_mass


@pytest.fixture(scope="module")
def cycle():
    return compute_cycle(n=600)


def test_linkage_passes_power_unchanged(cycle):
    for leg in ("left", "right"):
        i = cycle.column(f"{leg}_knee")
        assert cycle.motor_torque[:, i] * cycle.motor_speed[:, i] == pytest.approx(
            cycle.torque[:, i] * cycle.speed[:, i], rel=1e-9, abs=1e-9)
        assert np.rad2deg(cycle.motor_angle[:, i]).min() > -46  # knee within the assist range


def test_torques_are_plausible_against_the_published_moments(cycle, gait_csv):
    """The data set's own 3-D inverse dynamics, scaled to the system mass: the planar model should
    be of the same order (within 3x), not identical (pinned ankle, upright torso)."""
    s = summarize(cycle)
    mass = total_mass()
    d = gait_csv("right")
    for j in ("hip", "knee"):
        published = np.abs(d[f"{j}_moment_Nm_per_kg"]).max() * mass
        assert published / 3 < s["joints"][j]["peak_torque_Nm"] < 3 * published
    assert s["modules"]["hip"]["peak_torque_Nm"] == s["joints"]["hip"]["peak_torque_Nm"]


def test_swing_hip_torque_is_small_and_stance_carries_the_load(cycle):
    sw = cycle.support == 1  # right stance, left swing
    i_sw, i_st = cycle.column("left_knee"), cycle.column("right_ankle")
    assert np.abs(cycle.torque[sw, i_sw]).max() < 30
    assert np.abs(cycle.torque[sw, i_st]).max() > 50


def test_report_writes_summary_csv_and_figures(tmp_path, capsys):
    assert report.main(["report", "--speed", "0.8", "--out", str(tmp_path), "--samples", "400"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    for side in ("modules", "joints"):
        for mod in ("hip", "knee"):
            v = s[side][mod]
            assert set(v) >= {"peak_torque_Nm", "rms_torque_Nm", "peak_speed_rad_s", "peak_speed_rpm",
                              "peak_power_W"}
            assert v["peak_torque_Nm"] >= v["rms_torque_Nm"] > 0
            assert v["peak_speed_rpm"] == pytest.approx(v["peak_speed_rad_s"] * 60 / (2 * np.pi))
    assert s["reference_range_deg"]["knee"][0] < -55
    assert s["knee_linkage"]["assist_range"]["motor_deg"][1] == pytest.approx(-45, abs=1)
    assert abs(s["gait"]["torso_com_mean_speed_m_s"] - 0.8) < 0.1
    for f in s["figures"]:
        assert (tmp_path / f).stat().st_size > 10_000
    lines = (tmp_path / "cycle.csv").read_text().splitlines()
    assert len(lines) == 401 and "right_knee_module_torque_Nm" in lines[0]
    assert "knee module" in capsys.readouterr().out


def test_report_rejects_a_bad_speed_with_a_clear_message(tmp_path, capsys):
    assert report.main(["report", "--speed", "5", "--out", str(tmp_path)]) == 2
    assert "outside the measured" in capsys.readouterr().err


def test_speed_changes_only_the_timing():
    slow, fast = GaitReference.from_parameters(speed=0.6), GaitReference.from_parameters(speed=1.0)
    assert slow.stride_time > fast.stride_time
    ph = np.linspace(0, 1, 50)
    assert slow.evaluate_phase(ph)[0] == pytest.approx(fast.evaluate_phase(ph)[0])


def test_report_loads_write_the_same_keys_and_columns(tmp_path):
    out = {}
    for load in ("ground", "ground_paper"):
        d = tmp_path / load
        assert report.main(["report", "--speed", "0.8", "--load", load, "--out", str(d), "--samples", "200"]) == 0
        s = json.loads((d / "summary.json").read_text())
        assert s["load"] == load and s["left_cycle_offset"] == 0.5
        assert abs(s["left_cycle_offset_from_pelvis_tilt"] - 0.5) < 0.01
        assert (d / "model_comparison.png").stat().st_size > 10_000
        header = (d / "cycle.csv").read_text().splitlines()[0].split(",")
        assert {"phase"} | {f"{l}_{j}_torque_Nm" for l in ("left", "right") for j in ("hip", "knee")} <= set(header)
        out[load] = (set(s), header, s["joints"]["knee"]["peak_torque_Nm"])
    assert out["ground"][0] == out["ground_paper"][0] and out["ground"][1] == out["ground_paper"][1]
    assert out["ground"][2] < 0.75 * out["ground_paper"][2]   # the pinned ankle overstates the knee
    assert report.main(["report", "--load", "water", "--out", str(tmp_path / "x")]) == 2
