"""The measured loads of the source trial (Fukuchi et al. 2018, WBDS01, 0.85 m/s) as functions of
the gait phase: ground reaction force per leg, the published joint moments, the pelvis tilt.

All come from the same two files as the joint curves (data/fukuchi2018_WBDS01_T03_0p85ms_*.csv):
- GRF per leg, anterior-posterior (+ forward) and vertical (+ up), N per kg of body mass
  (columns grf_ap_N_per_kg, grf_vertical_N_per_kg).
- Published internal joint moments (the data set's own 3-D inverse dynamics), N m per kg, turned
  into the paper's signs here: hip + flexor (as published), knee + extensor (= -knee flexor moment,
  the paper's knee flexion is -), ankle + dorsiflexor.
- Pelvis tilt (deg, + anterior) -- the same pelvis in both files.

Each file is normalised to its own leg's cycle. The left cycle is placed ``gait.LEFT_PHASE_OFFSET``
(0.5) of the right cycle later, as the joint curves are; ``left_offset_from_pelvis_tilt`` measures
it from the data (the pelvis tilt of the two files is one signal: the shift that aligns them).

Filtering: the forces are low-pass filtered at the joint curves' cutoff (``gait.lowpass_cutoff_hz``),
because inverse dynamics with forces sharper than the kinematics puts a spike on the hip and knee at
every heel strike (the rising force is not met by the leg's deceleration, which the filtered
kinematics no longer hold; Bisseling & Hof 2006, Kristianslund et al. 2012: filter both alike).
Unfiltered, the model's hip torque stepped 21-24 N m per 1 % at heel strike against the published
moments' 7-10. The filter is a periodic convolution with a Hann kernel of width 1/cutoff (gain 1/2
at the cutoff, as the Butterworth's): a non-negative kernel of finite width, so the vertical force
never turns negative and is exactly zero in mid-swing, where a Fourier-domain filter would ring
(-0.3 N/kg in swing). The force transfer between the feet is blended over that width as the
measured forces blend it, only smoother. Interpolation between the 1 % samples: shape-preserving
cubic (PCHIP) over the periodic samples (C1 in phase, no overshoot). The pelvis tilt, which the
torso's accelerations are taken from, is a Fourier series with the joint curves' filter.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from . import params as _params
from .gait import LEFT_PHASE_OFFSET, LEGS, FourierSeries, _read_csv, cadence_at

#: Published moment columns -> sign that turns them into the paper's convention.
MOMENT_SIGNS = {"hip": 1.0, "knee": -1.0, "ankle": 1.0}


def periodic_pchip(samples, pad: int = 3) -> PchipInterpolator:
    """PCHIP through uniform periodic samples y[0..n-1] at phase k/n (axis 0), evaluated at any
    phase (wrap with ``% 1.0`` before calling). ``pad`` samples on each side make the wrap C1."""
    y = np.asarray(samples, dtype=float)
    n = y.shape[0]
    idx = np.arange(-pad, n + pad + 1)
    return PchipInterpolator(idx / n, y[idx % n], axis=0)


def hann_lowpass(samples, cutoff_hz: float, period_s: float):
    """Periodic samples (axis 0, uniform over one cycle of ``period_s`` seconds) convolved with a
    Hann kernel of width 1/cutoff_hz (normalised to unit sum): gain 1/2 at the cutoff."""
    y = np.asarray(samples, dtype=float)
    n = y.shape[0]
    half = 0.5 / cutoff_hz / (period_s / n)           # half width in samples
    j = np.arange(-int(np.ceil(half)), int(np.ceil(half)) + 1)
    w = np.where(np.abs(j) < half, 0.5 * (1.0 + np.cos(np.pi * j / half)), 0.0)
    w /= w.sum()
    return sum(wk * np.roll(y, -jk, axis=0) for jk, wk in zip(j, w) if wk > 0)


class MeasuredLoads:
    """Per-leg loads of the source trial in its own units (per kg of body mass)."""

    def __init__(self, p: dict | None = None):
        p = p or _params.load()
        g = p["gait"]
        self.source_stride_time = 120.0 / cadence_at(float(g["source_speed_m_s"]), p)
        kc = float(g["lowpass_cutoff_hz"]) * self.source_stride_time
        self.cutoff_hz = float(g["lowpass_cutoff_hz"])
        self.raw, self.grf, self.moment = {}, {}, {}
        for leg in LEGS:
            d = _read_csv(_params.data_path(f"{g['data_file']}_{leg}.csv"))
            keep = d["gait_cycle_percent"] < 100.0  # the 100 % row repeats 0 %
            self.raw[leg] = {k: v[keep] for k, v in d.items()}
            r = self.raw[leg]
            # (n, 2): AP, vertical in N/kg, on the leg's own cycle, filtered like the kinematics
            self.grf[leg] = periodic_pchip(self.lowpass(self.raw_grf(leg)))
            self.moment[leg] = {j: MOMENT_SIGNS[j] * r[f"{j}_moment_Nm_per_kg"] for j in MOMENT_SIGNS}
        tilt = np.deg2rad(self.raw["right"]["pelvis_tilt_deg"])
        self.tilt = FourierSeries(tilt, int(g["harmonics"]), kc)
        self.offset = {"right": 0.0, "left": LEFT_PHASE_OFFSET}

    def raw_grf(self, leg: str):
        """(n, 2) measured GRF (AP, vertical), N/kg, at the leg's own cycle samples."""
        r = self.raw[leg]
        return np.stack([r["grf_ap_N_per_kg"], r["grf_vertical_N_per_kg"]], -1)

    def lowpass(self, samples):
        """The force filter (see module docstring) on samples of the source trial's cycle."""
        return hann_lowpass(samples, self.cutoff_hz, self.source_stride_time)

    @property
    def samples(self) -> int:
        return self.raw["right"]["gait_cycle_percent"].size

    def leg_phase(self, leg: str, phase):
        """Phase of ``leg``'s own cycle at phase (0..1) of the right cycle."""
        return np.mod(np.asarray(phase, dtype=float) - self.offset[leg], 1.0)

    def grf_per_kg(self, leg: str, phase):
        """(..., 2) filtered GRF of ``leg`` (AP + forward, vertical + up), N/kg, at right-cycle phases."""
        return self.grf[leg](self.leg_phase(leg, phase))

    def torso_phase(self, phase):
        """Torso angle from the vertical (rad, + leaning forward) and its first two derivatives
        with respect to phase: the pelvis tilt minus its cycle mean. The mean is removed because
        a marker-defined pelvis frame is tilted 10-15 deg anteriorly when the person stands
        upright (here 13.9 deg mean); its variation over the stride is the measured motion."""
        ph = np.asarray(phase, dtype=float)
        arg = ph[..., None] * 2.0 * np.pi * self.tilt.k
        c, s = np.cos(arg), np.sin(arg)
        w = 2.0 * np.pi * self.tilt.k
        pos = np.sum(c * self.tilt.a + s * self.tilt.b, axis=-1)
        d1 = np.sum((c * self.tilt.b - s * self.tilt.a) * w, axis=-1)
        d2 = -np.sum((c * self.tilt.a + s * self.tilt.b) * w**2, axis=-1)
        return pos, d1, d2

    def published_moment(self, leg: str, joint: str, phase):
        """Published moment (N m/kg, paper sign) of ``leg``/``joint`` at right-cycle phases,
        linear between the 1 % samples (for the comparison, which samples at the data's phases)."""
        y = self.moment[leg][joint]
        x = np.arange(y.size + 1) / y.size
        return np.interp(self.leg_phase(leg, phase), x, np.r_[y, y[0]])

    def left_offset_from_pelvis_tilt(self, resolution: int = 20000) -> float:
        """Shift (fraction of the right cycle) that best aligns the left file's pelvis tilt with the
        right file's: tilt_right(phi + shift) ~ tilt_left(phi); searched over 0.25..0.75, with the
        samples' Fourier interpolation (sub-sample resolution)."""
        r = np.fft.rfft(self.raw["right"]["pelvis_tilt_deg"])
        lf = np.fft.rfft(self.raw["left"]["pelvis_tilt_deg"])
        k = np.arange(1, r.size)
        shifts = np.linspace(0.25, 0.75, resolution)
        # sum_n r(n/N + s) l(n/N) over the cycle = sum_k Re(R_k conj(L_k) e^{2 pi i k s}) (k >= 1)
        cc = np.real((r[k] * np.conj(lf[k]))[None, :] * np.exp(2j * np.pi * np.outer(shifts, k))).sum(1)
        return float(shifts[np.argmax(cc)])
