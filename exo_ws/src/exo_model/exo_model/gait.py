"""Gait reference for walking at 0.8 m/s from real data (Fukuchi et al. 2018, subject WBDS01).

Source and adaptation (documented choices):
- Joint curves: the 0.85 m/s treadmill trial of WBDS01 (172.5 cm, 74.3 kg), the data set's
  closest subject and speed to the paper's 170 cm / 70 kg at 0.8 m/s; no 0.8 m/s curve of this
  subject exists, so the curve shapes are used as measured and the speed enters through the stride
  time: cadence is interpolated linearly in the subject's own speed-cadence table
  (data/h2a_subject01_cadence.csv): 85.3 steps/min at 0.8 m/s, stride time 1.406 s.
- Signs (the paper's): hip flexion +, knee flexion -, ankle dorsiflexion +. The data's hip angle is
  thigh relative to the pelvis, which is tilted ~14 deg anterior; the models keep the torso
  upright (theta3 = 0, the paper's "upper body almost static"), so the hip angle used is the thigh
  relative to the vertical: hip - pelvis tilt, sample by sample.
- Phase 0 = right heel strike. Each side's file is normalised to its own cycle; the left cycle is
  placed half a cycle later (symmetric gait: the two files carry no common time base).
- Smooth periodic functions: each curve is a Fourier series (``harmonics`` in the parameter file)
  of the 100 samples 0..99 % (the 100 % row repeats 0 %), so position, velocity and acceleration
  are continuous everywhere, across the cycle end too. The series is low-pass filtered at
  ``lowpass_cutoff_hz`` (zero-phase 4th-order Butterworth gain, exact on periodic data). Why 4 Hz
  and not the 6 Hz common for marker data: in single support the 60 kg upper body rides on the end
  of the stance chain, so its acceleration (~l theta_dd) amplifies every harmonic by k^2; a plain
  truncation rings at the last harmonic and put +-80 N m ripple on the stance knee. At 4 Hz the
  curves stay within ~0.5 deg RMS of the data (tests check the bound).
- Support schedule: a foot is on the ground while its vertical GRF exceeds
  ``stance_grf_threshold_N_per_kg``; events are the threshold crossings (linear interpolation).
- Limits: positions are kept inside the paper's Table 1 assist ranges (hip 30..-21 deg, knee
  0..-68 deg) by a smooth saturation (``smooth_clip``, width ``clip_smoothing_deg``) so velocity and
  acceleration stay continuous, and every clip is reported in ``clip_report`` (fraction of the
  cycle beyond the limit, largest excess, largest change made) -- never silently.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field

import numpy as np

from . import params as _params

LEGS = ("left", "right")
JOINTS = ("hip", "knee", "ankle")
#: Order of the columns returned by GaitReference.evaluate.
JOINT_NAMES = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS)
LEFT_PHASE_OFFSET = 0.5

DOUBLE, SINGLE_RIGHT, SINGLE_LEFT = 0, 1, 2
SUPPORT_NAMES = {DOUBLE: "double", SINGLE_RIGHT: "single_right", SINGLE_LEFT: "single_left"}


def smooth_clip(x, dx, ddx, lo, hi, width):
    """Keep x within [lo, hi] by a C-infinity soft saturation of the given width (rad), so the
    clipped reference keeps continuous velocity and acceleration (a hard clip would step them):
    y = lo + w softplus((x - lo)/w) on the low side, hi - w softplus((hi - y)/w) on the high side.
    Within a few widths of a limit y = x to exp(-distance/width). Returns (y, dy/dt, d2y/dt2) by
    the chain rule from x and its derivatives (any consistent time unit)."""
    def sat(x, dx, ddx, sign, edge):
        u = sign * (x - edge) / width          # > 0 inside the range
        y = edge + sign * width * np.logaddexp(0.0, u)
        s1 = 0.5 * (1.0 + np.tanh(0.5 * u))    # d softplus / du = sigmoid(u)
        s2 = s1 * (1.0 - s1) / width           # |d sigmoid(u) / dx|
        return y, s1 * dx, s1 * ddx + sign * s2 * dx**2

    x, dx, ddx = sat(x, dx, ddx, 1.0, lo)
    return sat(x, dx, ddx, -1.0, hi)


class FourierSeries:
    """Coefficients of the real Fourier series of a periodic function of phase (0..1);
    GaitReference.evaluate_phase evaluates all joints' series and their derivatives at once."""

    def __init__(self, samples, harmonics: int, cutoff_harmonic: float | None = None):
        """Fit to uniform samples over one cycle. With ``cutoff_harmonic`` kc the coefficients are
        weighted by 1 / (1 + (k/kc)^8): the gain of a zero-phase (forward-backward) 4th-order
        Butterworth low-pass, applied exactly in the frequency domain of the periodic data."""
        y = np.asarray(samples, dtype=float)
        n = y.size
        if not 0 < harmonics < n // 2:
            raise ValueError(f"harmonics must be in 1..{n // 2 - 1}")
        spec = np.fft.rfft(y) / n
        self.a0 = spec[0].real
        k = np.arange(1, harmonics + 1)
        w = 1.0 if cutoff_harmonic is None else 1.0 / (1.0 + (k / cutoff_harmonic) ** 8)
        self.k = k
        self.a = 2.0 * spec[k].real * w  # cos coefficients
        self.b = -2.0 * spec[k].imag * w  # sin coefficients


