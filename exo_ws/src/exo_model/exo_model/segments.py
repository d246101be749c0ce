"""Rod parameters of the human-machine system: human segments (Winter 2009 Table 4.1, shipped in
data/) plus the exoskeleton parts strapped to them (config/exo_model.yaml).

Each ``Segment`` is a rigid rod: mass m (kg), length (m), centre of mass ``com`` (m) measured from
the segment's anatomical proximal end (hip for the thigh, knee for the shank, hip for the torso,
ankle for the foot) and inertia about the COM for sagittal rotation (kg m^2).

The models use the exoskeleton's link lengths for the rods (shank 0.372 m, thigh 0.463 m), so
Winter's COM and radius-of-gyration fractions are applied to those lengths. The torso (HAT) length
is Winter's 0.288 H; the foot's COM is put 0.25 foot length (0.152 H) ahead of the ankle, about the
middle of Winter's LMAL-MT2 foot segment, whose length the data do not give.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np

from . import params as _params


@dataclass(frozen=True)
class Segment:
    mass: float
    length: float
    com: float
    inertia: float

    def flipped(self) -> "Segment":
        """The same rod described from its other end (COM measured from the distal end)."""
        return Segment(self.mass, self.length, self.length - self.com, self.inertia)


def combine(length: float, parts) -> Segment:
    """Rigidly join parts given as (mass, com from proximal end, inertia about own COM)."""
    m = sum(p[0] for p in parts)
    com = sum(p[0] * p[1] for p in parts) / m
    inertia = sum(p[2] + p[0] * (p[1] - com) ** 2 for p in parts)
    return Segment(m, length, com, inertia)


def _winter_table(p: dict) -> dict:
    with open(_params.data_path(p["subject"]["anthropometry_file"]), encoding="utf-8") as fh:
        rows = [line for line in fh if not line.startswith("#")]
    return {r["segment"]: r for r in csv.DictReader(rows)}


def human_segment(row: dict, body_mass: float, length: float, com_from: str = "proximal"):
    """(mass, com, inertia) of a Winter segment scaled to ``length``."""
    m = float(row["mass_fraction"]) * body_mass
    com = float(row[f"com_fraction_from_{com_from}"]) * length
    rg = float(row["radius_of_gyration_fraction_about_com"]) * length
    return m, com, m * rg**2


def leg_and_torso_segments(p: dict | None = None) -> dict[str, Segment]:
    """Segments ``shank``, ``thigh``, ``torso``, ``foot`` of the human-machine system."""
    p = p or _params.load()
    H, M = p["subject"]["height_m"], p["subject"]["mass_kg"]
    L = p["exo"]["link_lengths_m"]
    parts = p["exo"]["part_masses_kg"]
    w = _winter_table(p)
    l_shank, l_thigh = L["ankle_knee"], L["knee_hip"]
    l_torso = float(w["HAT"]["length_fraction_of_height"]) * H
    foot_len = float(w["Foot"]["length_fraction_of_height"]) * H

    def rod(m, length):  # a uniform exo link along the whole segment
        return m, 0.5 * length, m * length**2 / 12.0

    shank = combine(l_shank, [human_segment(w["Leg"], M, l_shank), rod(parts["shank_link"], l_shank)])
    knee_module_from_hip = l_thigh - p["knee_linkage"]["l_AB_m"]
    thigh = combine(l_thigh, [human_segment(w["Thigh"], M, l_thigh), rod(parts["thigh_link"], l_thigh),
                              (parts["knee_module"], knee_module_from_hip, 0.0)])
    torso = combine(l_torso, [human_segment(w["HAT"], M, l_torso),
                              (2.0 * parts["hip_module"], 0.0, 0.0),
                              (parts["backpack_waist"], p["exo"]["backpack_com_from_hip_m"], 0.0)])
    foot_m = float(w["Foot"]["mass_fraction"]) * M
    foot_com = 0.25 * foot_len
    foot_rg = float(w["Foot"]["radius_of_gyration_fraction_about_com"]) * 0.5 * foot_len
    foot = combine(0.5 * foot_len, [(foot_m, foot_com, foot_m * foot_rg**2),
                                    (parts["foot_plate"], foot_com, 0.0)])
    return {"shank": shank, "thigh": thigh, "torso": torso, "foot": foot}


def total_mass(p: dict | None = None) -> float:
    """Mass of the human-machine system (kg): body + all exo parts, both legs."""
    s = leg_and_torso_segments(p)
    return s["torso"].mass + 2 * (s["thigh"].mass + s["shank"].mass + s["foot"].mass)


def as_arrays(segments) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(m, l, d, inertia) arrays of a list of Segments, the form the dynamics models take."""
    return tuple(np.array([getattr(s, k) for s in segments], dtype=float)
                 for k in ("mass", "length", "com", "inertia"))
