//! Time-domain evaluator (SPEC §4): the reference, and the source of the response histories.
//!
//! The linear model is discretised exactly: the matrix exponential of Van Loan's augmented
//! matrix gives the transition and the first-order-hold input matrices in one go, so the only
//! approximation is the piecewise-linear road between samples. The step divides the road
//! period exactly, so the road itself is synthesised by one FFT per wheel.
//!
//! Tyre damping makes the wheel force depend on q̇. The state `ξ₂ = u̇ − M⁻¹ C_q q` removes
//! that derivative from the input, so the hold only ever interpolates q.

use super::{Conditions, Excursions, Summary, Window};
use crate::error::InputError;
use crate::fft::Synthesis;
use crate::linalg;
use crate::model::Model;
use crate::road::Road;
use crate::vehicle::{Allocation, Vehicle};
use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Output rows of the time-domain run, in this order, then one displacement per wheel.
const ACC1: usize = 0;
const RELVEL1: usize = 1;
const PITCH_ACC: usize = 2;
const FD1: usize = 3;
const CG_ACC: usize = 4;
const DISP0: usize = 5;

/// Histories over the window, decimated for plotting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Histories {
    /// Time from the start of the run (s).
    pub t_s: Vec<f64>,
    /// Road input under each wheel (m), `[wheel][sample]`.
    pub road_m: Vec<Vec<f64>>,
    /// Vertical acceleration of the body above wheel 1 (m/s²).
    pub acc1_m_per_s2: Vec<f64>,
    /// Dynamic displacement `xt_i − z_i` of every wheel (m), `[wheel][sample]`.
    pub disp_m: Vec<Vec<f64>>,
    /// Relative velocity at wheel 1 (m/s).
    pub relvel1_m_per_s: Vec<f64>,
    /// Pitch angular acceleration (rad/s²).
    pub pitch_acc_rad_per_s2: Vec<f64>,
    /// Dynamic tyre load of wheel 1 (N).
    pub fd1_n: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeResult {
    pub summary: Summary,
    pub histories: Histories,
    /// The step actually used (s): the largest that divides the road period and is ≤ the setting.
    pub time_step_s: f64,
    pub window_start_s: f64,
    pub window_s: f64,
}

/// Raised-cosine fade-in in distance: 0 before the start, 1 after `fade_m`.
fn fade(s_m: f64, fade_m: f64) -> (f64, f64) {
    if s_m <= 0.0 {
        (0.0, 0.0)
    } else if s_m >= fade_m {
        (1.0, 0.0)
    } else {
        let a = PI * s_m / fade_m;
        (0.5 * (1.0 - libm::cos(a)), 0.5 * PI / fade_m * libm::sin(a))
    }
}

/// Runs from rest to the end of the window. `keep_every` decimates the stored histories
/// (0 stores none); the summary always uses every sample.
pub fn simulate(
    vehicle: &Vehicle,
    alloc: &Allocation,
    conditions: &Conditions,
    travel_limit_m: Option<f64>,
    keep_every: usize,
) -> Result<TimeResult, InputError> {
    let model = Model::new(vehicle, alloc)?;
    conditions.validate(vehicle)?;
    let road = Road::new(&conditions.road, vehicle.rut_distance_m, conditions.seed);
    let window = Window::new(conditions, vehicle);
    Ok(run(
        &model,
        &road,
        conditions,
        &window,
        travel_limit_m,
        keep_every,
    ))
}

struct Discrete {
    ns: usize,
    /// `[Φ | G]`, column-major with `rows_x` rows (ns padded to a multiple of BLOCK): one sweep
    /// over the stacked vector `[ξ; q]` advances the state.
    step: Vec<f64>,
    rows_x: usize,
    /// `[Cy | Dy]`, column-major with `rows_y` rows (outputs padded to a multiple of BLOCK).
    out: Vec<f64>,
    rows_y: usize,
    /// The displacement rows of Γb, column-major with `rows_u` rows: `u = ξ_u + Γb_u q`.
    gb_u: Vec<f64>,
    rows_u: usize,
    levers: Vec<[f64; 3]>,
    /// Output FD1's direct dependence on q̇_1 (−ct_1).
    fd1_qdot: f64,
}

