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

/// A ride metric at the driver that a study can add to the paper's five, as an extra index
/// (its own single-index search, a weight in U, a Table 3 row) or as a constraint. The
/// ride-limited speed is neither: it costs a bracketed solve over speed (dozens of steady
/// plans) per allocation, far too much inside a search; it is reported for the optima.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExtraIndex {
    /// ISO 2631-1 Wk-weighted RMS vertical acceleration a_w (m/s²).
    Aw,
    /// Pradko–Lee vertical absorbed power (W).
    Power,
}

impl ExtraIndex {
    pub const ALL: [ExtraIndex; 2] = [ExtraIndex::Aw, ExtraIndex::Power];

    pub fn parse(s: &str) -> Option<ExtraIndex> {
        match s {
            "aw" | "a_w" => Some(ExtraIndex::Aw),
            "power" => Some(ExtraIndex::Power),
            _ => None,
        }
    }

    pub fn key(self) -> &'static str {
        match self {
            ExtraIndex::Aw => "aw",
            ExtraIndex::Power => "power",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ExtraIndex::Aw => "a_w ISO 2631-1 weighted acceleration",
            ExtraIndex::Power => "absorbed power",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            ExtraIndex::Aw => "m/s²",
            ExtraIndex::Power => "W",
        }
    }

    pub fn value(self, r: &RideIndexes) -> f64 {
        match self {
            ExtraIndex::Aw => r.aw_m_per_s2,
            ExtraIndex::Power => r.absorbed_power_w,
        }
    }
}

/// The ride metrics of one evaluation at the driver, exact per harmonic in the steady
/// evaluator (a bilinear filter on z̈_1 in the time-domain one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RideIndexes {
    pub aw_m_per_s2: f64,
    pub absorbed_power_w: f64,
}

/// Upper limit on a ride metric at the study's road and speed: "absorbed power ≤ 6 W".
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RideLimit {
    pub metric: ExtraIndex,
    /// In the metric's unit (m/s² or W).
    pub max: f64,
}

/// Most ride limits a setup may carry.
pub const MAX_RIDE_LIMITS: usize = 4;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Constraints {
    /// Paper rule: per side, no wheel travels further than that side's front wheel.
    pub front_wheel_rule: bool,
    /// Bump-stop clearance on every wheel (m); none by default.
    pub travel_limit_m: Option<f64>,
    /// Ride-metric limits at the driver (setup version 2); none by default, and then left
    /// out, so a version 1 setup reads and writes as before. The excess counts toward the
    /// violation relative to the limit, `(value − max)/max`, beside the metres of travel.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ride_limits: Vec<RideLimit>,
}

impl Default for Constraints {
    fn default() -> Self {
        Constraints {
            front_wheel_rule: true,
            travel_limit_m: None,
            ride_limits: Vec::new(),
        }
    }
}

impl Constraints {
    pub fn validate(&self) -> Result<(), InputError> {
        validate_travel_limit(self.travel_limit_m)?;
        if self.ride_limits.len() > MAX_RIDE_LIMITS {
            return Err(InputError::new(
                "constraints.ride_limits",
                format!(
                    "at most {MAX_RIDE_LIMITS} ride limits, got {}",
                    self.ride_limits.len()
                ),
            ));
        }
        for (i, l) in self.ride_limits.iter().enumerate() {
            let hi = match l.metric {
                ExtraIndex::Aw => 100.0,
                ExtraIndex::Power => 1e4,
            };
            if !(l.max.is_finite() && l.max > 0.0 && l.max <= hi) {
                return Err(InputError::new(
                    format!("constraints.ride_limits[{}].max", i + 1),
                    format!(
                        "must be above 0 and at most {hi} {}, got {}",
                        l.metric.unit(),
                        l.max
                    ),
                ));
            }
        }
        Ok(())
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
    /// a_w and absorbed power at the driver, when the study uses them (extra indexes or
    /// ride limits); absent otherwise, so the paper's study reports as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ride: Option<RideIndexes>,
}

impl Indexes {
    /// Extra index `which`, or NaN when this evaluation did not compute the ride metrics
    /// (a search then ranks it last: NaN never wins).
    pub fn extra(&self, which: ExtraIndex) -> f64 {
        self.ride.map_or(f64::NAN, |r| which.value(&r))
    }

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
        let ride = RideIndexes {
            aw_m_per_s2: s.aw1_m_per_s2,
            absorbed_power_w: s.absorbed_power1_w,
        };
        for l in &c.ride_limits {
            violation += ((l.metric.value(&ride) - l.max) / l.max).max(0.0);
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
            ride: None,
        }
    }
}
