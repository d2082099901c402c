//! Ride metrics a tracked-vehicle designer is held to, beyond the paper's five indexes:
//! ISO 2631-1 weighted acceleration a_w and its comfort band, Pradko–Lee absorbed power,
//! VDV and crest factor, the ride-limited speed, and the obstacle shock.
//!
//! The steady metrics are exact per harmonic: each is a weighting `|W(f)|²` applied to the
//! driver-seat acceleration amplitudes at the road harmonics, so a metric costs one pass
//! over the harmonics once those amplitudes exist ([`DriverHarmonics`], or any caller that
//! already holds them, through [`weighted_rms`] and [`absorbed_power_w`]).

pub mod absorbed_power;
pub mod filter;
pub mod iso2631;
pub mod ride_limit;
pub mod shock;
pub mod vdv;

use crate::error::InputError;
use crate::model::Model;
use crate::response::steady::response_at;
use crate::response::{Conditions, Window};
use crate::road::Road;
use crate::vehicle::{Allocation, Vehicle};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

pub use iso2631::ComfortBand;

/// Complex vertical acceleration of the body above wheel 1 (the driver) at each road
/// harmonic: the signal is `Im Σ A_k e^{iω_k t}` (m/s²).
#[derive(Debug, Clone, PartialEq)]
pub struct DriverHarmonics {
    /// Frequency of each harmonic (Hz).
    pub freq_hz: Vec<f64>,
    pub acc_m_per_s2: Vec<Complex64>,
}

impl DriverHarmonics {
    /// Solves every harmonic of `road` at `speed_m_per_s`. `vehicle` and `alloc` must be
    /// validated. Uses the steady evaluator's per-harmonic kernel ([`response_at`]).
    pub fn solve(
        vehicle: &Vehicle,
        alloc: &Allocation,
        road: &Road,
        speed_m_per_s: f64,
    ) -> DriverHarmonics {
        let delays = vehicle.delay_distances_m();
        let w1 = &vehicle.wheels[0];
        let mut q = vec![Complex64::default(); vehicle.wheel_count()];
        let mut freq_hz = Vec::with_capacity(road.len());
        let mut acc = Vec::with_capacity(road.len());
        for k in 0..road.len() {
            for (i, w) in vehicle.wheels.iter().enumerate() {
                q[i] = road.wheel_amplitude(w.ly_m > 0.0, delays[i], k);
            }
            let f = speed_m_per_s * road.n_cycles_per_m[k];
            let omega = 2.0 * PI * f;
            let (u, _) = response_at(vehicle, alloc, omega, &q);
            let z1 = u[0] + u[1] * w1.lz_m + u[2] * w1.ly_m;
            freq_hz.push(f);
            acc.push(z1 * -(omega * omega));
        }
        DriverHarmonics {
            freq_hz,
            acc_m_per_s2: acc,
        }
    }

    /// RMS of the unweighted acceleration (m/s²): PI1.
    pub fn rms_m_per_s2(&self) -> f64 {
        f64::sqrt(self.acc_m_per_s2.iter().map(|a| a.norm_sqr()).sum::<f64>() / 2.0)
    }

    /// ISO 2631-1 Wk-weighted RMS acceleration a_w (m/s²).
    pub fn aw_m_per_s2(&self) -> f64 {
        weighted_rms(&self.freq_hz, &self.acc_m_per_s2)
    }

    /// Pradko–Lee vertical absorbed power (W).
    pub fn absorbed_power_w(&self) -> f64 {
        absorbed_power_w(&self.freq_hz, &self.acc_m_per_s2)
    }

    /// The Wk-weighted amplitudes `W(f_k) A_k`.
    pub fn weighted(&self) -> Vec<Complex64> {
        let wk = iso2631::wk();
        self.freq_hz
            .iter()
            .zip(&self.acc_m_per_s2)
            .map(|(f, a)| wk.response(2.0 * PI * f) * a)
            .collect()
    }
}

/// Exact Wk-weighted RMS of a sum of harmonics `Im Σ A_k e^{i2πf_k t}` (m/s²):
/// `sqrt(Σ |Wk(f_k)|² |A_k|² / 2)`.
pub fn weighted_rms(freq_hz: &[f64], acc_m_per_s2: &[Complex64]) -> f64 {
    let wk = iso2631::wk();
    let ms: f64 = freq_hz
        .iter()
        .zip(acc_m_per_s2)
        .map(|(&f, a)| {
            let g = wk.gain(f);
            g * g * a.norm_sqr()
        })
        .sum();
    f64::sqrt(ms / 2.0)
}

/// Exact Pradko–Lee absorbed power of a sum of harmonics (W):
/// `Σ |H(f_k)|² |A_k ft/m|² / 2`.
pub fn absorbed_power_w(freq_hz: &[f64], acc_m_per_s2: &[Complex64]) -> f64 {
    let k2 = absorbed_power::FT_PER_M * absorbed_power::FT_PER_M;
    freq_hz
        .iter()
        .zip(acc_m_per_s2)
        .map(|(&f, a)| absorbed_power::response(f).norm_sqr() * a.norm_sqr() * k2)
        .sum::<f64>()
        / 2.0
}