/// Stacks `[a | b]` column-major with `rows` rows, zero-padded below.
fn stack(a: &DMatrix<f64>, b: &DMatrix<f64>, rows: usize) -> Vec<f64> {
    let mut v = vec![0.0; rows * (a.ncols() + b.ncols())];
    for (j, col) in a.column_iter().chain(b.column_iter()).enumerate() {
        v[j * rows..j * rows + col.len()].copy_from_slice(col.as_slice());
    }
    v
}

fn discretise(model: &Model, dt: f64) -> Discrete {
    let v = &model.vehicle;
    let n = v.wheel_count();
    let d = model.dof();
    let ns = 2 * d;
    let minv: Vec<f64> = (0..d).map(|i| 1.0 / model.mass_matrix()[(i, i)]).collect();
    let a = model.state_matrix();
    let k = model.stiffness_matrix();
    let c = model.damping_matrix();
    let ct: Vec<f64> = v.wheels.iter().map(|w| w.tyre_damping_ns_per_m).collect();
    let kt: Vec<f64> = v.wheels.iter().map(|w| w.tyre_stiffness_n_per_m).collect();
    // B = [[M⁻¹C_q], [M⁻¹K_q − M⁻¹ C M⁻¹ C_q]]; C_q and K_q touch only the wheel rows.
    let mut b = DMatrix::zeros(ns, n);
    for i in 0..n {
        let r = 3 + i;
        let mcq = minv[r] * ct[i];
        b[(r, i)] = mcq;
        b[(d + r, i)] += minv[r] * kt[i];
        for row in 0..d {
            b[(d + row, i)] -= minv[row] * c[(row, r)] * mcq;
        }
    }
    let na = ns + 2 * n;
    let mut e = DMatrix::zeros(na, na);
    e.view_mut((0, 0), (ns, ns)).copy_from(&(&a * dt));
    e.view_mut((0, ns), (ns, n)).copy_from(&(&b * dt));
    for i in 0..n {
        e[(ns + i, ns + n + i)] = 1.0;
    }
    let ex = linalg::expm(&e);
    let phi = ex.view((0, 0), (ns, ns)).into_owned();
    let ga = ex.view((0, ns), (ns, n)).into_owned();
    let gb = ex.view((0, ns + n), (ns, n)).into_owned();
    let g = linalg::mul(&phi, &gb) + &ga - &gb;

    // Outputs y = Cy x + Dy q (+ fd1_qdot q̇_1), with u̇ = x₂ + M⁻¹C_q q.
    let no = DISP0 + n;
    let mut cy = DMatrix::zeros(no, ns);
    let mut dy = DMatrix::zeros(no, n);
    // Body accelerations: ü_b = −M_b⁻¹ (K_b u + C_b u̇).
    let mut acc = DMatrix::zeros(3, ns);
    let mut acc_q = DMatrix::zeros(3, n);
    for r in 0..3 {
        for j in 0..d {
            acc[(r, j)] = -minv[r] * k[(r, j)];
            acc[(r, d + j)] = -minv[r] * c[(r, j)];
        }
        for i in 0..n {
            acc_q[(r, i)] = -minv[r] * c[(r, 3 + i)] * minv[3 + i] * ct[i];
        }
    }
    let lever = model.lever(0);
    for j in 0..ns {
        cy[(ACC1, j)] = (0..3).map(|r| lever[r] * acc[(r, j)]).sum::<f64>();
        cy[(PITCH_ACC, j)] = acc[(1, j)];
        cy[(CG_ACC, j)] = acc[(0, j)];
    }
    for i in 0..n {
        dy[(ACC1, i)] = (0..3).map(|r| lever[r] * acc_q[(r, i)]).sum::<f64>();
        dy[(PITCH_ACC, i)] = acc_q[(1, i)];
        dy[(CG_ACC, i)] = acc_q[(0, i)];
    }
    // Relative velocity at wheel 1: u̇_t1 − B_1 · u̇_b.
    cy[(RELVEL1, d + 3)] = 1.0;
    for r in 0..3 {
        cy[(RELVEL1, d + r)] -= lever[r];
    }
    dy[(RELVEL1, 0)] = minv[3] * ct[0];
    // Dynamic tyre load of wheel 1: kt (xt − q) + ct (ẋt − q̇).
    cy[(FD1, 3)] = kt[0];
    cy[(FD1, d + 3)] = ct[0];
    dy[(FD1, 0)] = -kt[0] + ct[0] * minv[3] * ct[0];
    // With x = ξ + Γb q, outputs see ξ through Cy and q through Cy Γb + Dy. The wheel
    // displacements are cheaper from the displacements u = ξ_u + Γb_u q themselves.
    let dy = linalg::mul(&cy, &gb) + dy;
    let rows_x = ns.next_multiple_of(BLOCK);
    let rows_y = DISP0.next_multiple_of(BLOCK);
    let rows_u = d.next_multiple_of(BLOCK);
    Discrete {
        ns,
        step: stack(&phi, &g, rows_x),
        rows_x,
        out: stack(
            &cy.rows(0, DISP0).into_owned(),
            &dy.rows(0, DISP0).into_owned(),
            rows_y,
        ),
        rows_y,
        gb_u: stack(&gb.rows(0, d).into_owned(), &DMatrix::zeros(d, 0), rows_u),
        rows_u,
        levers: (0..n).map(|i| model.lever(i)).collect(),
        fd1_qdot: -ct[0],
    }
}

