//! The vehicle as data: a rigid body on a list of road wheels, and the suspension allocation.
//!
//! Nothing here hard-codes six wheels a side. The paper's Table 5 vehicle is only the default.

use crate::error::{check_range, check_range_with, InputError};
use serde::{Deserialize, Serialize};

/// Most wheels the model accepts on one side. Bounds the work of every evaluation.
pub const MAX_WHEELS_PER_SIDE: usize = 16;

/// Body (sprung) mass range (kg): the lightest tracked carriers (about 1 t) to the heaviest
/// tanks (about 70 t), with a margin either way.
pub const BODY_MASS_KG: (f64, f64) = (500.0, 2.0e5);
/// Radius of gyration `√(I/m)` of the body in pitch and roll (m): a body a few metres long
/// has one of about a metre (Table 5: 2.97 m pitch, 1.76 m roll).
pub const GYRATION_RADIUS_M: (f64, f64) = (0.2, 10.0);
/// Left-right rut distance (m): track gauges run from about 1.5 to 3.5 m.
pub const RUT_DISTANCE_M: (f64, f64) = (0.5, 10.0);
/// Road-wheel (unsprung) mass (kg): light wheels with their arms weigh some tens of kg,
/// heavy ones a few hundred (Table 5: 332 kg).
pub const WHEEL_MASS_KG: (f64, f64) = (10.0, 2000.0);
/// Tyre or track-pad vertical stiffness (N/m): soft tyres to steel wheels on rubber pads
/// (Table 5: 6.6e6 N/m).
pub const TYRE_STIFFNESS_N_PER_M: (f64, f64) = (1.0e5, 1.0e9);
/// Suspension stiffness of one wheel (N/m): the top is far stiffer than any road-wheel spring
/// (Table 4 ends at 3.39e5); the bottom keeps the static sag of the body finite.
pub const SUSPENSION_STIFFNESS_N_PER_M: (f64, f64) = (1.0e3, 1.0e8);
/// Suspension damping an allocation accepts (N s/m).
pub const SUSPENSION_DAMPING_NS_PER_M: (f64, f64) = (0.0, 1.0e7);

/// One road wheel (unsprung mass on its tyre/track pad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wheel {
    /// Longitudinal position from the body centre of mass, + forward (m).
    pub lz_m: f64,
    /// Lateral position from the body centre of mass, + left (m). Its sign picks the side.
    pub ly_m: f64,
    /// Unsprung mass (kg).
    pub mass_kg: f64,
    /// Vertical tyre/track-pad stiffness (N/m).
    pub tyre_stiffness_n_per_m: f64,
    /// Tyre damping (N s/m). The paper does not give it; SPEC sets 0.
    pub tyre_damping_ns_per_m: f64,
}

/// Which track a wheel runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

impl Wheel {
    pub fn side(&self) -> Side {
        if self.ly_m > 0.0 {
            Side::Left
        } else {
            Side::Right
        }
    }
}

/// The sprung body and its wheels. Wheel 1 (index 0) is the left front wheel, where the
/// driver sits and where the paper takes its indexes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Sprung (body) mass (kg).
    pub body_mass_kg: f64,
    /// Pitch moment of inertia (kg m²); the paper calls it Iz.
    pub pitch_inertia_kg_m2: f64,
    /// Roll moment of inertia (kg m²); the paper calls it Iy.
    pub roll_inertia_kg_m2: f64,
    /// Left-right rut distance used by the road's phase coherence (m).
    pub rut_distance_m: f64,
    pub wheels: Vec<Wheel>,
}

impl Default for Vehicle {
    /// Paper Table 5 (SPEC §1).
    fn default() -> Self {
        const LZ_M: [f64; 6] = [2.462, 1.486, 0.556, -0.324, -1.024, -1.764];
        let wheel = |lz_m: f64, ly_m: f64| Wheel {
            lz_m,
            ly_m,
            mass_kg: 332.0,
            tyre_stiffness_n_per_m: 6_597_421.0,
            tyre_damping_ns_per_m: 0.0,
        };
        let wheels = LZ_M
            .iter()
            .map(|&lz| wheel(lz, 1.30))
            .chain(LZ_M.iter().map(|&lz| wheel(lz, -1.30)))
            .collect();
        Vehicle {
            body_mass_kg: 24_500.0,
            pitch_inertia_kg_m2: 216_531.0,
            roll_inertia_kg_m2: 75_564.0,
            rut_distance_m: 2.6,
            wheels,
        }
    }
}

