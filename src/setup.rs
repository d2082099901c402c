//! Everything a study needs, in one versioned, serialisable value: what the page edits, what
//! a link or a project file carries, what the CLI builds from its flags.

use crate::error::InputError;
use crate::indexes::{Constraints, ExtraIndex};
use crate::objective::{Design, Weights};
use crate::pso::{PsoSettings, SearchSettings};
use crate::response::{sized_settle_s, Conditions, MAX_SETTLE_S, SETTLE_TIME_CONSTANTS};
use crate::vehicle::Vehicle;
use serde::{Deserialize, Serialize};

/// Newest schema version of [`Setup`] this build reads; bumped on any change that old
/// readers would misread. Version 2 added extra indexes ([`ExtraIndexes`]) and ride limits
/// (`constraints.ride_limits`).
pub const SETUP_VERSION: u32 = 2;

/// The version a setup that uses only version 1's fields is written with (the default): it
/// reads the same in this build and in builds before version 2, links and project files
/// alike.
pub const SETUP_VERSION_FIVE: u32 = 1;

/// Most extra indexes a study may add.
pub const MAX_EXTRA_INDEXES: usize = ExtraIndex::ALL.len();

/// Ride metrics added to the paper's five indexes (setup version 2). Each extra index gets
/// its own single-index search (its e0), a term in the fused objective U and a Table 3 row.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExtraIndexes {
    /// In this order after PI1..PI5; each at most once.
    pub indexes: Vec<ExtraIndex>,
    /// Their weights in the second (expert or custom) fused run, one per index, normalised
    /// together with the five; empty means 0 each (they then enter only the equal-weight
    /// run, where all 5 + m indexes weigh 1/(5 + m)).
    pub expert_weights: Vec<f64>,
}

impl ExtraIndexes {
    pub fn is_empty(&self) -> bool {
        self.indexes.is_empty() && self.expert_weights.is_empty()
    }

    /// The expert-run weight of each extra index (0 where none was given).
    pub fn expert_weight(&self, k: usize) -> f64 {
        self.expert_weights.get(k).copied().unwrap_or(0.0)
    }

    pub fn validate(&self) -> Result<(), InputError> {
        for (k, x) in self.indexes.iter().enumerate() {
            if self.indexes[..k].contains(x) {
                return Err(InputError::new(
                    format!("extra.indexes[{}]", k + 1),
                    format!("{} appears twice", x.key()),
                ));
            }
        }
        if !self.expert_weights.is_empty() && self.expert_weights.len() != self.indexes.len() {
            return Err(InputError::new(
                "extra.expert_weights",
                format!(
                    "needs one weight per extra index ({}), got {}",
                    self.indexes.len(),
                    self.expert_weights.len()
                ),
            ));
        }
        for (k, &w) in self.expert_weights.iter().enumerate() {
            if !w.is_finite() || w < 0.0 {
                return Err(InputError::new(
                    format!("extra.expert_weights[{}]", k + 1),
                    format!("a weight must be a finite number ≥ 0, got {w}"),
                ));
            }
        }
        Ok(())
    }
}

/// Most speeds a sweep may visit.
pub const MAX_SWEEP_SPEEDS: usize = 32;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudyOptions {
    /// Run the speed sweep over the four GJB roads (Figures 8–11).
    pub sweep: bool,
    /// Sweep speeds (km/h).
    pub sweep_speeds_kmh: Vec<f64>,
    /// Samples kept per response history in the report.
    pub history_points: usize,
}

