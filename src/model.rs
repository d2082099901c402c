//! The 15-DOF (in general 3 + n) linear ride model: mass, damping and stiffness matrices, the
//! static wheel loads, and the modal analysis (SPEC §2).
//!
//! Coordinates: body bounce x (+ up), pitch θ (+ raises the front), roll φ (+ raises the left),
//! then one vertical displacement per wheel. All measured from static equilibrium.

use crate::error::InputError;
use crate::vehicle::{Allocation, Vehicle};
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Standard gravity used for the static loads (m/s²), as SPEC §2 fixes it.
pub const G_M_PER_S2: f64 = 9.81;

/// The assembled model of one vehicle with one allocation.
#[derive(Debug, Clone)]
pub struct Model {
    pub vehicle: Vehicle,
    pub allocation: Allocation,
}

impl Model {
    pub fn new(vehicle: &Vehicle, allocation: &Allocation) -> Result<Model, InputError> {
        vehicle.validate()?;
        allocation.validate(vehicle)?;
        Ok(Model {
            vehicle: vehicle.clone(),
            allocation: allocation.clone(),
        })
    }

    pub fn dof(&self) -> usize {
        3 + self.vehicle.wheel_count()
    }

    /// Lever arms `[1, lz_i, ly_i]`: body point above wheel i is `z_i = B_i · [x, θ, φ]`.
    pub fn lever(&self, i: usize) -> [f64; 3] {
        let w = &self.vehicle.wheels[i];
        [1.0, w.lz_m, w.ly_m]
    }

    pub fn mass_matrix(&self) -> DMatrix<f64> {
        let v = &self.vehicle;
        let mut m = DMatrix::zeros(self.dof(), self.dof());
        m[(0, 0)] = v.body_mass_kg;
        m[(1, 1)] = v.pitch_inertia_kg_m2;
        m[(2, 2)] = v.roll_inertia_kg_m2;
        for (i, w) in v.wheels.iter().enumerate() {
            m[(3 + i, 3 + i)] = w.mass_kg;
        }
        m
    }