impl Vehicle {
    pub fn wheel_count(&self) -> usize {
        self.wheels.len()
    }

    /// Total mass that the tyres carry at rest (kg).
    pub fn total_mass_kg(&self) -> f64 {
        self.body_mass_kg + self.wheels.iter().map(|w| w.mass_kg).sum::<f64>()
    }

    /// Index of the front wheel (largest lz) of a side. Validation guarantees every side has one.
    pub fn front_wheel(&self, side: Side) -> usize {
        let mut best = None::<usize>;
        for (i, w) in self.wheels.iter().enumerate() {
            if w.side() == side && best.is_none_or(|b| w.lz_m > self.wheels[b].lz_m) {
                best = Some(i);
            }
        }
        best.unwrap_or(0)
    }

    /// Road delay distance of each wheel behind wheel 1 (m): wheel i meets the profile
    /// `lz_1 − lz_i` later than wheel 1 does.
    pub fn delay_distances_m(&self) -> Vec<f64> {
        let lz1 = self.wheels.first().map_or(0.0, |w| w.lz_m);
        self.wheels.iter().map(|w| lz1 - w.lz_m).collect()
    }

    pub fn validate(&self) -> Result<(), InputError> {
        check_range(
            "vehicle.body_mass_kg",
            self.body_mass_kg,
            BODY_MASS_KG.0,
            BODY_MASS_KG.1,
            "kg",
        )?;
        // Inertias as radii of gyration `√(I/m)`: a range that scales with the body.
        for (field, inertia) in [
            ("vehicle.pitch_inertia_kg_m2", self.pitch_inertia_kg_m2),
            ("vehicle.roll_inertia_kg_m2", self.roll_inertia_kg_m2),
        ] {
            let (lo, hi) = (
                self.body_mass_kg * GYRATION_RADIUS_M.0 * GYRATION_RADIUS_M.0,
                self.body_mass_kg * GYRATION_RADIUS_M.1 * GYRATION_RADIUS_M.1,
            );
            if !inertia.is_finite() || inertia < lo || inertia > hi {
                return Err(InputError::new(
                    field,
                    format!(
                        "must be a number from {lo} to {hi} kg m² (a radius of gyration of {} to {} m for this body mass), got {inertia}",
                        GYRATION_RADIUS_M.0, GYRATION_RADIUS_M.1
                    ),
                ));
            }
        }
        check_range(
            "vehicle.rut_distance_m",
            self.rut_distance_m,
            RUT_DISTANCE_M.0,
            RUT_DISTANCE_M.1,
            "m",
        )?;
        for (i, w) in self.wheels.iter().enumerate() {
            let f = |name: &str| format!("vehicle.wheels[{}].{name}", i + 1);
            check_range(&f("lz_m"), w.lz_m, -50.0, 50.0, "m")?;
            check_range(&f("ly_m"), w.ly_m, -10.0, 10.0, "m")?;
            if w.ly_m.abs() < 1e-3 {
                return Err(InputError::new(
                    f("ly_m"),
                    "must be at least 0.001 m from the centre line (+ left, − right)",
                ));
            }
            check_range(
                &f("mass_kg"),
                w.mass_kg,
                WHEEL_MASS_KG.0,
                WHEEL_MASS_KG.1,
                "kg",
            )?;
            check_range(
                &f("tyre_stiffness_n_per_m"),
                w.tyre_stiffness_n_per_m,
                TYRE_STIFFNESS_N_PER_M.0,
                TYRE_STIFFNESS_N_PER_M.1,
                "N/m",
            )?;
            // At most critical damping of the wheel on its tyre, 2√(kt·mt): a tyre or track
            // pad is a lightly damped spring, and beyond that the wheel would follow the road
            // through its damper faster than any time step resolves.
            let critical = 2.0 * f64::sqrt(w.tyre_stiffness_n_per_m * w.mass_kg);
            if !w.tyre_damping_ns_per_m.is_finite()
                || w.tyre_damping_ns_per_m < 0.0
                || w.tyre_damping_ns_per_m > critical
            {
                return Err(InputError::new(
                    f("tyre_damping_ns_per_m"),
                    format!(
                        "must be a number from 0 to {critical:.0} N s/m (critical damping 2√(kt·mt) of this wheel on its tyre), got {}",
                        w.tyre_damping_ns_per_m
                    ),
                ));
            }
        }
        for side in [Side::Left, Side::Right] {
            let on_side: Vec<usize> = (0..self.wheels.len())
                .filter(|&i| self.wheels[i].side() == side)
                .collect();
            let name = match side {
                Side::Left => "left (ly > 0)",
                Side::Right => "right (ly < 0)",
            };
            if on_side.len() < 2 || on_side.len() > MAX_WHEELS_PER_SIDE {
                return Err(InputError::new(
                    "vehicle.wheels",
                    format!(
                        "the {name} side must have 2 to {MAX_WHEELS_PER_SIDE} wheels, got {}",
                        on_side.len()
                    ),
                ));
            }
            for (a, &i) in on_side.iter().enumerate() {
                for &j in &on_side[a + 1..] {
                    if (self.wheels[i].lz_m - self.wheels[j].lz_m).abs() < 1e-3 {
                        return Err(InputError::new(
                            format!("vehicle.wheels[{}].lz_m", j + 1),
                            format!(
                                "duplicates the position of wheel {} on the same side (wheels must be at least 0.001 m apart)",
                                i + 1
                            ),
                        ));
                    }
                }
            }
        }
        if self.front_wheel(Side::Left) != 0 {
            return Err(InputError::new(
                "vehicle.wheels[1]",
                "wheel 1 must be the left front wheel (largest lz on the left side): the indexes are taken there",
            ));
        }
        Ok(())
    }
}

