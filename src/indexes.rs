//! The paper's five performance indexes (§3.1, Eqs. 8–18) and the constraints (SPEC §5).
//!
//! Every index is taken at wheel 1, where the driver sits; the same quantities at the other
//! wheels become constraints.

use crate::error::InputError;
use crate::response::{validate_travel_limit, Summary};
use crate::vehicle::{Side, Vehicle};
use serde::{Deserialize, Serialize};

/// Index names, in SPEC order, with units.
pub const NAMES: [&str; 5] = [
    "PI1 driver acceleration",
    "PI2 wheel travel",
    "PI3 damper velocity",
    "PI4 pitch acceleration",
    "PI5 dynamic load",
];
pub const UNITS: [&str; 5] = ["m/s²", "m", "m/s", "rad/s²", "–"];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Constraints {
    /// Paper rule: per side, no wheel travels further than that side's front wheel.
    pub front_wheel_rule: bool,
    /// Bump-stop clearance on every wheel (m); none by default.
    pub travel_limit_m: Option<f64>,
}

impl Default for Constraints {
    fn default() -> Self {
        Constraints {
            front_wheel_rule: true,
            travel_limit_m: None,
        }
    }
}

impl Constraints {
    pub fn validate(&self) -> Result<(), InputError> {
        validate_travel_limit(self.travel_limit_m)
    }
}

/// Indexes and constraint state of one evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Indexes {
    /// PI1..PI5 in SPEC order (m/s², m, m/s, rad/s², –).
    pub pi: [f64; 5],
    /// Maximum dynamic displacement of every wheel (m).
    pub max_disp: Vec<f64>,
    /// Sum of the constraint excesses (m); 0 when feasible.
    pub violation: f64,
    /// Travel-limit excursions per wheel (0 without a limit).
    pub limit_hits: Vec<usize>,
    /// RMS body-centre acceleration (m/s²), for the paper's Table 1.
    pub cg_acc_rms: f64,
}

impl Indexes {
    /// `static_load_1_n` is wheel 1's static tyre load, for the dynamic load coefficient.
    pub fn from_summary(
        s: &Summary,
        vehicle: &Vehicle,
        static_load_1_n: f64,
        c: &Constraints,
    ) -> Indexes {
        let mut violation = 0.0;
        if c.front_wheel_rule {
            for side in [Side::Left, Side::Right] {
                let front = vehicle.front_wheel(side);
                let limit = s.disp_max_m[front];
                for (i, w) in vehicle.wheels.iter().enumerate() {
                    if w.side() == side && i != front {
                        violation += (s.disp_max_m[i] - limit).max(0.0);
                    }
                }
            }
        }
        if let Some(limit) = c.travel_limit_m {
            violation += s
                .disp_max_m
                .iter()
                .map(|d| (d - limit).max(0.0))
                .sum::<f64>();
        }
        Indexes {
            pi: [
                s.acc1_rms_m_per_s2,
                s.disp_max_m[0],
                s.relvel1_rms_m_per_s,
                s.pitch_acc_rms_rad_per_s2,
                (s.fd1_rms_n + static_load_1_n) / static_load_1_n,
            ],
            max_disp: s.disp_max_m.clone(),
            violation,
            limit_hits: s.limit_hits.clone(),
            cg_acc_rms: s.cg_acc_rms_m_per_s2,
        }
    }
}
