//! Rational analog filters, evaluated exactly on the frequency axis (what the steady metrics
//! use) and discretised section by section with the bilinear transform (what a time-domain
//! chain uses: the cross-check of the steady a_w, and the legacy shock low-pass).

use num_complex::Complex64;
use std::f64::consts::PI;

/// One analog second-order section `(b0 + b1 s + b2 s²) / (a0 + a1 s + a2 s²)`, with the
/// angular frequency (rad/s) at which its discretisation is pre-warped to be exact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    pub num: [f64; 3],
    pub den: [f64; 3],
    pub prewarp_rad_per_s: f64,
}

impl Section {
    /// Complex gain at `s = iω`.
    pub fn response(&self, omega_rad_per_s: f64) -> Complex64 {
        let s = Complex64::new(0.0, omega_rad_per_s);
        let poly = |c: &[f64; 3]| Complex64::new(c[0], 0.0) + s * c[1] + s * s * c[2];
        poly(&self.num) / poly(&self.den)
    }

    /// Second-order Butterworth-type low-pass `ω² / (s² + ω s / Q + ω²)`.
    pub fn low_pass(f_hz: f64, q: f64) -> Section {
        let w = 2.0 * PI * f_hz;
        Section {
            num: [w * w, 0.0, 0.0],
            den: [w * w, w / q, 1.0],
            prewarp_rad_per_s: w,
        }
    }

    /// Second-order high-pass `s² / (s² + ω s / Q + ω²)`.
    pub fn high_pass(f_hz: f64, q: f64) -> Section {
        let w = 2.0 * PI * f_hz;
        Section {
            num: [0.0, 0.0, 1.0],
            den: [w * w, w / q, 1.0],
            prewarp_rad_per_s: w,
        }
    }
}

/// A cascade of sections.
#[derive(Debug, Clone, PartialEq)]
pub struct Cascade {
    pub sections: Vec<Section>,
}

impl Cascade {
    pub fn response(&self, omega_rad_per_s: f64) -> Complex64 {
        self.sections.iter().fold(Complex64::new(1.0, 0.0), |g, s| {
            g * s.response(omega_rad_per_s)
        })
    }

    /// |H(f)|.
    pub fn gain(&self, f_hz: f64) -> f64 {
        // `norm_sqr` and `sqrt`, not `norm` (std's hypot): the bits must match in wasm.
        f64::sqrt(self.response(2.0 * PI * f_hz).norm_sqr())
    }

    /// An `n`-pole Butterworth low-pass at `fc_hz` (n even), as biquads.
    pub fn butterworth_low_pass(poles: usize, fc_hz: f64) -> Cascade {
        let pairs = poles / 2;
        let sections = (0..pairs)
            .map(|k| {
                // Pole pair k at angle (2k + 1)π / (2n) from the imaginary axis.
                let theta = (2 * k + 1) as f64 * PI / (2 * poles) as f64;
                Section::low_pass(fc_hz, 1.0 / (2.0 * libm::sin(theta)))
            })
            .collect();
        Cascade { sections }
    }

    /// The digital filter at step `dt_s`.
    pub fn discretise(&self, dt_s: f64) -> Digital {
        Digital {
            biquads: self
                .sections
                .iter()
                .map(|s| Biquad::bilinear(s, dt_s))
                .collect(),
        }
    }
}

/// A digital biquad `y = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²) u`, transposed
/// direct form II.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    state: [f64; 2],
}

impl Biquad {
    /// Bilinear transform `s = K (1 − z⁻¹)/(1 + z⁻¹)` with `K = ω_p / tan(ω_p T/2)`, so the
    /// digital gain equals the analog one exactly at the pre-warp frequency.
    pub fn bilinear(s: &Section, dt_s: f64) -> Biquad {
        let wp = s.prewarp_rad_per_s;
        let k = wp / libm::tan(0.5 * wp * dt_s);
        let map = |c: &[f64; 3]| {
            [
                c[0] + c[1] * k + c[2] * k * k,
                2.0 * c[0] - 2.0 * c[2] * k * k,
                c[0] - c[1] * k + c[2] * k * k,
            ]
        };
        let (n, d) = (map(&s.num), map(&s.den));
        Biquad {
            b: [n[0] / d[0], n[1] / d[0], n[2] / d[0]],
            a: [d[1] / d[0], d[2] / d[0]],
            state: [0.0; 2],
        }
    }

    pub fn step(&mut self, u: f64) -> f64 {
        let y = self.b[0] * u + self.state[0];
        self.state[0] = self.b[1] * u - self.a[0] * y + self.state[1];
        self.state[1] = self.b[2] * u - self.a[1] * y;
        y
    }
}

/// A cascade of digital biquads, starting at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct Digital {
    biquads: Vec<Biquad>,
}

impl Digital {
    pub fn step(&mut self, u: f64) -> f64 {
        self.biquads.iter_mut().fold(u, |x, b| b.step(x))
    }

    /// Filters a whole signal from rest.
    pub fn run(&mut self, u: &[f64]) -> Vec<f64> {
        u.iter().map(|&x| self.step(x)).collect()
    }
}