/// Rows per register block of the matrix-vector kernel; matrices are padded to a multiple.
const BLOCK: usize = 8;

/// `y += A x` for column-major A with `rows` a multiple of [`BLOCK`]. Each block of rows
/// accumulates in registers over all columns, so the kernel is not bound by store-to-load
/// latency; each element still sums its column terms in column order, which keeps the bits
/// the same on every platform.
#[inline(always)]
fn gemv_body(a: &[f64], rows: usize, x: &[f64], y: &mut [f64]) {
    for b in (0..rows).step_by(BLOCK) {
        let mut acc = [0.0f64; BLOCK];
        acc.copy_from_slice(&y[b..b + BLOCK]);
        for (c, &xc) in x.iter().enumerate() {
            let col = &a[c * rows + b..c * rows + b + BLOCK];
            for r in 0..BLOCK {
                acc[r] += col[r] * xc;
            }
        }
        y[b..b + BLOCK].copy_from_slice(&acc);
    }
}

/// The same loop compiled for AVX2: four lanes instead of two. Each element still sees the
/// same multiplies and adds in the same order (Rust never fuses them into FMAs), so the bits
/// match the portable path and the wasm build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gemv_avx2(a: &[f64], rows: usize, x: &[f64], y: &mut [f64]) {
    gemv_body(a, rows, x, y)
}

fn gemv_acc(a: &[f64], rows: usize, x: &[f64], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { gemv_avx2(a, rows, x, y) };
            return;
        }
    }
    gemv_body(a, rows, x, y)
}

/// Steps between exact recomputations of the road carrier.
const CARRIER_RESYNC: usize = 32;

/// Road samples of every wheel on the step grid, and q̇ of wheel 1 when tyre damping needs it.
struct RoadSamples {
    periodic: Vec<Vec<Complex64>>,
    periodic_rate1: Option<Vec<Complex64>>,
    delays_m: Vec<f64>,
    ratio: f64,
    samples: usize,
    carrier: Complex64,
    carrier_at: usize,
    /// The carrier's turn over one step.
    rotor: Complex64,
    speed: f64,
    dt: f64,
    fade_m: f64,
}