impl Default for StudyOptions {
    fn default() -> Self {
        StudyOptions {
            sweep: false,
            sweep_speeds_kmh: vec![10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0],
            history_points: 1500,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Setup {
    pub version: u32,
    pub vehicle: Vehicle,
    pub conditions: Conditions,
    pub constraints: Constraints,
    pub design: Design,
    pub pso: PsoSettings,
    /// Robust (restarts and polish) or the paper's plain swarm; absent in old links, and left
    /// out when it is the default, so those links stay as they were.
    #[serde(skip_serializing_if = "SearchSettings::is_default")]
    pub search: SearchSettings,
    pub weights: Weights,
    pub study: StudyOptions,
    /// The mission profile the study optimises for, in place of the single road and speed of
    /// `conditions` (whose seed, band, harmonics and window every condition shares). Absent
    /// from setups without one, so their links and digests are as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duty: Option<crate::duty::DutyCycle>,
    /// Extra indexes (setup version 2); left out when there are none.
    #[serde(skip_serializing_if = "ExtraIndexes::is_empty")]
    pub extra: ExtraIndexes,
    /// What the trade-off front is of (its two indexes, its number of points), so a link or
    /// a project file reproduces the front: the points are recomputed, deterministically.
    /// The study ignores it; absent until the user sets it, so older links read as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub front: Option<crate::front::FrontSettings>,
}

impl Default for Setup {
    fn default() -> Self {
        Setup {
            version: SETUP_VERSION_FIVE,
            vehicle: Vehicle::default(),
            conditions: Conditions::default(),
            constraints: Constraints::default(),
            design: Design::default(),
            pso: PsoSettings::default(),
            search: SearchSettings::default(),
            weights: Weights::default(),
            study: StudyOptions::default(),
            duty: None,
            extra: ExtraIndexes::default(),
            front: None,
        }
    }
}

impl Setup {
    /// Whether the setup uses a field version 1 does not have.
    pub fn uses_version_2(&self) -> bool {
        !self.extra.is_empty() || !self.constraints.ride_limits.is_empty()
    }

    /// Sets the version to the lowest that holds what the setup uses: 1 for the paper's
    /// five, 2 with extra indexes or ride limits. Callers that add either call this.
    pub fn settle_version(&mut self) {
        self.version = if self.uses_version_2() {
            SETUP_VERSION
        } else {
            SETUP_VERSION_FIVE
        };
    }

    /// Whether a study on this setup needs a_w and absorbed power in every evaluation.
    pub fn uses_ride_metrics(&self) -> bool {
        self.uses_version_2()
    }

    /// The conditions the evaluators run under: these conditions with the settling time
    /// sized to the least-damped mode at the low-damping corner of the design box
    /// ([`crate::response::sized_settle_s`], SPEC §3.3). A study, the quick check and the
    /// CLI all measure over this window, whatever the allocation.
    pub fn run_conditions(&self) -> Result<Conditions, InputError> {
        let d = &self.design;
        let settle = sized_settle_s(
            &self.vehicle,
            d.ks_bounds_n_per_m,
            d.cs_bounds_ns_per_m[0],
            self.conditions.settle_s,
        )
        .filter(|s| *s <= MAX_SETTLE_S)
        .ok_or_else(|| {
            InputError::new(
                "design.cs_bounds_ns_per_m[1]",
                format!(
                    "at this lowest damping the vehicle's least-damped mode takes longer than {MAX_SETTLE_S} s to settle ({SETTLE_TIME_CONSTANTS} time constants), or does not decay at all: too little damping leaves the body ringing, and a damper far stiffer than its spring lets the wheel creep back only at ks/cs per second; bring the lower damping bound towards real dampers' values (Table 4: 4.08e3 to 1.65e5 N s/m)"
                ),
            )
        })?;
        let mut c = self.conditions.clone();
        // Equal to the sized value, so sizing the result again changes nothing.
        c.settle_s = settle;
        Ok(c)
    }

    pub fn validate(&self) -> Result<(), InputError> {
        if !(SETUP_VERSION_FIVE..=SETUP_VERSION).contains(&self.version) {
            return Err(InputError::new(
                "version",
                format!(
                    "this build reads setup versions {SETUP_VERSION_FIVE} to {SETUP_VERSION}, got {}",
                    self.version
                ),
            ));
        }
        if self.version < SETUP_VERSION && self.uses_version_2() {
            return Err(InputError::new(
                "version",
                format!(
                    "extra indexes and ride limits need setup version {SETUP_VERSION}, got {}",
                    self.version
                ),
            ));
        }
        self.extra.validate()?;
        self.vehicle.validate()?;
        self.conditions
            .validate_ranges()
            .map_err(|e| e.within("conditions"))?;
        self.design.validate(&self.vehicle)?;
        // Every allocation the design box holds must be one the model accepts.
        let lo = crate::vehicle::SUSPENSION_STIFFNESS_N_PER_M.0;
        for (field, ks) in [
            (
                "design.ks_bounds_n_per_m[1]",
                self.design.ks_bounds_n_per_m[0],
            ),
            (
                "design.baseline_ks_n_per_m",
                self.design.baseline_ks_n_per_m,
            ),
        ] {
            if ks < lo {
                return Err(InputError::new(
                    field,
                    format!("must be at least {lo} N/m (a finite static sag), got {ks}"),
                ));
            }
        }
        // The study runs both evaluators on its main conditions (the optimiser the steady
        // one, the response histories the time-domain one), with the sized settling time.
        let run = self.run_conditions()?;
        run.validate_steady(&self.vehicle)
            .and_then(|()| run.validate(&self.vehicle))
            .map_err(|e| e.within("conditions"))?;
        self.constraints.validate()?;
        if let Some(duty) = &self.duty {
            duty.validate(&self.vehicle, &run)?;
            // The duty-cycle evaluator rates the five indexes only; the ride metrics are
            // computed at one road and speed.
            if self.uses_ride_metrics() {
                return Err(InputError::new(
                    "duty",
                    "cannot be combined with extra indexes or ride limits (they are rated at the study's one road and speed)",
                ));
            }
        }
        self.pso.validate()?;
        self.search.validate()?;
        self.validate_starts()?;
        self.weights.validate()?;
        if let Some(front) = &self.front {
            front.validate()?;
        }
        let speeds = &self.study.sweep_speeds_kmh;
        if speeds.is_empty() || speeds.len() > MAX_SWEEP_SPEEDS {
            return Err(InputError::new(
                "study.sweep_speeds_kmh",
                format!("needs 1 to {MAX_SWEEP_SPEEDS} speeds, got {}", speeds.len()),
            ));
        }
        for (i, &v) in speeds.iter().enumerate() {
            let mut c = run.clone();
            c.speed_kmh = v;
            // Sweep points are steady-state evaluations only: no time-step limit.
            c.validate_steady(&self.vehicle).map_err(|e| {
                InputError::new(format!("study.sweep_speeds_kmh[{}]", i + 1), e.message)
            })?;
        }
        if !(10..=20_000).contains(&self.study.history_points) {
            return Err(InputError::new(
                "study.history_points",
                format!(
                    "must be a whole number from 10 to 20000, got {}",
                    self.study.history_points
                ),
            ));
        }
        Ok(())
    }
}

impl Setup {
    /// The most `search.starts` this set-up's swarm takes: one per particle, at most
    /// [`crate::pso::MAX_STARTS`].
    pub fn most_starts(&self) -> usize {
        crate::pso::MAX_STARTS.min(self.pso.particles)
    }

    /// `search.starts`: at most [`Setup::most_starts`] allocations,
    /// each with one ks and one cs per wheel of the vehicle, every value inside the design
    /// box (a start from another box or vehicle is refused, not moved).
    fn validate_starts(&self) -> Result<(), InputError> {
        let starts = &self.search.starts;
        let most = self.most_starts();
        if starts.len() > most {
            return Err(InputError::new(
                "search.starts",
                format!(
                    "holds at most {most} allocations (at most {} and at most pso.particles), got {}",
                    crate::pso::MAX_STARTS,
                    starts.len()
                ),
            ));
        }
        let wheels = self.vehicle.wheel_count();
        let d = &self.design;
        for (i, a) in starts.iter().enumerate() {
            for (name, values, [lo, hi], unit) in [
                (
                    "ks_n_per_m",
                    &a.ks_n_per_m,
                    d.ks_bounds_n_per_m,
                    "N/m (the design box)",
                ),
                (
                    "cs_ns_per_m",
                    &a.cs_ns_per_m,
                    d.cs_bounds_ns_per_m,
                    "N s/m (the design box)",
                ),
            ] {
                let field = format!("search.starts[{}].{name}", i + 1);
                if values.len() != wheels {
                    return Err(InputError::new(
                        field,
                        format!("needs one value per wheel ({wheels}), got {}", values.len()),
                    ));
                }
                for (j, &v) in values.iter().enumerate() {
                    crate::error::check_range_with(
                        || format!("{field}[{}]", j + 1),
                        v,
                        (lo, hi),
                        unit,
                    )?;
                }
            }
        }
        Ok(())
    }
}
