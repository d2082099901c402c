//! Road roughness: spatial spectra and their harmonic superposition (paper Eqs. 1–5, SPEC §3).
//!
//! A road is a finite sum of sines in distance. Each wheel sees its rut's profile delayed by
//! its distance behind wheel 1, and the right rut's phases blend the left's with fresh ones by
//! the coherence `ρ_k = exp(−2π d n_k^1.5)`. Every transcendental that feeds a reported number
//! goes through `libm`, so native and wasm builds produce the same bits.

use crate::error::{check_positive, check_range, InputError};
use num_complex::Complex64;
use rand::RngCore;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Correlation decay of the GJB rational spectra (1/m). SPEC §3.1 picks it; the paper does not say.
pub const GJB_ALPHA_PER_M: f64 = 0.25;

/// GJB 59.15-88 typical roads. Their levels are *calibrated* (SPEC §3.1), not published data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GjbRoad {
    Paved,
    Gobi,
    Rough,
    Gravel,
}

impl GjbRoad {
    pub const ALL: [GjbRoad; 4] = [
        GjbRoad::Paved,
        GjbRoad::Gobi,
        GjbRoad::Rough,
        GjbRoad::Gravel,
    ];

    /// Profile RMS (m). Gobi is set so the baseline gives PI1 = 2.371 m/s² at 50 km/h; the
    /// others scale Gobi by the paper's Table 1 body-acceleration ratios.
    pub fn sigma_m(self) -> f64 {
        match self {
            GjbRoad::Paved => 0.005402,
            GjbRoad::Gobi => 0.018665,
            GjbRoad::Rough => 0.023960,
            GjbRoad::Gravel => 0.033159,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            GjbRoad::Paved => "paved",
            GjbRoad::Gobi => "gobi",
            GjbRoad::Rough => "rough",
            GjbRoad::Gravel => "gravel",
        }
    }

    pub fn parse(s: &str) -> Option<GjbRoad> {
        GjbRoad::ALL.into_iter().find(|r| r.name() == s)
    }
}

/// ISO 8608 road classes, at the geometric mean of each class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum IsoClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl IsoClass {
    pub const ALL: [IsoClass; 8] = [
        IsoClass::A,
        IsoClass::B,
        IsoClass::C,
        IsoClass::D,
        IsoClass::E,
        IsoClass::F,
        IsoClass::G,
        IsoClass::H,
    ];

    /// G0 at n0 = 0.1 cycles/m (m³).
    pub fn g0_m3(self) -> f64 {
        let k = self as i32;
        16e-6 * f64::from(1 << (2 * k))
    }

    /// One class letter, `a` … `h` (either case).
    pub fn parse(s: &str) -> Option<IsoClass> {
        let c = s.to_ascii_uppercase();
        IsoClass::ALL.into_iter().find(|k| format!("{k:?}") == c)
    }
}

/// Reference spatial frequency of ISO 8608 (cycles/m).
pub const ISO_N0_CYCLES_PER_M: f64 = 0.1;

/// A one-sided spatial displacement spectrum G(n) in m³ against n in cycles/m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Spectrum {
    /// A calibrated GJB preset (rational, α = 0.25 1/m).
    Gjb { road: GjbRoad },
    /// ISO 8608 class, `G0 (n/n0)^−2`.
    Iso { class: IsoClass },
    /// `G0 (n/n0)^−w`.
    PowerLaw {
        g0_m3: f64,
        n0_cycles_per_m: f64,
        waviness: f64,
    },
    /// Exponential-correlation rational spectrum `4 σ² α / (α² + (2π n)²)`.
    Rational { sigma_m: f64, alpha_per_m: f64 },
}

impl Spectrum {
    pub fn psd_m3(&self, n_cycles_per_m: f64) -> f64 {
        match *self {
            Spectrum::Gjb { road } => rational(road.sigma_m(), GJB_ALPHA_PER_M, n_cycles_per_m),
            Spectrum::Iso { class } => {
                power_law(class.g0_m3(), ISO_N0_CYCLES_PER_M, 2.0, n_cycles_per_m)
            }
            Spectrum::PowerLaw {
                g0_m3,
                n0_cycles_per_m,
                waviness,
            } => power_law(g0_m3, n0_cycles_per_m, waviness, n_cycles_per_m),
            Spectrum::Rational {
                sigma_m,
                alpha_per_m,
            } => rational(sigma_m, alpha_per_m, n_cycles_per_m),
        }
    }

    /// A short human label, e.g. `gobi (GJB, calibrated)`.
    pub fn label(&self) -> String {
        match self {
            Spectrum::Gjb { road } => format!("{} (GJB, calibrated)", road.name()),
            Spectrum::Iso { class } => format!("ISO 8608 class {class:?}"),
            Spectrum::PowerLaw { .. } => "custom power law".into(),
            Spectrum::Rational { .. } => "custom rational".into(),
        }
    }

