//! Steady-state evaluator (SPEC §4): the response to each road harmonic is exact, so the RMS
//! values are exact. Maxima come from the signal synthesised over the measuring window.
//!
//! Wheels couple only through the three body DOF, so each harmonic needs one 3×3 complex
//! solve (the Schur complement of the wheel block) instead of a (3+n)² one.
//!
//! The harmonics sit at `ω_0 + k Δω`, so any response is `Im(e^{iω_0 t} S(t))` with `S`
//! periodic in the road period P. One FFT per signal gives `S` over a period; the window then
//! costs a complex multiply per sample.

use super::{Conditions, Excursions, Summary, Window};
use crate::error::InputError;
use crate::fft::Synthesis;
use crate::road::Road;
use crate::vehicle::{Allocation, Vehicle};
use num_complex::Complex64;
use std::f64::consts::PI;

/// Samples per shortest road wavelength on the maxima grid. With the parabolic refinement of
/// the peak, four keep the maxima within 0.1 % of a 1 ms time-domain run (see the tests).
pub const SAMPLES_PER_WAVELENGTH: usize = 4;

/// Everything about a road and speed that does not depend on the allocation.
#[derive(Debug, Clone)]
pub struct SteadyPlan {
    pub window: Window,
    /// Angular frequency of each harmonic (rad/s).
    omega: Vec<f64>,
    /// Complex road amplitude of each harmonic at each wheel, `[wheel * N + k]` (m).
    q: Vec<Complex64>,
    wheels: usize,
    samples: usize,
    first: usize,
    carrier: Vec<Complex64>,
    fft: Synthesis,
    /// Road frequency spacing Δf (Hz), for spectral densities.
    df_hz: f64,
}

/// Complex amplitudes of the outputs at one harmonic.
#[derive(Debug, Clone, Copy)]
struct Harmonic {
    acc1: Complex64,
    relvel1: Complex64,
    pitch_acc: Complex64,
    fd1: Complex64,
    cg_acc: Complex64,
}

impl SteadyPlan {
    pub fn new(conditions: &Conditions, vehicle: &Vehicle) -> Result<SteadyPlan, InputError> {
        vehicle.validate()?;
        conditions.validate(vehicle)?;
        let road = Road::new(&conditions.road, vehicle.rut_distance_m, conditions.seed);
        Ok(Self::from_road(&road, conditions, vehicle))
    }

    pub fn from_road(road: &Road, conditions: &Conditions, vehicle: &Vehicle) -> SteadyPlan {
        let window = Window::new(conditions, vehicle);
        let v = window.speed_m_per_s;
        let n = road.len();
        let omega: Vec<f64> = road
            .n_cycles_per_m
            .iter()
            .map(|nk| 2.0 * PI * v * nk)
            .collect();
        let delays = vehicle.delay_distances_m();
        let mut q = Vec::with_capacity(n * vehicle.wheel_count());
        for (i, w) in vehicle.wheels.iter().enumerate() {
            let left = w.ly_m > 0.0;
            q.extend((0..n).map(|k| road.wheel_amplitude(left, delays[i], k)));
        }
        let wavelengths =
            (conditions.road.n_hi_cycles_per_m / road.dn_cycles_per_m).ceil() as usize;
        let samples = (SAMPLES_PER_WAVELENGTH * wavelengths)
            .max(n + 1)
            .next_power_of_two();
        let first = window.first_sample(samples);
        let ratio = road.n_cycles_per_m[0] / road.dn_cycles_per_m;
        let carrier = (0..window.periods * samples)
            .map(|j| {
                let phase = 2.0 * PI * ratio * ((first + j) as f64 / samples as f64);
                Complex64::new(libm::cos(phase), libm::sin(phase))
            })
            .collect();
        SteadyPlan {
            window,
            omega,
            q,
            wheels: vehicle.wheel_count(),
            samples,
            first,
            carrier,
            fft: Synthesis::new(samples),
            df_hz: v * road.dn_cycles_per_m,
        }
    }

    pub fn harmonics(&self) -> usize {
        self.omega.len()
    }

    /// Frequency of each harmonic (Hz).
    pub fn freq_hz(&self) -> Vec<f64> {
        self.omega.iter().map(|w| w / (2.0 * PI)).collect()
    }