/// a_w (m/s²) from a one-sided acceleration PSD sampled at the road harmonics, as
/// [`crate::response::steady::SteadyPlan::acc1_psd`] returns it (each harmonic's power
/// `|A_k|²/2` spread over its bin Δf): `sqrt(Σ |Wk(f_k)|² G_k Δf)`. The same exact value as
/// [`weighted_rms`]; for callers that hold the PSD rather than the amplitudes.
pub fn weighted_rms_from_psd(freq_hz: &[f64], psd_m2_per_s4_hz: &[f64]) -> f64 {
    let wk = iso2631::wk();
    let df = bin_width_hz(freq_hz);
    let ms: f64 = freq_hz
        .iter()
        .zip(psd_m2_per_s4_hz)
        .map(|(&f, g)| {
            let w = wk.gain(f);
            w * w * g * df
        })
        .sum();
    f64::sqrt(ms)
}

/// Absorbed power (W) from the same PSD: `Σ |H(f_k)|² G_k Δf (ft/m)²`.
pub fn absorbed_power_from_psd(freq_hz: &[f64], psd_m2_per_s4_hz: &[f64]) -> f64 {
    let k2 = absorbed_power::FT_PER_M * absorbed_power::FT_PER_M;
    let df = bin_width_hz(freq_hz);
    freq_hz
        .iter()
        .zip(psd_m2_per_s4_hz)
        .map(|(&f, g)| absorbed_power::response(f).norm_sqr() * g * df * k2)
        .sum()
}

/// Spacing of equally spaced harmonics (Hz); the road's harmonics always are.
fn bin_width_hz(freq_hz: &[f64]) -> f64 {
    match freq_hz {
        [a, b, ..] => b - a,
        // A single harmonic sits at the middle of its bin: f = (k + ½) Δf with k = 0.
        [a] => 2.0 * a,
        [] => 0.0,
    }
}

/// The ride metrics of one allocation on one road at one speed (steady state, at the driver
/// over wheel 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RideMetrics {
    /// ISO 2631-1 Wk-weighted RMS vertical acceleration (m/s²).
    pub aw_m_per_s2: f64,
    /// The Annex C comfort band(s) a_w falls in (they overlap).
    pub comfort_bands: Vec<ComfortBand>,
    /// Pradko–Lee vertical absorbed power (W).
    pub absorbed_power_w: f64,
    /// Vibration dose value of the weighted signal over the window (m/s^1.75).
    pub vdv_m_per_s175: f64,
    /// Peak |a_w| over the window / a_w (–).
    pub crest_factor: f64,
    /// Peak |a_w| over the window (m/s²).
    pub peak_weighted_m_per_s2: f64,
    /// Length of the window the VDV and crest factor cover (s).
    pub window_s: f64,
}

impl RideMetrics {
    /// Validates the inputs, then rates `alloc`: steady state, exact per harmonic, with VDV
    /// and crest factor from the weighted signal over the measuring window.
    pub fn evaluate(
        vehicle: &Vehicle,
        alloc: &Allocation,
        conditions: &Conditions,
    ) -> Result<RideMetrics, InputError> {
        check_model(vehicle, alloc)?;
        conditions.validate_steady(vehicle)?;
        let road = Road::new(&conditions.road, vehicle.rut_distance_m, conditions.seed);
        let window = Window::new(conditions, vehicle);
        let h = DriverHarmonics::solve(vehicle, alloc, &road, window.speed_m_per_s);
        Ok(Self::from_harmonics(&h, &window))
    }

    /// The metrics of `alloc` on a study setup's vehicle and main conditions (road, speed,
    /// seed, window).
    pub fn for_setup(
        setup: &crate::setup::Setup,
        alloc: &Allocation,
    ) -> Result<RideMetrics, InputError> {
        // The window a study of this setup measures over (settling sized to the design box).
        Self::evaluate(&setup.vehicle, alloc, &setup.run_conditions()?)
    }

    /// The metrics from driver harmonics already solved, over `window`.
    pub fn from_harmonics(h: &DriverHarmonics, window: &Window) -> RideMetrics {
        let aw = h.aw_m_per_s2();
        let weighted = h.weighted();
        let domega = if h.freq_hz.len() > 1 {
            2.0 * PI * (h.freq_hz[1] - h.freq_hz[0])
        } else {
            2.0 * PI / window.period_s
        };
        let dose = vdv::WindowSignal {
            coef: &weighted,
            omega0_rad_per_s: h.freq_hz.first().map_or(0.0, |f| 2.0 * PI * f),
            domega_rad_per_s: domega,
            t0_s: window.t0_s,
            periods: window.periods,
        }
        .dose();
        RideMetrics {
            aw_m_per_s2: aw,
            comfort_bands: iso2631::comfort_bands(aw),
            absorbed_power_w: h.absorbed_power_w(),
            vdv_m_per_s175: dose.vdv_m_per_s175,
            crest_factor: if aw > 0.0 {
                dose.peak_m_per_s2 / aw
            } else {
                0.0
            },
            peak_weighted_m_per_s2: dose.peak_m_per_s2,
            window_s: dose.window_s,
        }
    }

    pub fn comfort_label(&self) -> String {
        iso2631::comfort_label(self.aw_m_per_s2)
    }
}

/// Validates vehicle and allocation and refuses an allocation under which a wheel carries no
/// static load (the linear model would not apply). Returns the model and the static loads (N).
pub(crate) fn check_model(
    vehicle: &Vehicle,
    alloc: &Allocation,
) -> Result<(Model, Vec<f64>), InputError> {
    let model = Model::new(vehicle, alloc)?;
    let loads = model.static_loads_n();
    if let Some(i) = loads.iter().position(|&w| w <= 0.0 || w.is_nan()) {
        return Err(InputError::new(
            "allocation",
            format!(
                "wheel {} would carry no static load ({:.1} N) with this allocation, so the linear model does not apply",
                i + 1,
                loads[i]
            ),
        ));
    }
    Ok((model, loads))
}
