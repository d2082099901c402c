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
    pub fn modes(&self) -> Vec<Mode> {
        let a = self.state_matrix();
        let d = self.dof();
        let eig = a.clone().complex_eigenvalues();
        let masses: Vec<f64> = (0..d).map(|i| self.mass_matrix()[(i, i)]).collect();
        let ac = a.map(|x| Complex64::new(x, 0.0));
        let mut modes = Vec::new();
        for lambda in eig.iter() {
            // One mode per conjugate pair; real roots are overdamped motions reported singly.
            if lambda.im < 0.0 {
                continue;
            }
            let shape = eigenvector(&ac, *lambda);
            let energy: Vec<f64> = (0..d).map(|i| masses[i] * shape[i].norm_sqr()).collect();
            let label = label_for(&energy, self.vehicle.wheel_count());
            let wn = libm::hypot(lambda.re, lambda.im);
            let overdamped = lambda.im.abs() <= 1e-9 * wn.max(1.0);
            modes.push(Mode {
                label: if overdamped {
                    format!("{label} (overdamped)")
                } else {
                    label
                },
                freq_hz: wn / (2.0 * PI),
                damping_ratio: if wn > 0.0 { -lambda.re / wn } else { 1.0 },
            });
        }
        modes.sort_by(|a, b| {
            a.freq_hz
                .total_cmp(&b.freq_hz)
                .then_with(|| a.label.cmp(&b.label))
        });
        modes
    }
}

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
