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
use crate::fft::{Synthesis, LANES};
use crate::lanes::{Lanes, Mask};
use crate::road::{Road, RoadSetup};
use crate::vehicle::{Allocation, Side, Vehicle};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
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

/// Most harmonic terms the exact refinement of one signal's maxima may sum (about 10 ms):
/// bounds the work of a signal whose peaks all tie. At least [`SETTLE_MIN`] peaks are
/// settled whatever the harmonics.
pub const SETTLE_WORK: usize = 1 << 21;
/// Fewest peaks [`SETTLE_WORK`] leaves to settle.
pub const SETTLE_MIN: usize = 256;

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
    /// What each harmonic's solve needs that the allocation does not change.
    fixed: FixedTerms,
    /// Side of each wheel (0 left, 1 right) and the front wheel of each side, for the
    /// objective-only evaluation.
    side: Vec<usize>,
    front: [usize; 2],
    /// Lane slot of each wheel in the full evaluation (its own index) and in the
    /// objective-only one (wheel 1 and the front wheels first, so their group is settled
    /// before any other is looked at), and the wheel in each objective slot.
    full_slot: Vec<usize>,
    objective_slot: Vec<usize>,
    objective_wheel: Vec<usize>,
}

/// The allocation-independent part of every harmonic's solve, worked out once per plan.
#[derive(Debug, Clone)]
struct FixedTerms {
    /// Body mass, pitch and roll inertia (kg, kg m², kg m²).
    body: [f64; 3],
    /// Per wheel: `[1, lz, ly, lz², lz ly, ly²]`, the lever products of the body block.
    lever: Vec<[f64; 6]>,
    /// Per harmonic and wheel `[k * n + i]`: the tyre element `t = kt + iω ct` (N/m).
    tyre: Vec<Complex64>,
    /// `t − ω² m_wheel` (N/m): the wheel's diagonal without its suspension.
    rest: Vec<Complex64>,
    /// Tyre forcing `t q` (N).
    forcing: Vec<Complex64>,
    /// Per wheel: the first wheel whose `rest` is the same at every harmonic, bit for bit
    /// (the same tyre and wheel mass), so that with the same suspension the two share every
    /// term of the solve but the forcing's.
    like: Vec<usize>,
    /// `rest` and `forcing` again for the solve across harmonics: per block of [`LANES`]
    /// harmonics and per wheel, `[rest re; LANES] [rest im] [forcing re] [forcing im]`.
    /// Harmonics past the last pad their block and are never read back.
    blocks: Vec<[f64; 4 * LANES]>,
    /// Angular frequency per block lane (rad/s).
    omega_blocks: Vec<[f64; LANES]>,
    /// Per harmonic: `|Wk(f_k)|²`, the ISO 2631-1 weighting of the driver acceleration's
    /// power, so a_w costs one multiply-add per harmonic.
    aw_weight: Vec<f64>,
    /// Per harmonic: `|H(f_k)|² (ft/m)²`, the Pradko–Lee absorbed-power weighting (W per
    /// (m/s²)² of amplitude, before the ½ of the mean square).
    power_weight: Vec<f64>,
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
        let nw = vehicle.wheel_count();
        let mut fixed = FixedTerms {
            body: [
                vehicle.body_mass_kg,
                vehicle.pitch_inertia_kg_m2,
                vehicle.roll_inertia_kg_m2,
            ],
            lever: vehicle
                .wheels
                .iter()
                .map(|w| {
                    let (z, y) = (w.lz_m, w.ly_m);
                    [1.0, z, y, z * z, z * y, y * y]
                })
                .collect(),
            tyre: Vec::with_capacity(n * nw),
            rest: Vec::with_capacity(n * nw),
            forcing: Vec::with_capacity(n * nw),
            like: Vec::new(),
            blocks: Vec::new(),
            omega_blocks: Vec::new(),
            aw_weight: Vec::with_capacity(n),
            power_weight: Vec::with_capacity(n),
        };
        let wk = crate::ride::iso2631::wk();
        let ft2 = crate::ride::absorbed_power::FT_PER_M * crate::ride::absorbed_power::FT_PER_M;
        for &w in &omega {
            fixed.aw_weight.push(wk.response(w).norm_sqr());
            fixed.power_weight.push(
                crate::ride::absorbed_power::transfer()
                    .response(w)
                    .norm_sqr()
                    * ft2,
            );
        }
        for (k, &w) in omega.iter().enumerate() {
            for (i, wh) in vehicle.wheels.iter().enumerate() {
                let t = Complex64::new(wh.tyre_stiffness_n_per_m, w * wh.tyre_damping_ns_per_m);
                fixed.tyre.push(t);
                fixed.rest.push(t - w * w * wh.mass_kg);
                fixed.forcing.push(t * q[i * n + k]);
            }
        }
        let rest = &fixed.rest;
        let same_rest = |i: usize, j: usize| {
            (0..n).all(|k| {
                let (a, b) = (rest[k * nw + i], rest[k * nw + j]);
                (a.re.to_bits(), a.im.to_bits()) == (b.re.to_bits(), b.im.to_bits())
            })
        };
        let like = (0..nw)
            .map(|i| (0..i).find(|&j| same_rest(i, j)).unwrap_or(i))
            .collect();
        fixed.like = like;
        for kb in 0..n.div_ceil(LANES) {
            let lanes = |l: usize| (kb * LANES + l).min(n - 1);
            fixed
                .omega_blocks
                .push(std::array::from_fn(|l| omega[lanes(l)]));
            for i in 0..nw {
                let mut b = [0.0; 4 * LANES];
                for l in 0..LANES {
                    let at = lanes(l) * nw + i;
                    b[l] = fixed.rest[at].re;
                    b[LANES + l] = fixed.rest[at].im;
                    b[2 * LANES + l] = fixed.forcing[at].re;
                    b[3 * LANES + l] = fixed.forcing[at].im;
                }
                fixed.blocks.push(b);
            }
        }
        let front = [Side::Left, Side::Right].map(|s| vehicle.front_wheel(s));
        // Wheel 1 and the front wheels, then the others from the front backwards: the wheels
        // nearest the front come closest to its travel, so they share the first group.
        let mut objective_wheel: Vec<usize> = vec![0];
        for f in front {
            if !objective_wheel.contains(&f) {
                objective_wheel.push(f);
            }
        }
        let mut rest: Vec<usize> = (0..nw).filter(|i| !objective_wheel.contains(i)).collect();
        rest.sort_by(|&a, &b| vehicle.wheels[b].lz_m.total_cmp(&vehicle.wheels[a].lz_m));
        objective_wheel.extend(rest);
        let mut objective_slot = vec![0; nw];
        for (slot, &i) in objective_wheel.iter().enumerate() {
            objective_slot[i] = slot;
        }
        SteadyPlan {
            fixed,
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
            side: vehicle
                .wheels
                .iter()
                .map(|w| usize::from(w.side() == Side::Right))
                .collect(),
            front,
            full_slot: (0..nw).collect(),
            objective_slot,
            objective_wheel,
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

    /// The reference evaluator: the straightforward per-harmonic sum (the full per-wheel
    /// solve of every harmonic in complex arithmetic, one FFT per wheel, the window scanned
    /// sample by sample). [`SteadyPlan::evaluate`] must agree with it (RMS to 1e-12, maxima
    /// to 1e-9 relative); tests and `trackride bench` compare the two. `vehicle` and `alloc`
    /// must be validated.
    pub fn evaluate_reference(
        &self,
        vehicle: &Vehicle,
        alloc: &Allocation,
        travel_limit_m: Option<f64>,
    ) -> Summary {
        let m = self.samples;
        let mut spectra = vec![Complex64::default(); self.wheels * m];
        let harmonics = self.solve(vehicle, alloc, |i, k, d| spectra[i * m + k] = d);
        let rms = |f: fn(&Harmonic) -> Complex64| {
            f64::sqrt(harmonics.iter().map(|h| f(h).norm_sqr()).sum::<f64>() / 2.0)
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
        let weighted = |weight: &[f64]| -> f64 {
            harmonics
                .iter()
                .zip(weight)
                .map(|(h, w)| w * h.acc1.norm_sqr())
                .sum::<f64>()
                / 2.0
        };
        Summary {
            acc1_rms_m_per_s2: rms(|h| h.acc1),
            aw1_m_per_s2: f64::sqrt(weighted(&self.fixed.aw_weight)),
            absorbed_power1_w: weighted(&self.fixed.power_weight),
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
        let best = grid_max.max(edges[0].abs()).max(edges[1].abs());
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
        let max_abs2 = periodic.iter().fold(0.0f64, |m, z| m.max(z.norm_sqr()));
        let (best, _) = self.settle(&mut peaks, coef, best, self.ceiling(max_abs2));
        let mut hits = Excursions::new(limit);
        if limit.is_some() {
            y.iter().for_each(|&v| hits.push(v));
        }
        (best, hits.hits)
    }

    /// A proven bound on `|y|` over the window from the largest `|S|²` on the periodic grid.
    ///
    /// `|y(t)| = |Im(e^{iω_0 t} S(t))| ≤ |S(t)|`, and `S` turned to its centre frequency has
    /// a half-bandwidth `σ = (N − 1) Δω / 2`. At the maximum `M` of `|S|`, Bernstein's
    /// inequality (`|g''| ≤ σ² M` for the real part `g` of `S` turned to face it) keeps `|S|`
    /// above `M (1 − σ² h²/8)` at the nearest grid sample, at most `h/2` away. So
    /// `M ≤ max_j |S_j| / (1 − σ² h²/8)`; a pure tone (`σ = 0`) gives its amplitude exactly.
    fn ceiling(&self, max_abs2: f64) -> f64 {
        let sigma_h = PI * (self.harmonics() as f64 - 1.0) / self.samples as f64;
        f64::sqrt(max_abs2) / (1.0 - sigma_h * sigma_h / 8.0)
    }

    /// Settles candidate peaks `(estimate, grid index, [a, b, c])` on the exact signal, best
    /// estimate first, starting from the largest value `best` already known. Returns the
    /// maximum and the count of exact refinements; `peaks` is left filtered and sorted.
    ///
    /// The estimates can be a few per cent out where harmonics far apart in frequency meet,
    /// so every peak whose estimate comes within 4 % of the best is settled: at the
    /// estimate's place, plus the quadratic step to the stationary point (the estimate is
    /// close, so that correction is small and accurate). The work is bounded whatever the
    /// input: refinement stops once the maximum reaches `ceiling` (a proven bound on |y|,
    /// less 1e-12 relative), which ends at once the case where every peak ties (a signal
    /// close to one tone over thousands of periods), and at most [`SETTLE_WORK`] harmonic
    /// terms are summed per signal.
    fn settle(
        &self,
        peaks: &mut Vec<(f64, usize, [f64; 3])>,
        coef: &[Complex64],
        mut best: f64,
        ceiling: f64,
    ) -> (f64, usize) {
        let h = self.window.period_s / self.samples as f64;
        let (t_start, t_end) = (
            self.window.t0_s,
            self.window.t0_s + self.window.duration_s(),
        );
        let budget = (SETTLE_WORK / coef.len().max(1)).max(SETTLE_MIN);
        let done = ceiling * (1.0 - 1e-12);
        // `best` only grows, so a peak whose estimate is below 4 % under it now is never
        // settled: drop those before sorting (the order of the rest, and so every bit of the
        // result, is what sorting them all gives).
        peaks.retain(|p| p.0 >= 0.96 * best || p.0.is_nan());
        peaks.sort_by(|p, q| q.0.total_cmp(&p.0));
        let mut count = 0;
        for &(estimate, j, abc) in peaks.iter() {
            if estimate < 0.96 * best || best >= done || count == budget {
                break;
            }
            count += 1;
            let t = (((self.first + j) as f64 + sine_fit_offset(abc)) * h).clamp(t_start, t_end);
            let [v, d1, d2] = self.exact(coef, t);
            best = best.max(v.abs());
            let step = -d1 / d2;
            if v * d2 < 0.0 && step.abs() <= h && (t_start..=t_end).contains(&(t + step)) {
                // The quadratic's peak, held to the proven ceiling: an extrapolation over up
                // to a grid step could otherwise overshoot the true maximum, and then no
                // bound (see `objective_bound`) would hold the result.
                best = best.max((v + 0.5 * d1 * step).abs().min(ceiling));
            }
        }
        (best, count)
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

impl SteadyPlan {
    /// Static tyre load of every wheel (N, + pressing down) under gravity, as
    /// [`crate::model::Model::static_loads_n`] gives them (to rounding), by the same Schur
    /// complement as a harmonic at ω = 0: a 3×3 solve instead of a 15×15 factorisation.
    pub fn static_loads_n(&self, vehicle: &Vehicle, alloc: &Allocation) -> Vec<f64> {
        use crate::model::G_M_PER_S2 as G;
        let f = &self.fixed;
        let mut a = [[Complex64::default(); 3]; 3];
        let mut rhs = [
            Complex64::new(-f.body[0] * G, 0.0),
            Complex64::default(),
            Complex64::default(),
        ];
        let n = vehicle.wheel_count();
        for i in 0..n {
            let (s, t) = (
                alloc.ks_n_per_m[i],
                vehicle.wheels[i].tyre_stiffness_n_per_m,
            );
            let d = s + t;
            let coupling = s * t / d;
            let force = s * (-vehicle.wheels[i].mass_kg * G) / d;
            let b = &f.lever[i];
            let full = [[b[0], b[1], b[2]], [b[1], b[3], b[4]], [b[2], b[4], b[5]]];
            for r in 0..3 {
                for c in 0..3 {
                    a[r][c] += coupling * full[r][c];
                }
                rhs[r] += force * b[r];
            }
        }
        let u = solve3(a, rhs);
        (0..n)
            .map(|i| {
                let (s, t) = (
                    alloc.ks_n_per_m[i],
                    vehicle.wheels[i].tyre_stiffness_n_per_m,
                );
                let b = &f.lever[i];
                let z = u[0].re + u[1].re * b[1] + u[2].re * b[2];
                let x = (-vehicle.wheels[i].mass_kg * G + s * z) / (s + t);
                -t * x
            })
            .collect()
    }
}

/// Forty allocations spread over the design box of `setup`, corners included: a generation.
pub fn bench_generation(setup: &crate::setup::Setup) -> Vec<Allocation> {
    let b = setup.design.bounds(&setup.vehicle);
    (0..40)
        .map(|p| {
            let x: Vec<f64> = (0..b.lo.len())
                .map(|d| {
                    // A fixed low-discrepancy spread; particle 0 and 1 are two corners.
                    let u = match p {
                        0 => 0.0,
                        1 => 1.0,
                        _ => (0.5 + (p * (d + 1)) as f64 * 0.618_033_988_749_895).fract(),
                    };
                    b.lo[d] + u * (b.hi[d] - b.lo[d])
                })
                .collect();
            setup.design.allocation(&setup.vehicle, &x)
        })
        .collect()
}

/// Scratch space of the fast evaluator, kept across the evaluations of a batch.
#[derive(Debug, Default)]
pub struct Workspace {
    /// Per lane group, `harmonics` rows of `[re; LANES] [im; LANES]`: each wheel's `Y_k`.
    coef: Vec<f64>,
    /// One group's periodic signal, `samples` rows of the same layout.
    periodic: Vec<f64>,
    /// Per wheel: `conj(d)/|d|²`, the wheel diagonal's inverse, for the block of harmonics
    /// in hand, `[re, im]`.
    inv: Vec<[Lanes; 2]>,
    /// Per wheel, for the same block: `p = s/d` (its suspension's share of the wheel
    /// diagonal), `[re, im]`, and the body block's coupling term `c = p (t − ω² m)`.
    share: Vec<[Lanes; 4]>,
    /// Per wheel: the first wheel with the same `rest` terms and the same suspension, bit
    /// for bit, whose `inv` and `share` it takes instead of working them out again (its
    /// own index if none before it).
    twin: Vec<usize>,
    /// One group's window scan.
    scan: WindowScratch,
    /// The objective-only evaluation's periodic signals of the groups after the first.
    rest: Vec<f64>,
}

impl Workspace {
    /// Sizes the lane groups' harmonic rows for `wheels` signals of `harmonics` rows. The
    /// solve writes every wheel's entries, so only the lanes past the last wheel are zeroed
    /// (their transforms are never read, but stay finite), not the whole buffer each call.
    fn prepare_coef(&mut self, groups: usize, wheels: usize, harmonics: usize) {
        self.coef.resize(groups * harmonics * ROW, 0.0);
        let used = wheels - (groups - 1) * LANES;
        if used < LANES {
            let last = &mut self.coef[(groups - 1) * harmonics * ROW..];
            for row in last.chunks_exact_mut(ROW) {
                row[used..LANES].fill(0.0);
                row[LANES + used..].fill(0.0);
            }
        }
    }
}

/// Rows of the window a block of [`WindowScratch::block_max`] covers.
const BLOCK_ROWS: usize = 16;

/// Scratch of one lane group's window scan.
#[derive(Debug, Default)]
struct WindowScratch {
    /// The window samples, rows of `[y; LANES]`.
    samples: Vec<f64>,
    /// Each lane's largest |y| over each block of [`BLOCK_ROWS`] rows: a block where no lane
    /// reaches its floor holds no candidate, so the search for candidates skips it unread.
    block_max: Vec<[f64; LANES]>,
    /// Window rows where some lane has a candidate peak, and the bits of those lanes.
    tall: Vec<(u32, u32)>,
    /// Each lane's candidate peaks `(estimate, grid index, [a, b, c])`, kept here so that a
    /// scan reuses their room: allocating them per scan and lane was about 1.5 % of the wasm
    /// evaluator's time (dlmalloc, V8 profile).
    peaks: [Vec<(f64, usize, [f64; 3])>; LANES],
    /// The lane being settled: its `Y_k`, one complex number per harmonic.
    exact: Vec<Complex64>,
}

/// Runs `f` in this thread's workspace, so repeated calls neither allocate nor zero their
/// buffers (a fresh one if a call is already using it).
fn with_scratch<T>(f: impl FnOnce(&mut Workspace) -> T) -> T {
    thread_local! {
        static SCRATCH: std::cell::RefCell<Workspace> = std::cell::RefCell::default();
    }
    SCRATCH.with(|ws| match ws.try_borrow_mut() {
        Ok(mut ws) => f(&mut ws),
        Err(_) => f(&mut Workspace::default()),
    })
}

/// RMS sums and wheel-1 outputs of the solve.
#[derive(Default)]
struct Sums {
    acc1: f64,
    /// `Σ |Wk|² |A_k|²` and `Σ |H|² (ft/m)² |A_k|²` of the driver acceleration.
    aw1: f64,
    power1: f64,
    relvel1: f64,
    pitch_acc: f64,
    fd1: f64,
    cg_acc: f64,
}

impl Sums {
    /// The summary from the harmonic sums (each RMS is √(Σ/2) of one-sided amplitudes) and
    /// the wheel maxima: the one place the full and the objective-only paths build it.
    fn summary(self, disp_max_m: Vec<f64>, limit_hits: Vec<usize>) -> Summary {
        let rms = |x: f64| f64::sqrt(x / 2.0);
        Summary {
            acc1_rms_m_per_s2: rms(self.acc1),
            aw1_m_per_s2: rms(self.aw1),
            absorbed_power1_w: self.power1 / 2.0,
            disp_max_m,
            relvel1_rms_m_per_s: rms(self.relvel1),
            pitch_acc_rms_rad_per_s2: rms(self.pitch_acc),
            fd1_rms_n: rms(self.fd1),
            cg_acc_rms_m_per_s2: rms(self.cg_acc),
            limit_hits,
        }
    }
}

const ROW: usize = 2 * LANES;

impl SteadyPlan {
    /// The evaluator the optimiser calls: the same numbers as
    /// [`SteadyPlan::evaluate_reference`] (RMS to 1e-12, maxima to 1e-9 relative), several
    /// times faster. `alloc` must be validated for the plan's vehicle.
    ///
    /// Where the time goes, and what changed: the allocation-independent terms of each
    /// harmonic are precomputed; each wheel's diagonal is inverted once (one real division)
    /// instead of dividing three times; the wheel signals are synthesised [`LANES`] at a time
    /// by [`Synthesis::run_lanes`] (which skips the butterflies of the zero inputs and runs
    /// two radix-2 stages per pass over the buffer); the window is scanned for every lane of
    /// a group at once, and the search for candidate peaks reads only the blocks of the
    /// window where some lane reaches its floor.
    pub fn evaluate(&self, alloc: &Allocation, travel_limit_m: Option<f64>) -> Summary {
        with_scratch(|ws| self.evaluate_in(ws, alloc, travel_limit_m).0)
    }

    /// [`SteadyPlan::evaluate_objective_in`] in this thread's scratch space.
    pub fn evaluate_objective(
        &self,
        alloc: &Allocation,
        front_wheel_rule: bool,
        travel_limit_m: Option<f64>,
    ) -> Summary {
        with_scratch(|ws| self.evaluate_objective_in(ws, alloc, front_wheel_rule, travel_limit_m))
    }

    /// [`SteadyPlan::evaluate`] in a workspace kept by the caller (a batch reuses it), also
    /// returning how many exact refinements each wheel's maximum took.
    pub fn evaluate_in(
        &self,
        ws: &mut Workspace,
        alloc: &Allocation,
        travel_limit_m: Option<f64>,
    ) -> (Summary, Vec<usize>) {
        let nw = self.wheels;
        let nh = self.harmonics();
        let groups = nw.div_ceil(LANES);
        ws.prepare_coef(groups, nw, nh);
        let sums = self.solve_fast(alloc, &self.full_slot, ws);
        let mut disp_max_m = Vec::with_capacity(nw);
        let mut limit_hits = Vec::with_capacity(nw);
        let mut work = Vec::with_capacity(nw);
        ws.periodic.resize(self.samples * ROW, 0.0);
        for g in 0..groups {
            let coef = &ws.coef[g * nh * ROW..(g + 1) * nh * ROW];
            self.fft.run_lanes(coef, nh, &mut ws.periodic);
            let lanes = LANES.min(nw - g * LANES);
            let scan = self.scan_group(&ws.periodic, &mut ws.scan, travel_limit_m);
            for (l, sc) in scan.into_iter().take(lanes).enumerate() {
                let hits = sc.hits;
                let (max, count) = self.settle_lane(coef, l, sc, &mut ws.scan);
                disp_max_m.push(max);
                limit_hits.push(hits);
                work.push(count);
            }
        }
        (sums.summary(disp_max_m, limit_hits), work)
    }

    /// Lane `l`'s maximum from its window scan (`sc`, and its candidate peaks in `scratch`):
    /// the exact end values join the grid's best, then [`SteadyPlan::settle`]. `coef` is the
    /// lane group's harmonic rows. Returns the maximum and the count of exact refinements.
    fn settle_lane(
        &self,
        coef: &[f64],
        l: usize,
        sc: Scan,
        scratch: &mut WindowScratch,
    ) -> (f64, usize) {
        let WindowScratch { peaks, exact, .. } = scratch;
        exact.clear();
        exact.extend(
            (0..self.harmonics())
                .map(|k| Complex64::new(coef[k * ROW + l], coef[k * ROW + LANES + l])),
        );
        let best = sc
            .grid_max
            .max(self.edge_value(0, exact).abs())
            .max(self.edge_value(1, exact).abs());
        self.settle(&mut peaks[sc.lane], exact, best, self.ceiling(sc.max_abs2))
    }

    /// An upper bound on the maximum [`SteadyPlan::evaluate_in`] computes for a signal whose
    /// largest `|S|²` on the periodic grid is `max_abs2`. [`SteadyPlan::ceiling`] bounds the
    /// true `|y|`; the computed maximum is a grid sample, an end value, an exact sum or a
    /// quadratic peak held to the ceiling, each within rounding of a true value or of the
    /// ceiling. That rounding is at most about `N^{3/2} ε` of the signal's amplitude for `N`
    /// harmonics (`Σ|Y_k| ≤ √N max|S|`, and each of an exact sum's `N` terms, phasor
    /// recurrence included, is off by at most `N ε` of itself): under 6e-11 for the 4 096
    /// harmonics validation allows, which 1e-9 covers.
    fn objective_bound(&self, max_abs2: f64) -> f64 {
        self.ceiling(max_abs2) * (1.0 + 1e-9)
    }

    /// What a search calls: the RMS values and wheel 1's maximum of
    /// [`SteadyPlan::evaluate_in`], bit for bit, and the same violation of the front-wheel rule
    /// (when `front_wheel_rule`) and of the travel limit. Only wheel 1's maximum is an index;
    /// the others only count through `max(0, d_i − d_front)` and `max(0, d_i − limit)`. So a
    /// wheel whose proven bound ([`SteadyPlan::objective_bound`], from its periodic signal
    /// alone) is at most its side's front wheel's exact maximum, and at most the limit, adds
    /// exactly 0 there whatever its maximum: its window is never scanned, and `disp_max_m`
    /// holds that bound instead of the maximum (its `limit_hits` is 0, as the bound proves).
    /// Reports and anything that shows per-wheel maxima use [`SteadyPlan::evaluate_in`].
    ///
    /// Wheel 1 and the front wheels share the first lane group and are settled first; the
    /// other groups are synthesised, bounded, and only the wheels that need it are packed
    /// into groups for the window scan (a lane's scan does not depend on its neighbours).
    pub fn evaluate_objective_in(
        &self,
        ws: &mut Workspace,
        alloc: &Allocation,
        front_wheel_rule: bool,
        travel_limit_m: Option<f64>,
    ) -> Summary {
        let nw = self.wheels;
        let nh = self.harmonics();
        let m = self.samples;
        let groups = nw.div_ceil(LANES);
        let group_len = nh * ROW;
        ws.prepare_coef(groups, nw, nh);
        let sums = self.solve_fast(alloc, &self.objective_slot, ws);
        let mut disp_max_m = vec![0.0; nw];
        let mut limit_hits = vec![0; nw];
        let must = |i: usize| i == 0 || (front_wheel_rule && self.front[self.side[i]] == i);
        // Whether wheel `i`, bounded by `bound`, adds 0 to the violation: its front wheel is
        // settled by then (the front wheels are in the first group, settled before the rest).
        let settled = |i: usize, bound: f64, disp: &[f64]| {
            (!front_wheel_rule || bound <= disp[self.front[self.side[i]]])
                && travel_limit_m.is_none_or(|t| bound <= t)
        };
        ws.periodic.resize(m * ROW, 0.0);
        self.fft
            .run_lanes(&ws.coef[..group_len], nh, &mut ws.periodic);
        let scan = self.scan_group(&ws.periodic, &mut ws.scan, travel_limit_m);
        let mut first: [Option<Scan>; LANES] = scan.map(Some);
        for musts in [true, false] {
            for (l, sc) in first.iter_mut().enumerate().take(LANES.min(nw)) {
                let i = self.objective_wheel[l];
                if must(i) != musts {
                    continue;
                }
                let Some(sc) = sc.take() else { continue };
                if !musts {
                    let bound = self.objective_bound(sc.max_abs2);
                    if settled(i, bound, &disp_max_m) {
                        disp_max_m[i] = bound;
                        continue;
                    }
                }
                limit_hits[i] = sc.hits;
                disp_max_m[i] = self
                    .settle_lane(&ws.coef[..group_len], l, sc, &mut ws.scan)
                    .0;
            }
        }
        // The other groups: synthesise, bound, and keep the lanes the bound does not settle.
        ws.rest.resize(groups.saturating_sub(1) * m * ROW, 0.0);
        let mut open: Vec<usize> = Vec::new();
        for g in 1..groups {
            let periodic = &mut ws.rest[(g - 1) * m * ROW..g * m * ROW];
            self.fft
                .run_lanes(&ws.coef[g * group_len..(g + 1) * group_len], nh, periodic);
            let max_abs2 = periodic_max_abs2(periodic);
            for (l, &a2) in max_abs2.iter().enumerate() {
                let slot = g * LANES + l;
                if slot >= nw {
                    break;
                }
                let i = self.objective_wheel[slot];
                let bound = self.objective_bound(a2);
                if settled(i, bound, &disp_max_m) {
                    disp_max_m[i] = bound;
                } else {
                    open.push(slot);
                }
            }
        }
        for pack in open.chunks(LANES) {
            for (row, out) in ws.periodic.chunks_exact_mut(ROW).enumerate() {
                out.fill(0.0);
                for (p, &slot) in pack.iter().enumerate() {
                    let (g, l) = (slot / LANES, slot % LANES);
                    let at = (g - 1) * m * ROW + row * ROW;
                    out[p] = ws.rest[at + l];
                    out[LANES + p] = ws.rest[at + LANES + l];
                }
            }
            let scan = self.scan_group(&ws.periodic, &mut ws.scan, travel_limit_m);
            for (&slot, sc) in pack.iter().zip(scan) {
                let (g, l) = (slot / LANES, slot % LANES);
                let i = self.objective_wheel[slot];
                limit_hits[i] = sc.hits;
                disp_max_m[i] = self
                    .settle_lane(
                        &ws.coef[g * group_len..(g + 1) * group_len],
                        l,
                        sc,
                        &mut ws.scan,
                    )
                    .0;
            }
        }
        sums.summary(disp_max_m, limit_hits)
    }

    /// The exact signal at the window's start (`end` 0) or end (`end` 1).
    fn edge_value(&self, end: usize, coef: &[Complex64]) -> f64 {
        // The imaginary parts alone, added as `Σ p y` adds them (from zero, in harmonic
        // order, each `Im(p y) = p.re y.im + p.im y.re`): the real parts never reach it.
        self.edge_phasors[end]
            .iter()
            .zip(coef)
            .fold(0.0, |sum, (p, y)| sum + (p.re * y.im + p.im * y.re))
    }

    /// Every harmonic's solve by the Schur complement, [`LANES`] harmonics at a time (one
    /// per lane, every lane through the same operations), writing the wheel displacements
    /// into the workspace's lane groups and returning the RMS sums, added in harmonic order.
    fn solve_fast(&self, alloc: &Allocation, slot: &[usize], ws: &mut Workspace) -> Sums {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.solve_fast_avx2(alloc, slot, ws) };
            }
        }
        self.solve_fast_body(alloc, slot, ws)
    }

    /// [`SteadyPlan::solve_fast`] compiled for AVX2: one register holds the four lanes, and
    /// each lane sees the same operations in the same order (no fused multiply-add), so the
    /// bits do not change.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn solve_fast_avx2(&self, alloc: &Allocation, slot: &[usize], ws: &mut Workspace) -> Sums {
        self.solve_fast_body(alloc, slot, ws)
    }

    #[inline(always)]
    fn solve_fast_body(&self, alloc: &Allocation, slot: &[usize], ws: &mut Workspace) -> Sums {
        let mut sums = Sums::default();
        ws.inv.resize(self.wheels, [Lanes::splat(0.0); 2]);
        ws.share.resize(self.wheels, [Lanes::splat(0.0); 4]);
        // Left and right of an axle share their suspension in symmetric mode (and every
        // wheel in uniform mode): equal inputs give equal bits, so the division and the
        // terms before the forcing are done once for them.
        let (ks, cs) = (&alloc.ks_n_per_m, &alloc.cs_ns_per_m);
        let like = &self.fixed.like;
        ws.twin.clear();
        ws.twin.extend((0..self.wheels).map(|i| {
            (0..i)
                .find(|&j| {
                    like[j] == like[i]
                        && ks[j].to_bits() == ks[i].to_bits()
                        && cs[j].to_bits() == cs[i].to_bits()
                })
                .unwrap_or(i)
        }));
        for kb in 0..self.fixed.omega_blocks.len() {
            self.solve_block(kb, alloc, slot, ws, &mut sums);
        }
        sums
    }

    /// The harmonics of block `kb`, one per lane of a [`Lanes`]: the solve, the wheel
    /// displacements into the workspace's lane groups and the sums, added in harmonic order.
    #[inline(always)]
    fn solve_block(
        &self,
        kb: usize,
        alloc: &Allocation,
        slot: &[usize],
        ws: &mut Workspace,
        sums: &mut Sums,
    ) {
        const L: usize = LANES;
        let nw = self.wheels;
        let nh = self.harmonics();
        let f = &self.fixed;
        let w = Lanes::load(&f.omega_blocks[kb]);
        let w2 = w * w;
        // The body block's six distinct entries (it is symmetric) and the forcing, as
        // re, im pairs.
        let zero = Lanes::splat(0.0);
        let mut a = [zero; 12];
        for (e, r) in [(0, 0), (3, 1), (5, 2)] {
            a[2 * e] = -w2 * Lanes::splat(f.body[r]);
        }
        let mut rhs = [zero; 6];
        for i in 0..nw {
            let fx = &f.blocks[kb * nw + i];
            // Row `row` of the block: rest re, rest im, forcing re, forcing im.
            let x = |row: usize| Lanes::load(&fx[row * L..]);
            let b = f.lever[i].map(Lanes::splat);
            let twin = ws.twin[i];
            let [pr, pi, cr, ci] = if twin == i {
                let (ks, cs) = (Lanes::splat(alloc.ks_n_per_m[i]), alloc.cs_ns_per_m[i]);
                let si = w * Lanes::splat(cs);
                let dr = ks + x(0);
                let di = si + x(1);
                let scale = Lanes::splat(1.0) / (dr * dr + di * di);
                let vr = dr * scale;
                let vi = -di * scale;
                let pr = ks * vr - si * vi;
                let pi = ks * vi + si * vr;
                let cr = pr * x(0) - pi * x(1);
                let ci = pr * x(1) + pi * x(0);
                ws.inv[i] = [vr, vi];
                ws.share[i] = [pr, pi, cr, ci];
                [pr, pi, cr, ci]
            } else {
                ws.inv[i] = ws.inv[twin];
                ws.share[twin]
            };
            let fr = pr * x(2) - pi * x(3);
            let fi = pr * x(3) + pi * x(2);
            for e in 0..6 {
                a[2 * e] += cr * b[e];
                a[2 * e + 1] += ci * b[e];
            }
            for r in 0..3 {
                rhs[2 * r] += fr * b[r];
                rhs[2 * r + 1] += fi * b[r];
            }
        }
        let count = L.min(nh - kb * L);
        let (ur, ui) = solve3_lanes(&a, &rhs);
        let (mut z1, mut disp1) = ([[0.0; L]; 2], [[0.0; L]; 2]);
        for i in 0..nw {
            let fx = &f.blocks[kb * nw + i];
            let x = |row: usize| Lanes::load(&fx[row * L..]);
            let b = f.lever[i].map(Lanes::splat);
            let [vr, vi] = ws.inv[i];
            // z = u0 + u1 lz + u2 ly, then xt − z = (g + s z)/d − z = (g − (t − ω² m) z)/d,
            // each lane through the complex operations of `num_complex` in its order.
            let zr = ur[0] + ur[1] * b[1] + ur[2] * b[2];
            let zi = ui[0] + ui[1] * b[1] + ui[2] * b[2];
            let hr = x(2) - (x(0) * zr - x(1) * zi);
            let hi = x(3) - (x(0) * zi + x(1) * zr);
            let dr = (hr * vr - hi * vi).to_array();
            let di = (hr * vi + hi * vr).to_array();
            let at = ((slot[i] / L) * nh + kb * L) * ROW + slot[i] % L;
            if count == L {
                // A whole block: one bounds test for its four rows, not one per entry.
                let rows: &mut [f64; 3 * ROW + L + 1] = (&mut ws.coef[at..at + 3 * ROW + L + 1])
                    .try_into()
                    .expect("four rows");
                for l in 0..L {
                    rows[l * ROW] = dr[l];
                    rows[l * ROW + L] = di[l];
                }
            } else {
                for l in 0..count {
                    ws.coef[at + l * ROW] = dr[l];
                    ws.coef[at + l * ROW + L] = di[l];
                }
            }
            if i == 0 {
                (z1, disp1) = ([zr.to_array(), zi.to_array()], [dr, di]);
            }
        }
        // The sums in harmonic order, as the reference adds them.
        let [[z1r, z1i], [d1r, d1i]] = [z1, disp1];
        let (w, w2) = (w.to_array(), w2.to_array());
        let (ur, ui) = (ur.map(Lanes::to_array), ui.map(Lanes::to_array));
        for l in 0..count {
            let k = kb * L + l;
            let z = Complex64::new(z1r[l], z1i[l]);
            let disp = Complex64::new(d1r[l], d1i[l]);
            let xt1 = disp + z;
            let fd1 = f.tyre[k * nw] * (xt1 - self.q[k]);
            let a2 = (z * -w2[l]).norm_sqr();
            sums.acc1 += a2;
            sums.aw1 += f.aw_weight[k] * a2;
            sums.power1 += f.power_weight[k] * a2;
            sums.relvel1 += (disp * Complex64::new(0.0, w[l])).norm_sqr();
            sums.fd1 += fd1.norm_sqr();
            let u = |j: usize| Complex64::new(ur[j][l], ui[j][l]);
            sums.pitch_acc += (u(1) * -w2[l]).norm_sqr();
            sums.cg_acc += (u(0) * -w2[l]).norm_sqr();
        }
    }

    /// Scans the window for one lane group's periodic signals: per lane, the candidate peaks
    /// above the floor (into `scratch.peaks`, until the next scan), the largest |y| on the
    /// grid, the largest |S|² over a period and the travel-limit excursions. `scratch` holds
    /// the group's window samples and their block maxima.
    fn scan_group(
        &self,
        periodic: &[f64],
        scratch: &mut WindowScratch,
        limit: Option<f64>,
    ) -> [Scan; LANES] {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.scan_group_avx2(periodic, scratch, limit) };
            }
        }
        self.scan_group_body(periodic, scratch, limit)
    }

    /// [`SteadyPlan::scan_group`] compiled for AVX2: the same operations per lane.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn scan_group_avx2(
        &self,
        periodic: &[f64],
        scratch: &mut WindowScratch,
        limit: Option<f64>,
    ) -> [Scan; LANES] {
        self.scan_group_body(periodic, scratch, limit)
    }

    #[inline(always)]
    fn scan_group_body(
        &self,
        periodic: &[f64],
        scratch: &mut WindowScratch,
        limit: Option<f64>,
    ) -> [Scan; LANES] {
        let m = self.samples;
        let len = self.carrier.len();
        let max_abs2 = periodic_max_abs2_body(periodic);
        // Every entry is written below; only growth zero-fills.
        scratch.samples.resize(len * LANES, 0.0);
        scratch
            .block_max
            .resize(len.div_ceil(BLOCK_ROWS), [0.0; LANES]);
        let max = window_pass(
            periodic,
            &self.carrier,
            self.first % m,
            m,
            &mut scratch.samples[..len * LANES],
            &mut scratch.block_max,
        );
        let window = &scratch.samples[..len * LANES];
        let [before, after] = self.outside.map(|(c, i)| -> [f64; LANES] {
            let r = &periodic[i * ROW..(i + 1) * ROW];
            std::array::from_fn(|l| c.re * r[LANES + l] + c.im * r[l])
        });
        // The edges' exact values join later; the floor here comes from the grid alone, so a
        // candidate list can only be longer than the reference's, never shorter.
        let floor: [f64; LANES] = std::array::from_fn(|l| 0.66 * max[l]);
        let floor_lanes = Lanes::load(&floor);
        let peaks = &mut scratch.peaks;
        for p in peaks.iter_mut() {
            p.clear();
        }
        let mut out: [Scan; LANES] = std::array::from_fn(|l| Scan {
            lane: l,
            grid_max: max[l],
            max_abs2: max_abs2[l],
            hits: 0,
        });
        let at = |j: usize| -> &[f64] { &window[j * LANES..(j + 1) * LANES] };
        // The rows where any lane has a candidate peak (above its floor and at least its
        // neighbours), found for all lanes at once and gathered without a branch (which
        // would be taken at random), in the blocks that stand above a floor; then each
        // flagged lane of those rows, in row order. `>=` is the comparison the reference
        // makes, so the candidates are the same, ties included.
        let tall = &mut scratch.tall;
        tall.resize(len, (0, 0));
        let mut count = 0;
        // Row `i − 1`'s magnitudes, row −1 being `before` (`after` joins at the window's end).
        let mag =
            |i: usize| -> Lanes { Lanes::load(if i == 0 { &before } else { at(i - 1) }).abs() };
        for (b, bm) in scratch.block_max.iter().enumerate() {
            if (0..LANES).all(|l| bm[l] <= floor[l]) {
                continue;
            }
            let rows = b * BLOCK_ROWS..((b + 1) * BLOCK_ROWS).min(len);
            let (mut prev, mut cur) = (mag(rows.start), mag(rows.start + 1));
            // Each row's next row walked as a chunk (no bounds test per row); the window's
            // last row takes `after` on its own.
            let inner = rows.start..rows.end.min(len - 1);
            let nexts =
                window[(inner.start + 1) * LANES..(inner.end + 1) * LANES].chunks_exact(LANES);
            let mut flag = |j: usize, next: Lanes| {
                let flags = cur.peak_bits(floor_lanes, prev, next);
                tall[count] = (j as u32, flags);
                count += (flags != 0) as usize;
                (prev, cur) = (cur, next);
            };
            for (j, next) in inner.clone().zip(nexts) {
                flag(j, Lanes::load(next).abs());
            }
            if rows.end == len {
                flag(len - 1, Lanes::load(&after).abs());
            }
        }
        for &(j, flags) in &tall[..count] {
            let j = j as usize;
            let cur = at(j);
            let prev = if j == 0 { &before[..] } else { at(j - 1) };
            let next = if j + 1 == len { &after[..] } else { at(j + 1) };
            let mut rest = flags;
            while rest != 0 {
                let l = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                let b = cur[l].abs();
                let sign = if cur[l] < 0.0 { -1.0 } else { 1.0 };
                let abc = [sign * prev[l], b, sign * next[l]];
                peaks[l].push((sine_fit(abc), j, abc));
            }
        }
        if limit.is_some() {
            let mut hits = [Excursions::new(limit); LANES];
            for y in window.chunks_exact(LANES) {
                for l in 0..LANES {
                    hits[l].push(y[l]);
                }
            }
            for l in 0..LANES {
                out[l].hits = hits[l].hits;
            }
        }
        out
    }
}