    /// Suspension elements `s_i` between body point i and wheel i, tyre elements `t_i`
    /// between wheel i and the road, assembled into one symmetric matrix.
    fn assemble(&self, s: &[f64], t: impl Fn(usize) -> f64) -> DMatrix<f64> {
        let mut k = DMatrix::zeros(self.dof(), self.dof());
        for (i, &si) in s.iter().enumerate() {
            let b = self.lever(i);
            for r in 0..3 {
                for c in 0..3 {
                    k[(r, c)] += si * b[r] * b[c];
                }
                k[(r, 3 + i)] -= si * b[r];
                k[(3 + i, r)] -= si * b[r];
            }
            k[(3 + i, 3 + i)] += si + t(i);
        }
        k
    }

    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        self.assemble(&self.allocation.ks_n_per_m, |i| {
            self.vehicle.wheels[i].tyre_stiffness_n_per_m
        })
    }

    pub fn damping_matrix(&self) -> DMatrix<f64> {
        self.assemble(&self.allocation.cs_ns_per_m, |i| {
            self.vehicle.wheels[i].tyre_damping_ns_per_m
        })
    }

    /// Static tyre load of every wheel (N, + pressing down): the tyre forces at gravity
    /// equilibrium of this linear model, `K u = f` with gravity on bounce and on every wheel.
    pub fn static_loads_n(&self) -> Vec<f64> {
        let n = self.vehicle.wheel_count();
        let mut f = DVector::zeros(self.dof());
        f[0] = -self.vehicle.body_mass_kg * G_M_PER_S2;
        for (i, w) in self.vehicle.wheels.iter().enumerate() {
            f[3 + i] = -w.mass_kg * G_M_PER_S2;
        }
        // K is symmetric positive definite for a validated model (positive stiffnesses and two
        // distinct wheel positions a side), so Cholesky cannot fail; LU is the fallback anyway.
        let k = self.stiffness_matrix();
        let u = match k.clone().cholesky() {
            Some(c) => c.solve(&f),
            None => k
                .lu()
                .solve(&f)
                .unwrap_or_else(|| DVector::zeros(self.dof())),
        };
        (0..n)
            .map(|i| -self.vehicle.wheels[i].tyre_stiffness_n_per_m * u[3 + i])
            .collect()
    }

    /// First-order state matrix `[[0, I], [−M⁻¹K, −M⁻¹C]]` (state: displacements, velocities).
    pub fn state_matrix(&self) -> DMatrix<f64> {
        let d = self.dof();
        let minv = self.mass_matrix().map_diagonal(|m| 1.0 / m);
        let k = self.stiffness_matrix();
        let c = self.damping_matrix();
        let mut a = DMatrix::zeros(2 * d, 2 * d);
        for i in 0..d {
            a[(i, d + i)] = 1.0;
            for j in 0..d {
                a[(d + i, j)] = -minv[i] * k[(i, j)];
                a[(d + i, d + j)] = -minv[i] * c[(i, j)];
            }
        }
        a
    }

    /// Every mode of the damped model, sorted by frequency and labelled by the DOF group that
    /// holds most of its kinetic energy.
    ///
    /// The eigenvalues of the state matrix come from [`hessenberg_qr_eigenvalues`], a
    /// double-shift QR with exceptional shifts and an iteration cap, so the call always ends:
    /// nalgebra's own Schur iteration has neither and never returns when five or more
    /// identical wheels hop overdamped (repeated real roots). A complex pair is one mode with
    /// `ω_n = |λ|`, `ζ = −Re λ/|λ|`. Two real roots `λ₁, λ₂` of one overdamped motion are one
    /// mode with `ω_n = √(λ₁λ₂)`, `ζ = −(λ₁ + λ₂)/(2√(λ₁λ₂))` > 1, labelled `(overdamped)`.
    /// Should the QR ever fail its cap, the modes come from the undamped problem with modal
    /// damping instead (approximate when the damping is not proportional).
    pub fn modes(&self) -> Vec<Mode> {
        let a = self.state_matrix();
        if a.iter().any(|x| !x.is_finite()) {
            return Vec::new();
        }
        match hessenberg_qr_eigenvalues(&a) {
            Some(eig) => self.modes_from_eigenvalues(&a, &eig),
            None => self.modes_undamped_with_modal_damping(),
        }
    }

    /// Decay rate `min(−Re λ)` of the slowest mode (1/s): `ζ ω_n` of the least-damped one.
    /// `None` if the eigenvalues could not be found, or a mode does not decay (no damping).
    pub fn slowest_decay_per_s(&self) -> Option<f64> {
        let eig = hessenberg_qr_eigenvalues(&self.state_matrix())?;
        let slowest = eig.iter().map(|l| -l.re).fold(f64::INFINITY, f64::min);
        (slowest > 0.0 && slowest.is_finite()).then_some(slowest)
    }

    /// Kinetic energy per DOF of a shape (displacement part of a state vector).
    fn energy(&self, shape: &[Complex64]) -> Vec<f64> {
        let m = self.mass_matrix();
        (0..self.dof())
            .map(|i| m[(i, i)] * shape[i].norm_sqr())
            .collect()
    }

    fn modes_from_eigenvalues(&self, a: &DMatrix<f64>, eig: &[Complex64]) -> Vec<Mode> {
        let d = self.dof();
        let wheels = self.vehicle.wheel_count();
        let ac = a.map(|x| Complex64::new(x, 0.0));
        let (k, mm) = (self.stiffness_matrix(), self.mass_matrix());
        let quad = |m: &DMatrix<f64>, u: &[f64]| {
            (0..d)
                .map(|i| u[i] * (0..d).map(|j| m[(i, j)] * u[j]).sum::<f64>())
                .sum::<f64>()
        };
        let mut modes = Vec::new();
        // Real roots with the energy of their shape and the root their shape's own oscillator
        // `m λ² + c λ + k = 0` (Rayleigh quotients on the shape) pairs them with, `k/(m λ)`.
        let mut real: Vec<(f64, f64, Vec<f64>)> = Vec::new();
        for lambda in eig {
            if lambda.im < 0.0 {
                continue;
            }
            // A repeated real root (identical wheels hopping overdamped) comes out of the QR
            // as a pair split by rounding, `λ ± iε`: that is two real roots, not a mode with
            // a frequency.
            let near_real = lambda.im <= REPEATED_ROOT_SPLIT * libm::hypot(lambda.re, lambda.im);
            let root = if near_real {
                Complex64::new(lambda.re, 0.0)
            } else {
                *lambda
            };
            let shape = eigenvector(&ac, root);
            let energy = self.energy(&shape[..d]);
            if near_real {
                let u: Vec<f64> = shape[..d].iter().map(|z| z.re).collect();
                let (mu, ku) = (quad(&mm, &u), quad(&k, &u));
                let partner = if mu > 0.0 && root.re != 0.0 {
                    ku / (mu * root.re)
                } else {
                    f64::NAN
                };
                let copies = if lambda.im == 0.0 { 1 } else { 2 };
                for _ in 0..copies {
                    real.push((root.re, partner, energy.clone()));
                }
                continue;
            }
            // `libm::hypot`, not `Complex::norm` (std's hypot): the bits must match in wasm.
            let wn = libm::hypot(lambda.re, lambda.im);
            modes.push(Mode {
                label: label_for(&energy, wheels),
                freq_hz: wn / (2.0 * PI),
                damping_ratio: if wn > 0.0 { -lambda.re / wn } else { 1.0 },
            });
        }
        // Pair the real roots that predict each other best first (global greedy on the
        // mismatch both ways), accepting a pair within 5 %: the two then are one overdamped
        // motion. A root with no partner (e.g. the body creeping on its dampers while the
        // wheels stay on their tyres) is listed alone, with its rate |λ|/2π and ratio 1.
        real.sort_by(|x, y| y.0.total_cmp(&x.0));
        let miss = |i: usize, j: usize| {
            let (li, pi, _) = &real[i];
            let (lj, pj, _) = &real[j];
            (lj - pi).abs() / pi.abs() + (li - pj).abs() / pj.abs()
        };
        let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
        for i in 0..real.len() {
            for j in i + 1..real.len() {
                let m = miss(i, j);
                if m <= 0.1 {
                    candidates.push((m, i, j));
                }
            }
        }
        candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        let mut partner_of: Vec<Option<usize>> = vec![None; real.len()];
        let mut used = vec![false; real.len()];
        for (_, i, j) in candidates {
            if !used[i] && !used[j] {
                used[i] = true;
                used[j] = true;
                partner_of[i] = Some(j);
                partner_of[j] = Some(i);
            }
        }
        for i in 0..real.len() {
            let (li, _, ref ei) = real[i];
            let (freq_hz, damping_ratio, energy) = match partner_of[i] {
                Some(j) if j < i => continue,
                Some(j) => {
                    let lj = real[j].0;
                    let wn = f64::sqrt(li * lj);
                    let e: Vec<f64> = (0..d).map(|r| ei[r] + real[j].2[r]).collect();
                    (wn / (2.0 * PI), -(li + lj) / (2.0 * wn), e)
                }
                None => (li.abs() / (2.0 * PI), 1.0, ei.clone()),
            };
            modes.push(Mode {
                label: format!("{} (overdamped)", label_for(&energy, wheels)),
                freq_hz,
                damping_ratio,
            });
        }
        sort_modes(&mut modes);
        modes
    }

    /// The fallback: undamped modes of `M⁻¹ᐟ² K M⁻¹ᐟ²` (symmetric, so its eigen-solver always
    /// converges) with the modal damping ratio `φᵀCφ / (2 ω φᵀMφ)` of each.
    fn modes_undamped_with_modal_damping(&self) -> Vec<Mode> {
        let d = self.dof();
        let mm = self.mass_matrix();
        let s: Vec<f64> = (0..d).map(|i| 1.0 / f64::sqrt(mm[(i, i)])).collect();
        let (k, c) = (self.stiffness_matrix(), self.damping_matrix());
        let kt = DMatrix::from_fn(d, d, |i, j| s[i] * k[(i, j)] * s[j]);
        let Some(e) = nalgebra::SymmetricEigen::try_new(kt, f64::EPSILON, 1000 * d) else {
            return Vec::new();
        };
        let mut modes = Vec::new();
        for j in 0..d {
            let v: Vec<f64> = (0..d).map(|i| e.eigenvectors[(i, j)]).collect();
            let wn = f64::sqrt(e.eigenvalues[j].max(0.0));
            let cj: f64 = (0..d)
                .map(|r| v[r] * s[r] * (0..d).map(|q| c[(r, q)] * s[q] * v[q]).sum::<f64>())
                .sum();
            let zeta = if wn > 0.0 { cj / (2.0 * wn) } else { 1.0 };
            let shape: Vec<Complex64> = (0..d).map(|i| Complex64::new(v[i] * s[i], 0.0)).collect();
            let label = label_for(&self.energy(&shape), self.vehicle.wheel_count());
            modes.push(Mode {
                label: if zeta >= 1.0 {
                    format!("{label} (overdamped)")
                } else {
                    label
                },
                freq_hz: wn / (2.0 * PI),
                damping_ratio: zeta,
            });
        }
        sort_modes(&mut modes);
        modes
    }
}

