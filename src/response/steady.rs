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
use crate::road::{Road, RoadSetup};
use crate::vehicle::{Allocation, Vehicle};
use num_complex::Complex64;
use std::f64::consts::PI;

/// Samples per shortest road wavelength on the maxima grid (before rounding up to a power of
/// two). The grid only finds the peaks; `window_max` settles the ones that matter on the
/// exact signal, so four are enough even when the response crowds the band top
/// (tests/properties.rs checks the maxima against a time-domain run on random setups).
pub const SAMPLES_PER_WAVELENGTH: usize = 4;

/// Samples per road period on the maxima grid of a road setup (saturating: a band too narrow
/// for a `usize` gives `usize::MAX`, which validation then refuses).
pub fn samples_per_period(road: &RoadSetup) -> usize {
    grid_size(
        road.n_hi_cycles_per_m,
        road.dn_cycles_per_m(),
        road.harmonics,
    )
}

/// `SAMPLES_PER_WAVELENGTH` per shortest wavelength, at least one more than the harmonics,
/// rounded up to a power of two.
fn grid_size(n_hi_cycles_per_m: f64, dn_cycles_per_m: f64, harmonics: usize) -> usize {
    // A float-to-integer `as` saturates, so a huge ratio cannot wrap.
    let wavelengths = (n_hi_cycles_per_m / dn_cycles_per_m).ceil() as usize;
    wavelengths
        .checked_mul(SAMPLES_PER_WAVELENGTH)
        .and_then(|s| s.max(harmonics + 1).checked_next_power_of_two())
        .unwrap_or(usize::MAX)
}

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
    /// Carrier and periodic index of the grid samples just before and just after the window.
    outside: [(Complex64, usize); 2],
    /// `e^{iω_k t}` at the window's ends `t0` and `t0 + T`: the grid does not start on `t0`.
    edge_phasors: [Vec<Complex64>; 2],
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
        conditions.validate_steady(vehicle)?;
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
        let samples = grid_size(conditions.road.n_hi_cycles_per_m, road.dn_cycles_per_m, n);
        let first = window.first_sample(samples);
        let ratio = road.n_cycles_per_m[0] / road.dn_cycles_per_m;
        let carrier = (0..window.periods * samples)
            .map(|j| {
                let phase = 2.0 * PI * ratio * ((first + j) as f64 / samples as f64);
                Complex64::new(libm::cos(phase), libm::sin(phase))
            })
            .collect();
        let t_end = window.t0_s + window.duration_s();
        let edge_phasors = [window.t0_s, t_end].map(|t| {
            omega
                .iter()
                .map(|w| Complex64::new(libm::cos(w * t), libm::sin(w * t)))
                .collect()
        });
        let at = |n: isize| {
            let phase = 2.0 * PI * ratio * (n as f64 / samples as f64);
            let idx = n.rem_euclid(samples as isize) as usize;
            (Complex64::new(libm::cos(phase), libm::sin(phase)), idx)
        };
        let outside = [
            at(first as isize - 1),
            at((first + window.periods * samples) as isize),
        ];
        SteadyPlan {
            window,
            omega,
            q,
            wheels: vehicle.wheel_count(),
            samples,
            first,
            carrier,
            outside,
            edge_phasors,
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
            let coef = s[..self.harmonics()].to_vec();
            self.fft.run(s);
            let (max, hits) = self.window_max(s, &coef, travel_limit_m);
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

    /// The signal over the window, sample by sample (carrier times the periodic part), and
    /// the largest |y| among the samples.
    fn window_samples(&self, periodic: &[Complex64]) -> (Vec<f64>, f64) {
        let m = self.samples;
        let mut idx = self.first % m;
        let mut max = 0.0f64;
        let y = self
            .carrier
            .iter()
            .map(|c| {
                let s = periodic[idx];
                idx = if idx + 1 == m { 0 } else { idx + 1 };
                let v = c.re * s.im + c.im * s.re;
                // A plain comparison, not `f64::max`: rarely true, so it costs no chain of
                // dependent instructions.
                if v.abs() > max {
                    max = v.abs();
                }
                v
            })
            .collect();
        (y, max)
    }

    /// The exact signal `y(t) = Im Σ_k Y_k e^{iω_k t}` and its first two time derivatives.
    fn exact(&self, coef: &[Complex64], t: f64) -> [f64; 3] {
        // Four interleaved phasor recurrences, e^{iω_k t} = e^{iω_0 t} (e^{iΔω t})^k, so the
        // loop is not bound by the latency of one long chain of multiplies.
        const LANES: usize = 4;
        let dw = self.omega.get(1).map_or(0.0, |w1| w1 - self.omega[0]);
        let phasor = |w: f64| Complex64::new(libm::cos(w * t), libm::sin(w * t));
        let r = phasor(dw);
        let mut e = [Complex64::default(); LANES];
        e[0] = phasor(self.omega[0]);
        for l in 1..LANES {
            e[l] = e[l - 1] * r;
        }
        let r4 = phasor(LANES as f64 * dw);
        let mut acc = [[0.0; 3]; LANES];
        let (chunks, rest) = (coef.chunks_exact(LANES), coef.len() % LANES);
        let mut k = 0;
        for chunk in chunks {
            for l in 0..LANES {
                let (p, w) = (chunk[l] * e[l], self.omega[k + l]);
                acc[l][0] += p.im;
                acc[l][1] += p.re * w;
                acc[l][2] -= p.im * w * w;
                e[l] *= r4;
            }
            k += LANES;
        }
        for l in 0..rest {
            let (p, w) = (coef[k + l] * e[l], self.omega[k + l]);
            acc[l][0] += p.im;
            acc[l][1] += p.re * w;
            acc[l][2] -= p.im * w * w;
        }
        std::array::from_fn(|d| acc.iter().map(|a| a[d]).sum())
    }

    /// Maximum |y| over the window `[t0, t0 + T]` and the count of excursions beyond the
    /// travel limit. `coef` are the signal's harmonic amplitudes.
    ///
    /// The grid has only about four samples per shortest road wavelength, so a peak between
    /// samples can stand well above them (up to 30 % for a tone at the band top), and
    /// refining only the largest sample is not enough: the true maximum can sit beside a
    /// smaller one. So every local maximum of |y| that could matter gets an estimate from the
    /// sinusoid through it and its neighbours ([`sine_fit`]: exact for a tone, the parabola
    /// as the grid gets finer), and the exact signal then settles each peak whose estimate
    /// comes near the best. At the ends the grid samples just outside the window serve as
    /// neighbours, and the exact end values cover a maximum on the window's edge.
    fn window_max(
        &self,
        periodic: &[Complex64],
        coef: &[Complex64],
        limit: Option<f64>,
    ) -> (f64, usize) {
        let h = self.window.period_s / self.samples as f64;
        let (t_start, t_end) = (
            self.window.t0_s,
            self.window.t0_s + self.window.duration_s(),
        );
        let edges = self
            .edge_phasors
            .each_ref()
            .map(|e| e.iter().zip(coef).map(|(p, y)| p * y).sum::<Complex64>().im);
        let [before, after] = self.outside.map(|(c, idx)| {
            let s = periodic[idx];
            c.re * s.im + c.im * s.re
        });
        let (y, grid_max) = self.window_samples(periodic);
        let len = y.len();
        let mut best = grid_max.max(edges[0].abs()).max(edges[1].abs());
        // Half a step from a peak of height M, a signal whose highest frequency has at least
        // four samples per cycle is above M (1 − π²/32) ≈ 0.69 M: smaller local maxima cannot
        // hide the maximum.
        let floor = 0.66 * best;
        // Samples above the floor first, in a loop of its own: that test is predictable, and
        // the neighbour tests that follow are not.
        let tall: Vec<usize> = (0..len).filter(|&j| y[j].abs() > floor).collect();
        let mut peaks: Vec<(f64, usize, [f64; 3])> = Vec::new();
        for j in tall {
            let a = if j == 0 { before } else { y[j - 1] };
            let c = if j + 1 == len { after } else { y[j + 1] };
            let b = y[j].abs();
            if b >= a.abs() && b >= c.abs() {
                let sign = if y[j] < 0.0 { -1.0 } else { 1.0 };
                let abc = [sign * a, b, sign * c];
                peaks.push((sine_fit(abc), j, abc));
            }
        }
        // The estimates can be a few per cent out where harmonics far apart in frequency
        // meet, so the exact signal settles every peak whose estimate comes within 4 % of the
        // best: at the estimate's place, plus the quadratic step to the stationary point
        // (the estimate is close, so that correction is small and accurate).
        peaks.sort_by(|p, q| q.0.total_cmp(&p.0));
        for (estimate, j, abc) in peaks {
            if estimate < 0.96 * best {
                break;
            }
            let t = (((self.first + j) as f64 + sine_fit_offset(abc)) * h).clamp(t_start, t_end);
            let [v, d1, d2] = self.exact(coef, t);
            best = best.max(v.abs());
            let step = -d1 / d2;
            if v * d2 < 0.0 && step.abs() <= h && (t_start..=t_end).contains(&(t + step)) {
                best = best.max((v + 0.5 * d1 * step).abs());
            }
        }
        let mut hits = Excursions::new(limit);
        if limit.is_some() {
            y.iter().for_each(|&v| hits.push(v));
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

/// The sinusoid `A cos(ωτ + φ)` through three samples `[a, b, c]` at `τ = −h, 0, h`, with
/// `b > 0` the largest in magnitude: `a + c = 2b cos(ωh)` gives the frequency, then
/// `A² = b² + ((c − a)/(2 sin ωh))²`. Returns the peak `A` ([`sine_fit_offset`] gives its
/// place, which costs two inverse trigonometric functions). `A` is never below `b` and
/// never above `√2 b` for `a, c` in `[−b, b]`; for a tone it is exact, and it tends to the
/// parabola's peak as `ωh → 0`. For a mixture of harmonics it is an estimate.
fn sine_fit([a, b, c]: [f64; 3]) -> f64 {
    let cos_wh = ((a + c) / (2.0 * b)).clamp(-1.0, 1.0);
    let sin2 = 1.0 - cos_wh * cos_wh;
    if sin2 <= 0.0 {
        return b;
    }
    let a_sin_phi = -0.5 * (c - a) / libm::sqrt(sin2);
    libm::sqrt(b * b + a_sin_phi * a_sin_phi)
}

/// [`sine_fit`]'s peak place `−φ/(ωh)`, in grid steps from the middle sample, within ±1.
fn sine_fit_offset([a, b, c]: [f64; 3]) -> f64 {
    let cos_wh = ((a + c) / (2.0 * b)).clamp(-1.0, 1.0);
    let sin2 = 1.0 - cos_wh * cos_wh;
    if sin2 <= 0.0 {
        return 0.0;
    }
    let a_sin_phi = -0.5 * (c - a) / libm::sqrt(sin2);
    (-libm::atan2(a_sin_phi, b) / libm::acos(cos_wh)).clamp(-1.0, 1.0)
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
