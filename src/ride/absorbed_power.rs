//! Vertical absorbed power at the seat after Pradko and Lee, the ride measure of the US Army
//! mobility models (6 W is their classic ride limit).
//!
//! The transfer function, in the Laplace variable s (rad/s), takes the vertical acceleration
//! in ft/s² and gives a signal whose mean square is the absorbed power in watts:
//!
//! `H(s) = 14.5 s (s + 44) / ((s + 63)(s² + 24 s + 750))`
//!
//! It is the continuous filter behind the discrete "absorbed power vertical" filter of Project
//! Chrono (`src/chrono/utils/ChFilters.cpp`, `ChAbsorbed_Power_Vertical`), recovered exactly
//! from its bilinear-transform coefficients; docs/MODEL.md gives the derivation and says
//! why this and not the original tables of Pradko and Lee.

use super::filter::Cascade;
use super::filter::Section;
use num_complex::Complex64;
use std::f64::consts::PI;

/// Feet per metre: the transfer function wants ft/s².
pub const FT_PER_M: f64 = 1.0 / 0.3048;

/// Pradko–Lee vertical absorbed-power transfer function as two sections:
/// `14.5 s / (s + 63)` and `(s + 44) / (s² + 24 s + 750)`.
pub fn transfer() -> Cascade {
    Cascade {
        sections: vec![
            Section {
                num: [0.0, 14.5, 0.0],
                den: [63.0, 1.0, 0.0],
                prewarp_rad_per_s: 63.0,
            },
            Section {
                num: [44.0, 1.0, 0.0],
                den: [750.0, 24.0, 1.0],
                prewarp_rad_per_s: f64::sqrt(750.0),
            },
        ],
    }
}

/// `H(i 2π f)` per ft/s² of acceleration.
pub fn response(f_hz: f64) -> Complex64 {
    transfer().response(2.0 * PI * f_hz)
}

/// Absorbed power (W) of a sinusoidal vertical acceleration of amplitude `amplitude_m_per_s2`
/// at `f_hz`: the mean square of the filtered tone, `|H|² (A·ft/m)² / 2`.
pub fn tone_power_w(amplitude_m_per_s2: f64, f_hz: f64) -> f64 {
    let a_ft = amplitude_m_per_s2 * FT_PER_M;
    response(f_hz).norm_sqr() * a_ft * a_ft / 2.0
}