    /// `gobi`, `iso-c`, …: the names the CLI accepts.
    pub fn parse(name: &str) -> Option<Spectrum> {
        if let Some(road) = GjbRoad::parse(name) {
            return Some(Spectrum::Gjb { road });
        }
        name.strip_prefix("iso-")
            .filter(|class| class.len() == 1)
            .and_then(IsoClass::parse)
            .map(|class| Spectrum::Iso { class })
    }

    pub fn validate(&self) -> Result<(), InputError> {
        match *self {
            Spectrum::Gjb { .. } | Spectrum::Iso { .. } => Ok(()),
            Spectrum::PowerLaw {
                g0_m3,
                n0_cycles_per_m,
                waviness,
            } => {
                check_range("road.spectrum.g0_m3", g0_m3, 0.0, 1.0, "m³")?;
                check_positive(
                    "road.spectrum.n0_cycles_per_m",
                    n0_cycles_per_m,
                    10.0,
                    "cycles/m",
                )?;
                check_range("road.spectrum.waviness", waviness, 0.5, 4.0, "")
            }
            Spectrum::Rational {
                sigma_m,
                alpha_per_m,
            } => {
                check_range("road.spectrum.sigma_m", sigma_m, 0.0, 1.0, "m")?;
                check_positive("road.spectrum.alpha_per_m", alpha_per_m, 100.0, "1/m")
            }
        }
    }
}

fn rational(sigma_m: f64, alpha_per_m: f64, n: f64) -> f64 {
    let w = 2.0 * PI * n;
    4.0 * sigma_m * sigma_m * alpha_per_m / (alpha_per_m * alpha_per_m + w * w)
}

fn power_law(g0: f64, n0: f64, w: f64, n: f64) -> f64 {
    g0 * libm::pow(n / n0, -w)
}

/// How the spectrum is discretised into harmonics (SPEC §3.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadSetup {
    pub spectrum: Spectrum,
    /// Number of equal bins N over the band.
    pub harmonics: usize,
    /// Lower band edge (cycles/m).
    pub n_lo_cycles_per_m: f64,
    /// Upper band edge (cycles/m).
    pub n_hi_cycles_per_m: f64,
}

impl Default for RoadSetup {
    fn default() -> Self {
        RoadSetup {
            spectrum: Spectrum::Gjb {
                road: GjbRoad::Gobi,
            },
            harmonics: 200,
            n_lo_cycles_per_m: 0.011,
            n_hi_cycles_per_m: 2.83,
        }
    }
}

/// Lowest band edge (cycles/m): a 1 km wavelength. Longer ones are the terrain, not roughness:
/// at 150 km/h they excite below 0.05 Hz, far under any body mode.
pub const MIN_BAND_CYCLES_PER_M: f64 = 1e-3;
/// Highest band edge (cycles/m): a 5 cm wavelength, about a track-pad pitch; the track
/// bridges anything shorter.
pub const MAX_BAND_CYCLES_PER_M: f64 = 20.0;
/// Largest profile RMS over the band (m). ISO 8608 class H, the roughest class, gives 0.49 m
/// over the default band.
pub const MAX_PROFILE_RMS_M: f64 = 0.5;

/// Most harmonics a road may have: bounds the cost of one evaluation.
pub const MAX_HARMONICS: usize = 4096;

impl RoadSetup {
    pub fn validate(&self) -> Result<(), InputError> {
        self.spectrum.validate()?;
        if self.harmonics < 1 || self.harmonics > MAX_HARMONICS {
            return Err(InputError::new(
                "road.harmonics",
                format!(
                    "must be a whole number from 1 to {MAX_HARMONICS}, got {}",
                    self.harmonics
                ),
            ));
        }
        check_range(
            "road.n_lo_cycles_per_m",
            self.n_lo_cycles_per_m,
            MIN_BAND_CYCLES_PER_M,
            10.0,
            "cycles/m",
        )?;
        check_range(
            "road.n_hi_cycles_per_m",
            self.n_hi_cycles_per_m,
            MIN_BAND_CYCLES_PER_M,
            MAX_BAND_CYCLES_PER_M,
            "cycles/m",
        )?;
        if self.n_hi_cycles_per_m <= self.n_lo_cycles_per_m {
            return Err(InputError::new(
                "road.n_hi_cycles_per_m",
                format!(
                    "must be above road.n_lo_cycles_per_m ({}), got {}",
                    self.n_lo_cycles_per_m, self.n_hi_cycles_per_m
                ),
            ));
        }
        // The profile the harmonics carry, `Σ G(n_k) Δn`: a steep spectrum over a band that
        // reaches very long wavelengths would otherwise pass as a road metres high.
        let dn = self.dn_cycles_per_m();
        let variance: f64 = (0..self.harmonics)
            .map(|k| {
                self.spectrum
                    .psd_m3(self.n_lo_cycles_per_m + (k as f64 + 0.5) * dn)
                    * dn
            })
            .sum();
        if !variance.is_finite() || f64::sqrt(variance) > MAX_PROFILE_RMS_M {
            return Err(InputError::new(
                "road.spectrum",
                format!(
                    "this spectrum over [{}, {}] cycles/m gives a profile RMS of {:.3} m; no real road exceeds {MAX_PROFILE_RMS_M} m (ISO 8608 class H over the default band is 0.49 m): lower the level or raise road.n_lo_cycles_per_m",
                    self.n_lo_cycles_per_m,
                    self.n_hi_cycles_per_m,
                    f64::sqrt(variance)
                ),
            ));
        }
        Ok(())
    }