def _read_csv(path):
    with open(path, encoding="utf-8") as fh:
        rows = [line for line in fh if not line.startswith("#")]
    reader = csv.DictReader(rows)
    records = list(reader)
    return {k: np.array([float(r[k]) for r in records]) for k in reader.fieldnames}


def _cadence_table(p: dict) -> tuple[np.ndarray, np.ndarray]:
    table = _read_csv(_params.data_path(p["gait"]["cadence_file"]))
    return table["speed_m_s"], table["cadence_steps_per_min"]


def speed_range(p: dict | None = None) -> tuple[float, float]:
    """The walking speeds (m/s, inclusive) the gait data covers: its cadence table's first and last."""
    v, _ = _cadence_table(p or _params.load())
    return float(v[0]), float(v[-1])


def cadence_at(speed: float, p: dict | None = None) -> float:
    """Cadence (steps/min) of the source subject at ``speed`` (m/s), linear in its own table
    (ValueError outside ``speed_range``)."""
    p = p or _params.load()
    v, c = _cadence_table(p)
    if not v[0] <= speed <= v[-1]:
        raise ValueError(f"speed {speed} m/s is outside the measured {v[0]}..{v[-1]} m/s of the "
                         "gait data; choose a speed in that range")
    return float(np.interp(speed, v, c))


def _crossing(phase, y, level, rising: bool) -> float:
    """First phase where y crosses level (linear interpolation between samples)."""
    above = y > level
    idx = np.flatnonzero(above[1:] & ~above[:-1]) if rising else np.flatnonzero(~above[1:] & above[:-1])
    if idx.size == 0:
        raise ValueError("no GRF threshold crossing found in the gait data")
    i = idx[0]
    return float(phase[i] + (level - y[i]) / (y[i + 1] - y[i]) * (phase[i + 1] - phase[i]))