    /// Solves every harmonic, handing the wheel displacements `xt_i − z_i` to `disp` and
    /// returning the other outputs.
    fn solve(
        &self,
        vehicle: &Vehicle,
        alloc: &Allocation,
        mut disp: impl FnMut(usize, usize, Complex64),
    ) -> Vec<Harmonic> {
        let nw = self.wheels;
        let nh = self.harmonics();
        let mut out = Vec::with_capacity(nh);
        let mut s = vec![Complex64::default(); nw];
        let mut dd = vec![Complex64::default(); nw];
        let mut g = vec![Complex64::default(); nw];
        for k in 0..nh {
            let w = self.omega[k];
            let w2 = w * w;
            let u = body_response(
                vehicle,
                alloc,
                w,
                |i| self.q[i * nh + k],
                &mut s,
                &mut dd,
                &mut g,
            );
            let mut xt1 = Complex64::default();
            let mut rel1 = Complex64::default();
            let mut z1 = Complex64::default();
            for i in 0..nw {
                let wh = &vehicle.wheels[i];
                let zi = u[0] + u[1] * wh.lz_m + u[2] * wh.ly_m;
                let xti = (g[i] + s[i] * zi) / dd[i];
                disp(i, k, xti - zi);
                if i == 0 {
                    xt1 = xti;
                    rel1 = xti - zi;
                    z1 = zi;
                }
            }
            let w0 = &vehicle.wheels[0];
            let t1 = Complex64::new(w0.tyre_stiffness_n_per_m, w * w0.tyre_damping_ns_per_m);
            out.push(Harmonic {
                acc1: z1 * -w2,
                relvel1: rel1 * Complex64::new(0.0, w),
                pitch_acc: u[1] * -w2,
                fd1: t1 * (xt1 - self.q[k]),
                cg_acc: u[0] * -w2,
            });
        }
        out
    }

    /// The evaluator the optimiser calls. `vehicle` and `alloc` must be validated.
    pub fn evaluate(
        &self,
        vehicle: &Vehicle,
        alloc: &Allocation,
        travel_limit_m: Option<f64>,
    ) -> Summary {
        let m = self.samples;
        let mut spectra = vec![Complex64::default(); self.wheels * m];
        let harmonics = self.solve(vehicle, alloc, |i, k, d| spectra[i * m + k] = d);
        let rms = |f: fn(&Harmonic) -> Complex64| {
            libm::sqrt(harmonics.iter().map(|h| f(h).norm_sqr()).sum::<f64>() / 2.0)
        };
        let mut disp_max_m = Vec::with_capacity(self.wheels);
        let mut limit_hits = Vec::with_capacity(self.wheels);
        for i in 0..self.wheels {
            let s = &mut spectra[i * m..(i + 1) * m];
            self.fft.run(s);
            let (max, hits) = self.window_max(s, travel_limit_m);
            disp_max_m.push(max);
            limit_hits.push(hits);
        }
        Summary {
            acc1_rms_m_per_s2: rms(|h| h.acc1),
            disp_max_m,
            relvel1_rms_m_per_s: rms(|h| h.relvel1),
            pitch_acc_rms_rad_per_s2: rms(|h| h.pitch_acc),
            fd1_rms_n: rms(|h| h.fd1),
            cg_acc_rms_m_per_s2: rms(|h| h.cg_acc),
            limit_hits,
        }
    }

    fn sample(&self, periodic: &[Complex64], j: usize) -> f64 {
        let c = self.carrier[j];
        let s = periodic[(self.first + j) % self.samples];
        c.re * s.im + c.im * s.re
    }

    /// Maximum |y| over the window, refined by a parabola through the peak sample and its
    /// neighbours, and the count of excursions beyond the travel limit.
    fn window_max(&self, periodic: &[Complex64], limit: Option<f64>) -> (f64, usize) {
        let len = self.carrier.len();
        let mut best = 0.0f64;
        let mut at = 0;
        for j in 0..len {
            let y = self.sample(periodic, j).abs();
            if y > best {
                best = y;
                at = j;
            }
        }
        if at > 0 && at + 1 < len {
            let y0 = self.sample(periodic, at);
            let sign = if y0 < 0.0 { -1.0 } else { 1.0 };
            let (a, b, c) = (
                sign * self.sample(periodic, at - 1),
                sign * y0,
                sign * self.sample(periodic, at + 1),
            );
            let curvature = 2.0 * b - a - c;
            if curvature > 0.0 {
                best = b + (c - a) * (c - a) / (8.0 * curvature);
            }
        }
        let mut hits = Excursions::new(limit);
        if limit.is_some() {
            (0..len).for_each(|j| hits.push(self.sample(periodic, j)));
        }
        (best, hits.hits)
    }