fn sort_modes(modes: &mut [Mode]) {
    modes.sort_by(|a, b| {
        a.freq_hz
            .total_cmp(&b.freq_hz)
            .then_with(|| a.label.cmp(&b.label))
    });
}

/// Eigenvalues of a real square matrix: Householder reduction to Hessenberg form, then the
/// implicit double-shift QR iteration of EISPACK's `hqr` with an exceptional shift after every
/// 10 iterations without a deflation, which separates repeated roots where plain Francis
/// shifts stall. At most `30 max(n, 10)` QR sweeps in all (LAPACK's budget): `None` past
/// that, so the work is bounded whatever the input. Only `+ − × ÷` and `sqrt`, in a fixed
/// order, so the bits are the same on every platform.
pub fn hessenberg_qr_eigenvalues(a: &DMatrix<f64>) -> Option<Vec<Complex64>> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n || a.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if scale == 0.0 {
        return Some(vec![Complex64::default(); n]);
    }
    let h = nalgebra::Hessenberg::new(a / scale).unpack_h();
    let mut h: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| h[(i, j)]).collect())
        .collect();
    let (mut wr, mut wi) = (vec![0.0; n], vec![0.0; n]);
    let sign = |a: f64, b: f64| if b >= 0.0 { a.abs() } else { -a.abs() };
    let mut anorm = 0.0;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            anorm += h[i][j].abs();
        }
    }
    let mut nn = n as isize - 1;
    let mut t = 0.0;
    // LAPACK's budget: 30 iterations per row over the whole matrix (at least 300).
    let budget = 30 * n.max(10);
    let mut total = 0usize;
    while nn >= 0 {
        let mut its = 0;
        loop {
            let u = nn as usize;
            let mut l = u;
            while l >= 1 {
                let mut s = h[l - 1][l - 1].abs() + h[l][l].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if h[l][l - 1].abs() + s == s {
                    h[l][l - 1] = 0.0;
                    break;
                }
                l -= 1;
            }
            let mut x = h[u][u];
            if l == u {
                wr[u] = x + t;
                wi[u] = 0.0;
                nn -= 1;
            } else {
                let mut y = h[u - 1][u - 1];
                let mut w = h[u][u - 1] * h[u - 1][u];
                if l == u - 1 {
                    let p = 0.5 * (y - x);
                    let q = p * p + w;
                    let z = f64::sqrt(q.abs());
                    x += t;
                    if q >= 0.0 {
                        let z = p + sign(z, p);
                        wr[u - 1] = x + z;
                        wr[u] = if z != 0.0 { x - w / z } else { x + z };
                        wi[u - 1] = 0.0;
                        wi[u] = 0.0;
                    } else {
                        wr[u - 1] = x + p;
                        wr[u] = x + p;
                        wi[u - 1] = -z;
                        wi[u] = z;
                    }
                    nn -= 2;
                } else {
                    if total == budget {
                        return None;
                    }
                    total += 1;
                    if its > 0 && its % 10 == 0 {
                        t += x;
                        for i in 0..=u {
                            h[i][i] -= x;
                        }
                        let s = h[u][u - 1].abs() + h[u - 1][u - 2].abs();
                        x = 0.75 * s;
                        y = x;
                        w = -0.4375 * s * s;
                    }
                    its += 1;
                    let (mut p, mut q, mut r);
                    let mut m = u - 2;
                    loop {
                        let z = h[m][m];
                        let rr = x - z;
                        let ss = y - z;
                        p = (rr * ss - w) / h[m + 1][m] + h[m][m + 1];
                        q = h[m + 1][m + 1] - z - rr - ss;
                        r = h[m + 2][m + 1];
                        let s = p.abs() + q.abs() + r.abs();
                        p /= s;
                        q /= s;
                        r /= s;
                        if m == l {
                            break;
                        }
                        let uu = h[m][m - 1].abs() * (q.abs() + r.abs());
                        let vv =
                            p.abs() * (h[m - 1][m - 1].abs() + z.abs() + h[m + 1][m + 1].abs());
                        if uu + vv == vv {
                            break;
                        }
                        m -= 1;
                    }
                    for i in m + 2..=u {
                        h[i][i - 2] = 0.0;
                        if i != m + 2 {
                            h[i][i - 3] = 0.0;
                        }
                    }
                    let mut k = m;
                    while k < u {
                        if k != m {
                            p = h[k][k - 1];
                            q = h[k + 1][k - 1];
                            r = if k + 1 != u { h[k + 2][k - 1] } else { 0.0 };
                            x = p.abs() + q.abs() + r.abs();
                            if x != 0.0 {
                                p /= x;
                                q /= x;
                                r /= x;
                            }
                        }
                        let s = sign(f64::sqrt(p * p + q * q + r * r), p);
                        if s != 0.0 {
                            if k == m {
                                if l != m {
                                    h[k][k - 1] = -h[k][k - 1];
                                }
                            } else {
                                h[k][k - 1] = -s * x;
                            }
                            p += s;
                            x = p / s;
                            y = q / s;
                            let z = r / s;
                            q /= p;
                            r /= p;
                            for j in k..=u {
                                let mut pp = h[k][j] + q * h[k + 1][j];
                                if k + 1 != u {
                                    pp += r * h[k + 2][j];
                                    h[k + 2][j] -= pp * z;
                                }
                                h[k + 1][j] -= pp * y;
                                h[k][j] -= pp * x;
                            }
                            let mmin = u.min(k + 3);
                            for i in l..=mmin {
                                let mut pp = x * h[i][k] + y * h[i][k + 1];
                                if k + 1 != u {
                                    pp += z * h[i][k + 2];
                                    h[i][k + 2] -= pp * r;
                                }
                                h[i][k + 1] -= pp * q;
                                h[i][k] -= pp;
                            }
                        }
                        k += 1;
                    }
                }
            }
            if nn < 1 || l as isize >= nn - 1 {
                break;
            }
        }
    }
    let out: Vec<Complex64> = (0..n)
        .map(|i| Complex64::new(wr[i] * scale, wi[i] * scale))
        .collect();
    out.iter()
        .all(|z| z.re.is_finite() && z.im.is_finite())
        .then_some(out)
}