/// Each lane's largest `|S|²` over a lane group's periodic rows.
fn periodic_max_abs2(periodic: &[f64]) -> [f64; LANES] {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { periodic_max_abs2_avx2(periodic) };
        }
    }
    periodic_max_abs2_body(periodic)
}

/// [`periodic_max_abs2`] compiled for AVX2: the same operations per lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn periodic_max_abs2_avx2(periodic: &[f64]) -> [f64; LANES] {
    periodic_max_abs2_body(periodic)
}

#[inline(always)]
fn periodic_max_abs2_body(periodic: &[f64]) -> [f64; LANES] {
    let mut max_abs2 = [0.0f64; LANES];
    for r in periodic.chunks_exact(ROW) {
        for l in 0..LANES {
            let a2 = r[l] * r[l] + r[LANES + l] * r[LANES + l];
            max_abs2[l] = if a2 > max_abs2[l] { a2 } else { max_abs2[l] };
        }
    }
    max_abs2
}

/// Forms a lane group's window samples `y = Im(carrier · S)` into `window` (rows of
/// `[y; LANES]`) and returns each lane's largest |y|. The window is whole periods from grid
/// index `start`: the periodic rows are walked in runs, without a wrap test per sample.
/// `block_max` receives each lane's largest |y| over each block of [`BLOCK_ROWS`] rows.
fn window_pass(
    periodic: &[f64],
    carrier: &[Complex64],
    start: usize,
    m: usize,
    window: &mut [f64],
    block_max: &mut [[f64; LANES]],
) -> [f64; LANES] {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { window_pass_avx2(periodic, carrier, start, m, window, block_max) };
        }
    }
    window_pass_body(periodic, carrier, start, m, window, block_max)
}