/// Suspension stiffness and damping of every wheel: the design variables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Allocation {
    /// Suspension stiffness per wheel (N/m).
    pub ks_n_per_m: Vec<f64>,
    /// Suspension damping per wheel (N s/m).
    pub cs_ns_per_m: Vec<f64>,
}

/// SPEC §6 baseline: the paper's unpublished "initial stiffness and damping".
pub const BASELINE_KS_N_PER_M: f64 = 3.25e5;
pub const BASELINE_CS_NS_PER_M: f64 = 2.0e4;

impl Allocation {
    pub fn uniform(wheels: usize, ks_n_per_m: f64, cs_ns_per_m: f64) -> Self {
        Allocation {
            ks_n_per_m: vec![ks_n_per_m; wheels],
            cs_ns_per_m: vec![cs_ns_per_m; wheels],
        }
    }

    pub fn baseline(vehicle: &Vehicle) -> Self {
        Self::uniform(
            vehicle.wheel_count(),
            BASELINE_KS_N_PER_M,
            BASELINE_CS_NS_PER_M,
        )
    }

    pub fn validate(&self, vehicle: &Vehicle) -> Result<(), InputError> {
        let n = vehicle.wheel_count();
        for (name, v) in [
            ("ks_n_per_m", &self.ks_n_per_m),
            ("cs_ns_per_m", &self.cs_ns_per_m),
        ] {
            if v.len() != n {
                return Err(InputError::new(
                    format!("allocation.{name}"),
                    format!("needs one value per wheel ({n}), got {}", v.len()),
                ));
            }
        }
        for i in 0..n {
            check_range_with(
                || format!("allocation.ks_n_per_m[{}]", i + 1),
                self.ks_n_per_m[i],
                SUSPENSION_STIFFNESS_N_PER_M,
                "N/m",
            )?;
            check_range_with(
                || format!("allocation.cs_ns_per_m[{}]", i + 1),
                self.cs_ns_per_m[i],
                SUSPENSION_DAMPING_NS_PER_M,
                "N s/m",
            )?;
        }
        Ok(())
    }
}