impl RoadSamples {
    fn new(road: &Road, vehicle: &Vehicle, w: &Window, fade_m: f64) -> RoadSamples {
        let m = w.time_samples_per_period;
        let fft = Synthesis::new(m);
        let delays_m = vehicle.delay_distances_m();
        let v = w.speed_m_per_s;
        let synth = |coef: &dyn Fn(usize) -> Complex64| {
            let mut s = vec![Complex64::default(); m];
            for (k, sk) in s.iter_mut().enumerate().take(road.len()) {
                *sk = coef(k);
            }
            fft.run(&mut s);
            s
        };
        let periodic = vehicle
            .wheels
            .iter()
            .enumerate()
            .map(|(i, wh)| synth(&|k| road.wheel_amplitude(wh.ly_m > 0.0, delays_m[i], k)))
            .collect();
        let periodic_rate1 = (vehicle.wheels[0].tyre_damping_ns_per_m != 0.0).then(|| {
            synth(&|k| {
                let omega = 2.0 * PI * v * road.n_cycles_per_m[k];
                road.wheel_amplitude(vehicle.wheels[0].ly_m > 0.0, 0.0, k)
                    * Complex64::new(0.0, omega)
            })
        });
        RoadSamples {
            periodic,
            periodic_rate1,
            delays_m,
            ratio: road.n_cycles_per_m[0] / road.dn_cycles_per_m,
            samples: m,
            carrier: Complex64::new(1.0, 0.0),
            carrier_at: usize::MAX,
            rotor: {
                let (s, c) = libm::sincos(
                    2.0 * PI * road.n_cycles_per_m[0] / road.dn_cycles_per_m / m as f64,
                );
                Complex64::new(c, s)
            },
            speed: v,
            dt: w.time_step_s(),
            fade_m,
        }
    }

    /// Fills `q` with every wheel's input at step j; returns q̇_1.
    /// The carrier `e^{iω_0 t_j}`: exact every [`CARRIER_RESYNC`] steps, rotated by one step
    /// in between (a complex multiply instead of a sine and a cosine; the drift between
    /// resyncs stays near 1e-15).
    fn carrier(&mut self, j: usize) -> Complex64 {
        if j % CARRIER_RESYNC == 0 || j != self.carrier_at + 1 {
            let phase = 2.0 * PI * self.ratio * (j as f64 / self.samples as f64);
            let (s, c) = libm::sincos(phase);
            self.carrier = Complex64::new(c, s);
        } else {
            self.carrier *= self.rotor;
        }
        self.carrier_at = j;
        self.carrier
    }

    fn at(&mut self, j: usize, q: &mut [f64]) -> f64 {
        let c = self.carrier(j);
        let idx = j % self.samples;
        let t = j as f64 * self.dt;
        for (i, qi) in q.iter_mut().enumerate() {
            let s = self.periodic[i][idx];
            let (w, _) = fade(self.speed * t - self.delays_m[i], self.fade_m);
            *qi = w * (c.re * s.im + c.im * s.re);
        }
        match &self.periodic_rate1 {
            None => 0.0,
            Some(rate) => {
                let s = self.periodic[0][idx];
                let r = rate[idx];
                let (w, dw) = fade(self.speed * t, self.fade_m);
                let height = c.re * s.im + c.im * s.re;
                let slope = c.re * r.im + c.im * r.re;
                w * slope + self.speed * dw * height
            }
        }
    }
}