/// [`window_pass`] compiled for AVX2: the same operations per lane, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn window_pass_avx2(
    periodic: &[f64],
    carrier: &[Complex64],
    start: usize,
    m: usize,
    window: &mut [f64],
    block_max: &mut [[f64; LANES]],
) -> [f64; LANES] {
    window_pass_body(periodic, carrier, start, m, window, block_max)
}

#[inline(always)]
fn window_pass_body(
    periodic: &[f64],
    carrier: &[Complex64],
    start: usize,
    m: usize,
    window: &mut [f64],
    block_max: &mut [[f64; LANES]],
) -> [f64; LANES] {
    let len = carrier.len();
    let mut max = [0.0f64; LANES];
    let (mut j, mut from) = (0, start);
    // Runs end at a block's end or at the period's end, whichever comes first.
    while j < len {
        let b = j / BLOCK_ROWS;
        let run = ((b + 1) * BLOCK_ROWS).min(len).min(j + m - from) - j;
        let rows = periodic[from * ROW..(from + run) * ROW].chunks_exact(ROW);
        let out = window[j * LANES..(j + run) * LANES].chunks_exact_mut(LANES);
        let bm = &mut block_max[b];
        let mut top = if j % BLOCK_ROWS == 0 {
            Lanes::splat(0.0)
        } else {
            Lanes::load(bm)
        };
        for ((r, c), y) in rows.zip(&carrier[j..j + run]).zip(out) {
            let v =
                Lanes::splat(c.re) * Lanes::load(&r[LANES..]) + Lanes::splat(c.im) * Lanes::load(r);
            v.store(y);
            top = top.max_with(v.abs());
        }
        top.store(bm);
        j += run;
        from += run;
        if from == m {
            from = 0;
        }
    }
    for bm in block_max.iter() {
        for l in 0..LANES {
            max[l] = if bm[l] > max[l] { bm[l] } else { max[l] };
        }
    }
    max
}