/// Relative size of the imaginary part below which a computed pair `λ ± iε` is a repeated
/// real root split by rounding. Rounding splits a double root by about √ε_machine ≈ 1e-8 of
/// its size; a real mode this close to critical damping has ζ within 1e-12 of 1 either way.
const REPEATED_ROOT_SPLIT: f64 = 1e-6;

/// One vibration mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    pub label: String,
    /// Undamped natural frequency `|λ|/2π` (Hz).
    pub freq_hz: f64,
    /// `−Re λ / |λ|`; 1 for an overdamped (real) root.
    pub damping_ratio: f64,
}

/// Inverse iteration from a slightly shifted eigenvalue: two solves give the shape to plotting
/// accuracy, which is all the labelling needs.
fn eigenvector(a: &DMatrix<Complex64>, lambda: Complex64) -> Vec<Complex64> {
    let n = a.nrows();
    let shift = lambda + Complex64::new(1e-7, 1e-7) * libm::hypot(lambda.re, lambda.im).max(1e-3);
    let mut m = a.clone();
    for i in 0..n {
        m[(i, i)] -= shift;
    }
    let lu = m.lu();
    let mut v = DVector::from_element(n, Complex64::new(1.0, 0.0));
    for _ in 0..3 {
        match lu.solve(&v) {
            Some(next) => {
                let norm = next.norm();
                if norm == 0.0 || !norm.is_finite() {
                    break;
                }
                v = next / Complex64::new(norm, 0.0);
            }
            None => break,
        }
    }
    v.iter().copied().collect()
}

fn label_for(energy: &[f64], wheels: usize) -> String {
    let total: f64 = energy.iter().sum();
    let body = energy[0] + energy[1] + energy[2];
    if total > 0.0 && body >= 0.5 * total {
        let names = ["bounce", "pitch", "roll"];
        let k = (0..3)
            .max_by(|&a, &b| energy[a].total_cmp(&energy[b]))
            .unwrap_or(0);
        return names[k].to_string();
    }
    let wheel_total = total - body;
    let w = (0..wheels)
        .max_by(|&a, &b| energy[3 + a].total_cmp(&energy[3 + b]))
        .unwrap_or(0);
    // Identical wheels share one frequency; their shapes then mix freely and naming a
    // single wheel would be arbitrary.
    if energy[3 + w] > 0.5 * wheel_total {
        format!("wheel hop (wheel {})", w + 1)
    } else {
        "wheel hop".to_string()
    }
}