@dataclass
class GaitReference:
    """Joint references of both legs as smooth periodic functions of time; see module docstring."""

    speed: float
    stride_time: float  # s
    series: dict  # JOINT_NAMES -> FourierSeries in rad (paper signs), phase of that leg
    events: dict  # phases (0..1 of the right cycle) of the four support events
    limits: dict  # joint -> (low, high) rad, the Table 1 assist range
    clip_width: float = np.deg2rad(0.5)  # rad, smoothing width of the limit (smooth_clip)
    clip_report: dict = field(default_factory=dict)

    @classmethod
    def from_parameters(cls, p: dict | None = None, speed: float | None = None) -> "GaitReference":
        p = p or _params.load()
        g = p["gait"]
        speed = float(g["speed_m_s"] if speed is None else speed)
        if not np.isfinite(speed) or speed <= 0:
            raise ValueError(f"walking speed must be a positive number of m/s, got {speed}")
        stride_time = 120.0 / cadence_at(speed, p)
        # The low-pass cutoff in harmonics of the source trial's own stride (its cadence in the table).
        kc = float(g["lowpass_cutoff_hz"]) * 120.0 / cadence_at(float(g["source_speed_m_s"]), p)
        series, stance_end = {}, {}
        for leg in LEGS:
            d = _read_csv(_params.data_path(f"{g['data_file']}_{leg}.csv"))
            pct = d["gait_cycle_percent"]
            keep = pct < 100.0  # 100 % repeats 0 %
            curves = {"hip": d["hip_flexion_deg"] - d["pelvis_tilt_deg"],
                      "knee": -d["knee_flexion_deg"],
                      "ankle": d["ankle_dorsiflexion_deg"]}
            for j, deg in curves.items():
                series[f"{leg}_{j}"] = FourierSeries(np.deg2rad(deg[keep]), int(g["harmonics"]), kc)
            stance_end[leg] = _crossing(pct / 100.0, d["grf_vertical_N_per_kg"],
                                        g["stance_grf_threshold_N_per_kg"], rising=False)
        events = {"right_heel_strike": 0.0,
                  "left_toe_off": (LEFT_PHASE_OFFSET + stance_end["left"]) % 1.0,
                  "left_heel_strike": LEFT_PHASE_OFFSET,
                  "right_toe_off": stance_end["right"]}
        r = p["joint_ranges_deg"]
        limits = {"hip": tuple(np.deg2rad(r["hip_assist"])), "knee": tuple(np.deg2rad(r["knee_assist"]))}
        ref = cls(speed, stride_time, series, events, limits, np.deg2rad(g["clip_smoothing_deg"]))
        ref.clip_report = ref._clip_report()
        return ref

    # ------------------------------------------------------------------ phase and support
    @property
    def cadence(self) -> float:
        return 120.0 / self.stride_time

    def phase(self, t):
        """Phase 0..1 of the right gait cycle at time t (s), t = 0 at a right heel strike."""
        return np.mod(np.asarray(t, dtype=float) / self.stride_time, 1.0)

    def support(self, phase):
        """Support state per phase: DOUBLE, SINGLE_RIGHT (right foot on the ground) or SINGLE_LEFT."""
        ph = np.mod(np.asarray(phase, dtype=float), 1.0)
        e = self.events
        right_on = ph < e["right_toe_off"]
        left_on = (ph >= e["left_heel_strike"]) | (ph < e["left_toe_off"])
        return np.where(right_on & left_on, DOUBLE, np.where(right_on, SINGLE_RIGHT, SINGLE_LEFT))

    def hind_leg_is_right(self, phase):
        """In double support, whether the right leg is the hind (trailing) one: true from left heel
        strike to right toe-off, false from right heel strike to left toe-off."""
        return np.mod(np.asarray(phase, dtype=float), 1.0) >= self.events["left_heel_strike"]

    # ------------------------------------------------------------------ references
    def _coefficients(self):
        """Fourier coefficients of all JOINT_NAMES stacked (built once): a0 (6,), a, b (6, H), w (H,)."""
        if getattr(self, "_coef", None) is None:
            ser = [self.series[n] for n in JOINT_NAMES]
            self._coef = (np.array([f.a0 for f in ser]), np.stack([f.a for f in ser]),
                          np.stack([f.b for f in ser]), 2.0 * np.pi * ser[0].k,
                          np.array([LEFT_PHASE_OFFSET if n.startswith("left") else 0.0 for n in JOINT_NAMES]))
            lim = [(i, self.limits[n.split("_")[1]]) for i, n in enumerate(JOINT_NAMES) if n.split("_")[1] in self.limits]
            self._clip = (np.array([i for i, _ in lim]), np.array([l[0] for _, l in lim]), np.array([l[1] for _, l in lim]))
        return self._coef

    def evaluate_phase(self, phase, clip: bool = True):
        """Positions (rad), d/dphase and d2/dphase2 of JOINT_NAMES, arrays (..., 6)."""
        a0, A, B, w, offset = self._coefficients()
        ph = np.asarray(phase, dtype=float)
        arg = (ph[..., None] - offset)[..., None] * w          # (..., 6, H)
        c, s = np.cos(arg), np.sin(arg)
        pos = a0 + np.sum(c * A + s * B, axis=-1)
        d1 = np.sum((c * B - s * A) * w, axis=-1)
        d2 = -np.sum((c * A + s * B) * w**2, axis=-1)
        if clip:
            idx, lo, hi = self._clip
            y, dy, ddy = smooth_clip(pos[..., idx], d1[..., idx], d2[..., idx], lo, hi, self.clip_width)
            pos, d1, d2 = pos.copy(), d1.copy(), d2.copy()
            pos[..., idx], d1[..., idx], d2[..., idx] = y, dy, ddy
        return pos, d1, d2

    def evaluate(self, t, clip: bool = True):
        """(position rad, velocity rad/s, acceleration rad/s^2) of JOINT_NAMES at times t (s)."""
        pos, dph, ddph = self.evaluate_phase(self.phase(t), clip)
        return pos, dph / self.stride_time, ddph / self.stride_time**2

    def _clip_report(self, n: int = 2000) -> dict:
        ph = np.arange(n) / n
        raw = self.evaluate_phase(ph, clip=False)[0]
        rep = {}
        for i, name in enumerate(JOINT_NAMES):
            joint = name.split("_")[1]
            if joint not in self.limits:
                continue
            lo, hi = self.limits[joint]
            excess = np.maximum(raw[:, i] - hi, 0.0) + np.maximum(lo - raw[:, i], 0.0)
            clipped = self.evaluate_phase(ph, clip=True)[0][:, i]
            rep[name] = {"clipped_fraction": float(np.mean(excess > 0)),
                         "max_excess_deg": float(np.rad2deg(excess.max())),
                         "max_change_deg": float(np.rad2deg(np.abs(clipped - raw[:, i]).max()))}
        return rep