    /// Bin width Δn (cycles/m).
    pub fn dn_cycles_per_m(&self) -> f64 {
        (self.n_hi_cycles_per_m - self.n_lo_cycles_per_m) / self.harmonics as f64
    }
}

/// One realisation of the two ruts: the same for every particle of a search (paper assumption 3).
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    /// Spatial frequency of each harmonic, at bin midpoints (cycles/m).
    pub n_cycles_per_m: Vec<f64>,
    /// Amplitude `sqrt(2 G(n_k) Δn)` (m).
    pub amplitude_m: Vec<f64>,
    pub phase_left_rad: Vec<f64>,
    pub phase_right_rad: Vec<f64>,
    /// Bin width Δn (cycles/m).
    pub dn_cycles_per_m: f64,
}

/// A uniform draw in [0, 1) from the top 53 bits: a fixed, documented mapping, so the stream
/// is the same on every platform and does not depend on `rand`'s distribution internals.
pub fn unit_f64(rng: &mut impl RngCore) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

impl Road {
    /// Draws the phases from `seed`: all left phases first, then all fresh right phases ψ_k.
    pub fn new(setup: &RoadSetup, rut_distance_m: f64, seed: u64) -> Road {
        let n = setup.harmonics;
        let dn = setup.dn_cycles_per_m();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n_k: Vec<f64> = (0..n)
            .map(|k| setup.n_lo_cycles_per_m + (k as f64 + 0.5) * dn)
            .collect();
        let amplitude_m = n_k
            .iter()
            .map(|&nk| f64::sqrt(2.0 * setup.spectrum.psd_m3(nk) * dn))
            .collect();
        let phase_left_rad: Vec<f64> = (0..n).map(|_| 2.0 * PI * unit_f64(&mut rng)).collect();
        let psi: Vec<f64> = (0..n).map(|_| 2.0 * PI * unit_f64(&mut rng)).collect();
        let phase_right_rad = (0..n)
            .map(|k| {
                let rho = coherence(rut_distance_m, n_k[k]);
                let fresh = f64::sqrt(1.0 - rho);
                (rho * phase_left_rad[k] + fresh * psi[k]) / (rho + fresh)
            })
            .collect();
        Road {
            n_cycles_per_m: n_k,
            amplitude_m,
            phase_left_rad,
            phase_right_rad,
            dn_cycles_per_m: dn,
        }
    }

    pub fn len(&self) -> usize {
        self.n_cycles_per_m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.n_cycles_per_m.is_empty()
    }

    /// Profile variance carried by the harmonics, `Σ a_k²/2` (m²).
    pub fn variance_m2(&self) -> f64 {
        self.amplitude_m.iter().map(|a| a * a / 2.0).sum()
    }

    pub fn phases(&self, left: bool) -> &[f64] {
        if left {
            &self.phase_left_rad
        } else {
            &self.phase_right_rad
        }
    }

    /// Height of a rut at distance `s_m` along the road (m): the direct sum, for tests and
    /// single points. Evaluators synthesise whole windows by FFT instead.
    pub fn height_m(&self, left: bool, s_m: f64) -> f64 {
        let ph = self.phases(left);
        (0..self.len())
            .map(|k| {
                self.amplitude_m[k] * libm::sin(2.0 * PI * self.n_cycles_per_m[k] * s_m + ph[k])
            })
            .sum()
    }

    /// Complex amplitude of harmonic k at a wheel `delay_m` behind wheel 1, such that the
    /// wheel's input is `Im(Σ_k Q_k e^{i ω_k t})`.
    pub fn wheel_amplitude(&self, left: bool, delay_m: f64, k: usize) -> Complex64 {
        let phase = self.phases(left)[k] - 2.0 * PI * self.n_cycles_per_m[k] * delay_m;
        Complex64::new(libm::cos(phase), libm::sin(phase)) * self.amplitude_m[k]
    }
}

/// Left/right phase coherence of harmonic n (paper Eq. 4).
pub fn coherence(rut_distance_m: f64, n_cycles_per_m: f64) -> f64 {
    libm::exp(-2.0 * PI * rut_distance_m * libm::pow(n_cycles_per_m, 1.5))
}