/// What the window scan finds for one signal.
struct Scan {
    /// The signal's lane in the scan: its candidate peaks are `WindowScratch::peaks[lane]`.
    lane: usize,
    /// Largest |y| on the window grid.
    grid_max: f64,
    /// Largest |S|² on the periodic grid.
    max_abs2: f64,
    /// Travel-limit excursions.
    hits: usize,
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
    let a_sin_phi = -0.5 * (c - a) / f64::sqrt(sin2);
    f64::sqrt(b * b + a_sin_phi * a_sin_phi)
}

/// [`sine_fit`]'s peak place `−φ/(ωh)`, in grid steps from the middle sample, within ±1.
fn sine_fit_offset([a, b, c]: [f64; 3]) -> f64 {
    let cos_wh = ((a + c) / (2.0 * b)).clamp(-1.0, 1.0);
    let sin2 = 1.0 - cos_wh * cos_wh;
    if sin2 <= 0.0 {
        return 0.0;
    }
    let a_sin_phi = -0.5 * (c - a) / f64::sqrt(sin2);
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

/// [`solve3`] on [`Lanes::WIDTH`] systems at once, one per lane: `a` holds the six distinct
/// entries of each symmetric matrix and `b` the right-hand side, as `re, im` pairs. Each lane
/// picks its own pivots, its rows swap by selection, and it goes through the very operations
/// of [`solve3`] (the complex products and quotients of `num_complex`, in its order), so it
/// gives the same bits. Returns `x` as `(re, im)` per row.
#[inline(always)]
fn solve3_lanes(a: &[Lanes; 12], b: &[Lanes; 6]) -> ([Lanes; 3], [Lanes; 3]) {
    const ENTRY: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];
    let mut ar: [[Lanes; 3]; 3] =
        std::array::from_fn(|r| std::array::from_fn(|c| a[2 * ENTRY[r][c]]));
    let mut ai: [[Lanes; 3]; 3] =
        std::array::from_fn(|r| std::array::from_fn(|c| a[2 * ENTRY[r][c] + 1]));
    let mut br: [Lanes; 3] = std::array::from_fn(|r| b[2 * r]);
    let mut bi: [Lanes; 3] = std::array::from_fn(|r| b[2 * r + 1]);
    let mut singular = Mask::none();
    for col in 0..3 {
        // Each lane's pivot, the first row of largest |a[r][col]|² (a later row takes it
        // only when strictly larger), as `solve3` picks it; then that lane's rows swap.
        let norm = |ar: &[[Lanes; 3]; 3], ai: &[[Lanes; 3]; 3], r: usize| {
            ar[r][col] * ar[r][col] + ai[r][col] * ai[r][col]
        };
        let mut best = norm(&ar, &ai, col);
        let mut to = [Mask::none(); 3];
        for r in col + 1..3 {
            let n = norm(&ar, &ai, r);
            let taller = n.gt(best);
            best = taller.select(n, best);
            for t in col + 1..r {
                to[t] = to[t].and_not(taller);
            }
            to[r] = taller;
        }
        // A singular lane carries on (its numbers are dropped at the end), so the other
        // lanes need no branch.
        singular = singular.or(best.eq(Lanes::splat(0.0)));
        for r in col + 1..3 {
            let m = to[r];
            // Most blocks keep every lane's diagonal pivot: their rows are left as they are.
            if !m.any() {
                continue;
            }
            // Columns before `col` are never read again, so they are left unswapped.
            for c in col..3 {
                let (x, y) = (ar[col][c], ar[r][c]);
                (ar[col][c], ar[r][c]) = (m.select(y, x), m.select(x, y));
                let (x, y) = (ai[col][c], ai[r][c]);
                (ai[col][c], ai[r][c]) = (m.select(y, x), m.select(x, y));
            }
            let (x, y) = (br[col], br[r]);
            (br[col], br[r]) = (m.select(y, x), m.select(x, y));
            let (x, y) = (bi[col], bi[r]);
            (bi[col], bi[r]) = (m.select(y, x), m.select(x, y));
        }
        let (dr, di) = (ar[col][col], ai[col][col]);
        let ns = dr * dr + di * di;
        for r in col + 1..3 {
            // f = a[r][col] / a[col][col], as `num_complex` divides.
            let (nr, ni) = (ar[r][col], ai[r][col]);
            let fr = (nr * dr + ni * di) / ns;
            let fi = (ni * dr - nr * di) / ns;
            for c in col..3 {
                let (vr, vi) = (ar[col][c], ai[col][c]);
                ar[r][c] -= fr * vr - fi * vi;
                ai[r][c] -= fr * vi + fi * vr;
            }
            let (vr, vi) = (br[col], bi[col]);
            br[r] -= fr * vr - fi * vi;
            bi[r] -= fr * vi + fi * vr;
        }
    }
    let zero = Lanes::splat(0.0);
    let (mut xr, mut xi) = ([zero; 3], [zero; 3]);
    for r in (0..3).rev() {
        let (mut accr, mut acci) = (br[r], bi[r]);
        for c in r + 1..3 {
            accr -= ar[r][c] * xr[c] - ai[r][c] * xi[c];
            acci -= ar[r][c] * xi[c] + ai[r][c] * xr[c];
        }
        let (dr, di) = (ar[r][r], ai[r][r]);
        let ns = dr * dr + di * di;
        xr[r] = (accr * dr + acci * di) / ns;
        xi[r] = (acci * dr - accr * di) / ns;
    }
    for r in 0..3 {
        xr[r] = singular.select(zero, xr[r]);
        xi[r] = singular.select(zero, xi[r]);
    }
    (xr, xi)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The lane elimination gives every lane the bits of the one-system elimination, whatever
    /// pivots each lane picks, and zeros on a singular lane without disturbing the others.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn the_lane_solve_gives_each_lane_the_bits_of_solve3() {
        let entry = |seed: usize, e: usize, im: bool| -> f64 {
            let x = ((seed * 31 + e * 7 + im as usize * 3) as f64 * 0.731).sin();
            // Scale entries so different lanes pivot on different rows.
            x * [1.0, 1e3, 1e-2, 5.0][(seed + e) % 4]
        };
        for trial in 0..50 {
            const W: usize = Lanes::WIDTH;
            let mut a = [[0.0f64; W]; 12];
            let mut b = [[0.0f64; W]; 6];
            for l in 0..W {
                let seed = trial * W + l;
                for e in 0..6 {
                    a[2 * e][l] = entry(seed, e, false);
                    a[2 * e + 1][l] = entry(seed, e, true);
                }
                for r in 0..3 {
                    b[2 * r][l] = entry(seed + 1000, r, false);
                    b[2 * r + 1][l] = entry(seed + 1000, r, true);
                }
            }
            if trial % 3 == 1 {
                // First columns in every order of size, so a lane's pivot moves to row 1 and
                // then on to row 2, or stays, or goes straight to row 2.
                const ORDERS: [[f64; 3]; 6] = [
                    [1.0, 10.0, 100.0],
                    [1.0, 100.0, 10.0],
                    [10.0, 1.0, 100.0],
                    [10.0, 100.0, 1.0],
                    [100.0, 1.0, 10.0],
                    [100.0, 10.0, 1.0],
                ];
                for l in 0..W {
                    let order = ORDERS[(trial / 3 + l) % 6];
                    for e in 0..3 {
                        let size = order[e] / a[2 * e][l].hypot(a[2 * e + 1][l]).max(1e-300);
                        a[2 * e][l] *= size;
                        a[2 * e + 1][l] *= size;
                    }
                }
            }
            if trial % 5 == 0 {
                // A singular lane: the first column is zero.
                let l = trial % W;
                for e in [0, 1, 2] {
                    a[2 * e][l] = 0.0;
                    a[2 * e + 1][l] = 0.0;
                }
            }
            let (xr, xi) = solve3_lanes(&a.map(|e| Lanes::load(&e)), &b.map(|e| Lanes::load(&e)));
            let (xr, xi) = (xr.map(Lanes::to_array), xi.map(Lanes::to_array));
            for l in 0..W {
                let c = |e: usize| Complex64::new(a[2 * e][l], a[2 * e + 1][l]);
                let full = [[c(0), c(1), c(2)], [c(1), c(3), c(4)], [c(2), c(4), c(5)]];
                let r = |e: usize| Complex64::new(b[2 * e][l], b[2 * e + 1][l]);
                let x = solve3(full, [r(0), r(1), r(2)]);
                for j in 0..3 {
                    assert_eq!(
                        (xr[j][l].to_bits(), xi[j][l].to_bits()),
                        (x[j].re.to_bits(), x[j].im.to_bits()),
                        "trial {trial}, lane {l}, row {j}"
                    );
                }
            }
        }
    }
}

