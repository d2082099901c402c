//! Vibration dose value and crest factor of the weighted driver acceleration, from the signal
//! synthesised over the measuring window (ISO 2631-1 §6.3: VDV = (∫ a_w⁴ dt)^¼, in m/s^1.75;
//! crest factor = peak |a_w| / RMS a_w). Report values, not objectives.
//!
//! The harmonics sit at `ω_0 + k Δω`, so the signal is `Im(e^{iω_0 t} S(t))` with `S`
//! periodic in the road period; one FFT gives `S` on a fine grid and the window then costs a
//! complex multiply per sample (the steady evaluator synthesises its maxima the same way).

use crate::fft::Synthesis;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Grid samples per cycle of the highest harmonic. The fourth power and the peak need a
/// finer grid than an RMS: at 16 samples per cycle a sampled peak is at most
/// 1 − cos(π/16) ≈ 2 % low, and only for content at the band top, which Wk attenuates.
pub const SAMPLES_PER_CYCLE: usize = 16;

/// Most grid samples one synthesis may use (memory and time bound for any valid setup).
pub const MAX_SAMPLES: usize = 8_000_000;

/// The weighted signal over the window, as a sum of harmonics.
#[derive(Debug, Clone)]
pub struct WindowSignal<'a> {
    /// Complex amplitude of each harmonic: the signal is `Im Σ Y_k e^{iω_k t}`.
    pub coef: &'a [Complex64],
    /// Angular frequency of the first harmonic (rad/s).
    pub omega0_rad_per_s: f64,
    /// Spacing of the harmonics (rad/s); the period `P = 2π/Δω`.
    pub domega_rad_per_s: f64,
    /// Window start (s).
    pub t0_s: f64,
    /// Whole periods in the window.
    pub periods: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DoseValues {
    /// Vibration dose value over the window (m/s^1.75).
    pub vdv_m_per_s175: f64,
    /// Largest |a_w| on the grid (m/s²).
    pub peak_m_per_s2: f64,
    /// RMS of the grid samples (m/s²), for the crest factor.
    pub rms_m_per_s2: f64,
    /// peak / RMS (a pure tone gives √2).
    pub crest_factor: f64,
    /// Window length (s).
    pub window_s: f64,
}

impl WindowSignal<'_> {
    /// Samples per period: enough for [`SAMPLES_PER_CYCLE`] at the top harmonic, at least
    /// one more than the harmonics, a power of two.
    pub fn samples_per_period(&self) -> usize {
        let n = self.coef.len();
        let top = self.omega0_rad_per_s / self.domega_rad_per_s + n as f64;
        let want = (top.ceil() as usize).saturating_mul(SAMPLES_PER_CYCLE);
        want.max(n + 1).next_power_of_two()
    }

    /// VDV, peak and crest factor over the window.
    pub fn dose(&self) -> DoseValues {
        let n = self.coef.len();
        let period_s = 2.0 * PI / self.domega_rad_per_s;
        let window_s = period_s * self.periods as f64;
        if n == 0 || self.periods == 0 {
            return DoseValues {
                vdv_m_per_s175: 0.0,
                peak_m_per_s2: 0.0,
                rms_m_per_s2: 0.0,
                crest_factor: 0.0,
                window_s,
            };
        }
        let m = self
            .samples_per_period()
            .min(MAX_SAMPLES / self.periods.max(1))
            .max(n + 1);
        let mut s = vec![Complex64::default(); m];
        s[..n].copy_from_slice(self.coef);
        Synthesis::new(m).run(&mut s);
        let h = period_s / m as f64;
        let first = (self.t0_s / h - 1e-9).ceil().max(0.0) as usize;
        let ratio = self.omega0_rad_per_s / self.domega_rad_per_s;
        let (mut sum2, mut sum4, mut peak) = (0.0f64, 0.0f64, 0.0f64);
        let total = self.periods * m;
        for j in 0..total {
            let idx = (first + j) % m;
            // The carrier's phase from the sample number, so no rounding accumulates.
            let phase = 2.0 * PI * ratio * ((first + j) as f64 / m as f64);
            let (sn, cs) = libm::sincos(phase);
            let v = cs * s[idx].im + sn * s[idx].re;
            let v2 = v * v;
            sum2 += v2;
            sum4 += v2 * v2;
            if v.abs() > peak {
                peak = v.abs();
            }
        }
        let rms = f64::sqrt(sum2 / total as f64);
        DoseValues {
            vdv_m_per_s175: libm::pow(sum4 * h, 0.25),
            peak_m_per_s2: peak,
            rms_m_per_s2: rms,
            crest_factor: if rms > 0.0 { peak / rms } else { 0.0 },
            window_s,
        }
    }
}