    /// One-sided power spectral density of z̈_1 at each harmonic ((m/s²)²/Hz), and the
    /// frequencies (Hz). Exact: each harmonic's power spread over its bin Δf.
    pub fn acc1_psd(&self, vehicle: &Vehicle, alloc: &Allocation) -> (Vec<f64>, Vec<f64>) {
        let h = self.solve(vehicle, alloc, |_, _, _| {});
        let psd = h
            .iter()
            .map(|h| h.acc1.norm_sqr() / 2.0 / self.df_hz)
            .collect();
        (self.freq_hz(), psd)
    }
}

/// Body response `[x, θ, φ]` to wheel inputs `q(i)` at ω, by the Schur complement of the wheel
/// block. Leaves the per-wheel suspension `s_i`, diagonal `d_i` and tyre forcing `g_i` in the
/// scratch slices, so the wheel response is `xt_i = (g_i + s_i z_i) / d_i`.
fn body_response(
    vehicle: &Vehicle,
    alloc: &Allocation,
    w: f64,
    q: impl Fn(usize) -> Complex64,
    s: &mut [Complex64],
    dd: &mut [Complex64],
    g: &mut [Complex64],
) -> [Complex64; 3] {
    let w2 = w * w;
    let body = [
        vehicle.body_mass_kg,
        vehicle.pitch_inertia_kg_m2,
        vehicle.roll_inertia_kg_m2,
    ];
    let mut a = [[Complex64::default(); 3]; 3];
    let mut rhs = [Complex64::default(); 3];
    for r in 0..3 {
        a[r][r] = Complex64::new(-w2 * body[r], 0.0);
    }
    for (i, wh) in vehicle.wheels.iter().enumerate() {
        let si = Complex64::new(alloc.ks_n_per_m[i], w * alloc.cs_ns_per_m[i]);
        let ti = Complex64::new(wh.tyre_stiffness_n_per_m, w * wh.tyre_damping_ns_per_m);
        let di = si + ti - w2 * wh.mass_kg;
        let gi = ti * q(i);
        let coupling = si * (di - si) / di;
        let force = si * gi / di;
        let b = [1.0, wh.lz_m, wh.ly_m];
        for r in 0..3 {
            for c in 0..3 {
                a[r][c] += coupling * (b[r] * b[c]);
            }
            rhs[r] += force * b[r];
        }
        s[i] = si;
        dd[i] = di;
        g[i] = gi;
    }
    solve3(a, rhs)
}

/// Complex response to one harmonic with complex wheel inputs `q` (m) at `omega_rad_per_s`:
/// the body `[x, θ, φ]` and every wheel's `xt_i`. The same kernel as the evaluator, exposed
/// so tests can check it against a full solve and against the quarter-car formula.
pub fn response_at(
    vehicle: &Vehicle,
    alloc: &Allocation,
    omega_rad_per_s: f64,
    q: &[Complex64],
) -> ([Complex64; 3], Vec<Complex64>) {
    let n = vehicle.wheel_count();
    let (mut s, mut dd, mut g) = (
        vec![Complex64::default(); n],
        vec![Complex64::default(); n],
        vec![Complex64::default(); n],
    );
    let u = body_response(
        vehicle,
        alloc,
        omega_rad_per_s,
        |i| q[i],
        &mut s,
        &mut dd,
        &mut g,
    );
    let xt = (0..n)
        .map(|i| {
            let wh = &vehicle.wheels[i];
            let zi = u[0] + u[1] * wh.lz_m + u[2] * wh.ly_m;
            (g[i] + s[i] * zi) / dd[i]
        })
        .collect();
    (u, xt)
}

/// Gaussian elimination with partial pivoting on a 3×3 complex system. A singular matrix (an
/// undamped resonance exactly on a harmonic) yields zeros rather than a panic or NaN.
fn solve3(mut a: [[Complex64; 3]; 3], mut b: [Complex64; 3]) -> [Complex64; 3] {
    for col in 0..3 {
        let mut piv = col;
        for r in col + 1..3 {
            if a[r][col].norm_sqr() > a[piv][col].norm_sqr() {
                piv = r;
            }
        }
        if a[piv][col].norm_sqr() == 0.0 {
            return [Complex64::default(); 3];
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..3 {
            let f = a[r][col] / a[col][col];
            for c in col..3 {
                let v = a[col][c];
                a[r][c] -= f * v;
            }
            let v = b[col];
            b[r] -= f * v;
        }
    }
    let mut x = [Complex64::default(); 3];
    for r in (0..3).rev() {
        let mut acc = b[r];
        for c in r + 1..3 {
            acc -= a[r][c] * x[c];
        }
        x[r] = acc / a[r][r];
    }
    x
}