/// Peaks within this share of their wheel's tallest are handed to the travel polish: nearly
/// equal peaks trade places under a small change of the allocation, so the polish must see
/// every one of them to know where the maximum goes.
pub const PEAK_SHARE: f64 = 0.97;

/// Most peaks [`SteadyPlan::travel_peaks`] returns per wheel, and twice this many are
/// settled on the exact signal: this bounds a call whatever the signal (a signal close to
/// one tone over many periods has thousands of equal peaks).
pub const PEAKS_PER_WHEEL: usize = 8;

/// A local maximum of one wheel's |travel| over the window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    pub wheel: usize,
    /// Where it is (s, in the window).
    pub t_s: f64,
    /// The dynamic travel there, with its sign (m).
    pub travel_m: f64,
}

impl SteadyPlan {
    /// The tallest local maxima of every wheel's |travel| over the window, each settled on
    /// the exact signal (Newton steps on `dy/dt`, held to the window): per wheel the peaks
    /// within [`PEAK_SHARE`] of its tallest, at most [`PEAKS_PER_WHEEL`], tallest first.
    /// A wheel's maximum travel is the largest of these, so its change under a small step of
    /// the allocation is the largest change among them, each of which is smooth: the travel
    /// at a peak moves, to first order, as the travel at its fixed time does (the signal's
    /// slope is zero there). `vehicle` and `alloc` must be validated.
    pub fn travel_peaks(&self, vehicle: &Vehicle, alloc: &Allocation) -> Vec<Peak> {
        let m = self.samples;
        let mut spectra = vec![Complex64::default(); self.wheels * m];
        self.solve(vehicle, alloc, |i, k, d| spectra[i * m + k] = d);
        let h = self.window.period_s / m as f64;
        let (t_start, t_end) = (
            self.window.t0_s,
            self.window.t0_s + self.window.duration_s(),
        );
        let mut out = Vec::new();
        for wheel in 0..self.wheels {
            let s = &mut spectra[wheel * m..(wheel + 1) * m];
            let coef = s[..self.harmonics()].to_vec();
            self.fft.run(s);
            let (y, grid_max) = self.window_samples(s);
            let len = y.len();
            // Grid samples that are local maxima of |y| and tall enough that the peak beside
            // them may be (a peak is at most about 31 % above its nearest sample: see
            // `window_max`), tallest first, ties to the earlier sample.
            let mut tall: Vec<(f64, usize)> = (0..len)
                .filter(|&j| {
                    let b = y[j].abs();
                    b >= 0.66 * PEAK_SHARE * grid_max
                        && (j == 0 || b >= y[j - 1].abs())
                        && (j + 1 == len || b >= y[j + 1].abs())
                })
                .map(|j| (y[j].abs(), j))
                .collect();
            tall.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            tall.truncate(2 * PEAKS_PER_WHEEL);
            let mut peaks: Vec<Peak> = tall
                .into_iter()
                .map(|(_, j)| {
                    let mut t = (self.first + j) as f64 * h;
                    for _ in 0..8 {
                        let [_, d1, d2] = self.exact(&coef, t);
                        if d2 == 0.0 || !d2.is_finite() {
                            break;
                        }
                        t = (t + (-d1 / d2).clamp(-h, h)).clamp(t_start, t_end);
                    }
                    Peak {
                        wheel,
                        t_s: t,
                        travel_m: self.exact(&coef, t)[0],
                    }
                })
                .collect();
            peaks.sort_by(|a, b| {
                b.travel_m
                    .abs()
                    .total_cmp(&a.travel_m.abs())
                    .then(a.t_s.total_cmp(&b.t_s))
            });
            let tallest = peaks.first().map_or(0.0, |p| p.travel_m.abs());
            peaks.retain(|p| p.travel_m.abs() >= PEAK_SHARE * tallest);
            peaks.truncate(PEAKS_PER_WHEEL);
            out.extend(peaks);
        }
        out
    }

    /// The dynamic travel (m, signed) of each peak's wheel at the peak's time under
    /// `alloc`: one solve of every harmonic and one exact sum per peak, no window scan.
    pub fn travel_at(&self, vehicle: &Vehicle, alloc: &Allocation, at: &[Peak]) -> Vec<f64> {
        let nh = self.harmonics();
        let mut spectra = vec![Complex64::default(); self.wheels * nh];
        self.solve(vehicle, alloc, |i, k, d| spectra[i * nh + k] = d);
        at.iter()
            .map(|p| self.exact(&spectra[p.wheel * nh..(p.wheel + 1) * nh], p.t_s)[0])
            .collect()
    }
}