fn run(
    model: &Model,
    road: &Road,
    conditions: &Conditions,
    w: &Window,
    travel_limit_m: Option<f64>,
    keep_every: usize,
) -> TimeResult {
    let n = model.vehicle.wheel_count();
    let dt = w.time_step_s();
    let sys = discretise(model, dt);
    let mut samples = RoadSamples::new(road, &model.vehicle, w, conditions.fade_m);
    let first = w.first_sample(w.time_samples_per_period);
    let total = w.time_steps();
    let ns = sys.ns;
    // z = [ξ; q]: the state, then this step's road input.
    let mut z = vec![0.0; ns + n];
    let mut next = vec![0.0; sys.rows_x];
    let mut y = vec![0.0; sys.rows_y.max(DISP0 + n)];
    let mut u = vec![0.0; sys.rows_u];
    let d = model.dof();
    let mut sumsq = [0.0f64; DISP0];
    let mut disp_max = vec![0.0f64; n];
    let mut hist = Histories {
        road_m: vec![Vec::new(); n],
        disp_m: vec![Vec::new(); n],
        ..Histories::default()
    };
    let mut hits = vec![Excursions::new(travel_limit_m); n];
    // The Wk and absorbed-power filters (bilinear, pre-warped) run on z̈_1 from the start, at
    // rest like the vehicle, so their own start-up has died out by the window.
    let mut wk_filter = crate::ride::iso2631::wk().discretise(dt);
    let mut power_filter = crate::ride::absorbed_power::transfer().discretise(dt);
    let (mut aw_sumsq, mut power_sumsq) = (0.0f64, 0.0f64);
    for j in 0..total {
        let qdot1 = samples.at(j, &mut z[ns..]);
        if j < first {
            let acc1: f64 = (0..z.len())
                .map(|c| sys.out[c * sys.rows_y + ACC1] * z[c])
                .sum();
            wk_filter.step(acc1);
            power_filter.step(acc1);
        } else {
            y.iter_mut().for_each(|v| *v = 0.0);
            gemv_acc(&sys.out, sys.rows_y, &z, &mut y);
            y[FD1] += sys.fd1_qdot * qdot1;
            u[..d].copy_from_slice(&z[..d]);
            gemv_acc(&sys.gb_u, sys.rows_u, &z[ns..], &mut u);
            for (i, l) in sys.levers.iter().enumerate() {
                y[DISP0 + i] = u[3 + i] - (u[0] + l[1] * u[1] + l[2] * u[2]);
            }
            for (s, v) in sumsq.iter_mut().zip(&y) {
                *s += v * v;
            }
            let aw = wk_filter.step(y[ACC1]);
            let p = power_filter.step(y[ACC1]) * crate::ride::absorbed_power::FT_PER_M;
            aw_sumsq += aw * aw;
            power_sumsq += p * p;
            for i in 0..n {
                disp_max[i] = disp_max[i].max(y[DISP0 + i].abs());
            }
            if travel_limit_m.is_some() {
                for (i, h) in hits.iter_mut().enumerate() {
                    h.push(y[DISP0 + i]);
                }
            }
            if keep_every > 0 && (j - first) % keep_every == 0 {
                hist.t_s.push(j as f64 * dt);
                for i in 0..n {
                    hist.road_m[i].push(z[ns + i]);
                    hist.disp_m[i].push(y[DISP0 + i]);
                }
                hist.acc1_m_per_s2.push(y[ACC1]);
                hist.relvel1_m_per_s.push(y[RELVEL1]);
                hist.pitch_acc_rad_per_s2.push(y[PITCH_ACC]);
                hist.fd1_n.push(y[FD1]);
            }
        }
        if j + 1 < total {
            next.iter_mut().for_each(|v| *v = 0.0);
            gemv_acc(&sys.step, sys.rows_x, &z, &mut next);
            z[..ns].copy_from_slice(&next[..ns]);
        }
    }
    let count = (total - first) as f64;
    let rms = |i: usize| f64::sqrt(sumsq[i] / count);
    TimeResult {
        summary: Summary {
            acc1_rms_m_per_s2: rms(ACC1),
            aw1_m_per_s2: f64::sqrt(aw_sumsq / count),
            absorbed_power1_w: power_sumsq / count,
            disp_max_m: disp_max,
            relvel1_rms_m_per_s: rms(RELVEL1),
            pitch_acc_rms_rad_per_s2: rms(PITCH_ACC),
            fd1_rms_n: rms(FD1),
            cg_acc_rms_m_per_s2: rms(CG_ACC),
            limit_hits: hits.iter().map(|h| h.hits).collect(),
        },
        histories: hist,
        time_step_s: dt,
        window_start_s: first as f64 * dt,
        window_s: w.duration_s(),
    }
}
