//! A mission profile (duty cycle): the vehicle spends shares of its time on several roads at
//! several speeds, and one allocation must serve them all.
//!
//! Per index the objective is the share-weighted mean over the conditions, or the worst case
//! (the default for a maximum such as PI2, and a choice for any index). Constraints must hold
//! in every condition: the violation is the sum of the per-condition violations, so it is
//! zero only when each condition is feasible.
//!
//! [`DutyEvaluator`] is built once per setup and duty cycle. It holds one steady plan per
//! condition (road realisation, harmonic frequencies, maxima grid). What depends on the
//! allocation alone, the model and its static wheel loads, is computed once per allocation
//! and shared by every condition.

use crate::error::InputError;
use crate::indexes::{Constraints, Indexes};
use crate::response::{Conditions, Evaluator};
use crate::road::Spectrum;
use crate::vehicle::{Allocation, Vehicle};
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};
use std::fmt;

/// Most conditions a duty cycle may hold: bounds the cost of one evaluation (each condition
/// is one steady evaluation).
pub const MAX_CONDITIONS: usize = 16;

/// A condition's road spectrum. In JSON it is a name the CLI's `--road` takes (`"gobi"`,
/// `"iso-c"`) or a full spectrum object (`{"kind": "rational", "sigma_m": …, "alpha_per_m": …}`).
/// The band and the number of harmonics are the setup's (`conditions.road`), so every
/// condition is discretised alike.
#[derive(Debug, Clone, PartialEq)]
pub struct DutyRoad(pub Spectrum);

impl Serialize for DutyRoad {
    /// Presets as their names, custom spectra as objects: what the reader takes.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match &self.0 {
            Spectrum::Gjb { road } => s.serialize_str(road.name()),
            Spectrum::Iso { class } => s.serialize_str(&format!(
                "iso-{}",
                format!("{class:?}").to_ascii_lowercase()
            )),
            other => other.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for DutyRoad {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct RoadVisitor;
        impl<'de> Visitor<'de> for RoadVisitor {
            type Value = DutyRoad;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a road name (paved, gobi, rough, gravel, iso-a .. iso-h) or a spectrum object",
                )
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<DutyRoad, E> {
                Spectrum::parse(&v.to_ascii_lowercase())
                    .map(DutyRoad)
                    .ok_or_else(|| {
                        E::custom(
                            "is not a known road: use paved, gobi, rough, gravel, iso-a .. iso-h or a spectrum object",
                        )
                    })
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<DutyRoad, A::Error> {
                Spectrum::deserialize(de::value::MapAccessDeserializer::new(map)).map(DutyRoad)
            }
        }
        d.deserialize_any(RoadVisitor)
    }
}

/// One operating condition of the mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    pub road: DutyRoad,
    pub speed_kmh: f64,
    /// Share of the mission's time (any scale ≥ 0: the shares are normalised).
    pub share: f64,
}

/// How the conditions' values of one index become the mission's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregate {
    /// `Σ_c share_c · PI_c` with the normalised shares.
    Mean,
    /// `max_c PI_c`: the design must hold its worst condition.
    Worst,
}

/// The default rule per index: the mean for the RMS indexes and PI5, the worst case for PI2,
/// which is a maximum over time (a mean of maxima is not the mission's maximum).
pub const DEFAULT_AGGREGATE: [Aggregate; 5] = [
    Aggregate::Mean,
    Aggregate::Worst,
    Aggregate::Mean,
    Aggregate::Mean,
    Aggregate::Mean,
];

/// The mission profile as a setup carries it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DutyCycle {
    pub conditions: Vec<Condition>,
    /// Per index PI1..PI5.
    pub aggregate: [Aggregate; 5],
}

impl Default for DutyCycle {
    /// The example mission: Gobi at 50 km/h 40 %, paved at 60 km/h 30 %, gravel at
    /// 20 km/h 30 %.
    fn default() -> Self {
        let c = |name: &str, speed_kmh: f64, share: f64| Condition {
            road: DutyRoad(Spectrum::parse(name).unwrap_or(Spectrum::Gjb {
                road: crate::road::GjbRoad::Gobi,
            })),
            speed_kmh,
            share,
        };
        DutyCycle {
            conditions: vec![
                c("gobi", 50.0, 0.4),
                c("paved", 60.0, 0.3),
                c("gravel", 20.0, 0.3),
            ],
            aggregate: DEFAULT_AGGREGATE,
        }
    }
}

/// Normalised shares, and whether normalising changed them (as for the weights).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shares {
    pub share: Vec<f64>,
    /// True when the input did not sum to 1 (within 1e-9) and was scaled.
    pub normalised: bool,
}

impl DutyCycle {
    /// One condition from the setup's own road and speed, share 1: the single-condition case.
    pub fn single(conditions: &Conditions) -> DutyCycle {
        DutyCycle {
            conditions: vec![Condition {
                road: DutyRoad(conditions.road.spectrum.clone()),
                speed_kmh: conditions.speed_kmh,
                share: 1.0,
            }],
            aggregate: DEFAULT_AGGREGATE,
        }
    }

    /// Validates the shares (finite, ≥ 0, not all zero) and scales them to sum 1, overflow-safe.
    pub fn shares(&self) -> Result<Shares, InputError> {
        let n = self.conditions.len();
        if n == 0 || n > MAX_CONDITIONS {
            return Err(InputError::new(
                "duty.conditions",
                format!("needs 1 to {MAX_CONDITIONS} conditions, got {n}"),
            ));
        }
        for (i, c) in self.conditions.iter().enumerate() {
            if !c.share.is_finite() || c.share < 0.0 {
                return Err(InputError::new(
                    format!("duty.conditions[{}].share", i + 1),
                    format!("a share must be a finite number ≥ 0, got {}", c.share),
                ));
            }
        }
        let raw: Vec<f64> = self.conditions.iter().map(|c| c.share).collect();
        let mut sum: f64 = raw.iter().sum();
        if sum <= 0.0 {
            return Err(InputError::new(
                "duty.conditions",
                "the shares are all zero: at least one must be positive",
            ));
        }
        let mut scaled = raw.clone();
        if !sum.is_finite() {
            // Finite shares can overflow their sum: scale by the largest one first.
            let max = raw.iter().fold(0.0f64, |m, &x| m.max(x));
            scaled = raw.iter().map(|x| x / max).collect();
            sum = scaled.iter().sum();
            return Ok(Shares {
                share: scaled.iter().map(|x| x / sum).collect(),
                normalised: true,
            });
        }
        let normalised = (sum - 1.0).abs() > 1e-9;
        if normalised {
            scaled = raw.iter().map(|x| x / sum).collect();
        }
        Ok(Shares {
            share: scaled,
            normalised,
        })
    }

    /// The full conditions of condition `i`: the setup's `base` (seed, band, harmonics, window)
    /// with this road and speed.
    pub fn conditions_of(&self, base: &Conditions, i: usize) -> Conditions {
        let mut c = base.clone();
        c.road.spectrum = self.conditions[i].road.0.clone();
        c.speed_kmh = self.conditions[i].speed_kmh;
        c
    }

    /// Checks the shares and every condition for the steady evaluator, naming the field in the
    /// duty cycle (`duty.conditions[2].speed_kmh`, `duty.conditions[1].road.sigma_m`).
    /// The base conditions are checked first, under their own names.
    pub fn validate(&self, vehicle: &Vehicle, base: &Conditions) -> Result<(), InputError> {
        self.shares()?;
        base.validate_steady(vehicle)
            .map_err(|e| e.within("conditions"))?;
        for i in 0..self.conditions.len() {
            let at = format!("duty.conditions[{}]", i + 1);
            self.conditions_of(base, i)
                .validate_steady(vehicle)
                .map_err(|e| {
                    let field = match e.field.strip_prefix("road.spectrum.") {
                        Some(rest) => format!("{at}.road.{rest}"),
                        // The remaining limits (the maxima grid, the window) depend on the
                        // speed: the base conditions passed them at their own speed.
                        None => format!("{at}.speed_kmh"),
                    };
                    InputError::new(field, e.message)
                })?;
        }
        Ok(())
    }
}

/// What one allocation gives over the duty cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DutyIndexes {
    /// Steady-state indexes in each condition, in the duty cycle's order.
    pub per_condition: Vec<Indexes>,
    /// The mission's indexes: `pi` aggregated per index by the duty cycle's rule; `violation`
    /// the sum of the per-condition violations; `max_disp` per wheel the largest over the
    /// conditions; `limit_hits` summed; `cg_acc_rms` the share-weighted mean.
    pub overall: Indexes,
}

/// A vehicle on a duty cycle, ready to rate allocations. Validation happens once, here.
#[derive(Debug, Clone)]
pub struct DutyEvaluator {
    duty: DutyCycle,
    shares: Shares,
    /// One evaluator (and so one steady plan) per condition.
    evaluators: Vec<Evaluator>,
}

impl DutyEvaluator {
    pub fn new(
        vehicle: &Vehicle,
        base: &Conditions,
        duty: &DutyCycle,
        constraints: &Constraints,
    ) -> Result<DutyEvaluator, InputError> {
        vehicle.validate()?;
        constraints.validate()?;
        duty.validate(vehicle, base)?;
        let shares = duty.shares()?;
        let evaluators = (0..duty.conditions.len())
            .map(|i| Evaluator::new(vehicle, &duty.conditions_of(base, i), constraints))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(DutyEvaluator {
            duty: duty.clone(),
            shares,
            evaluators,
        })
    }

    pub fn duty(&self) -> &DutyCycle {
        &self.duty
    }

    /// The vehicle every condition's evaluator was built for.
    pub fn vehicle(&self) -> &Vehicle {
        &self.evaluators[0].vehicle
    }

    pub fn constraints(&self) -> &Constraints {
        &self.evaluators[0].constraints
    }

    pub fn shares(&self) -> &Shares {
        &self.shares
    }

    /// The per-condition evaluators (for response histories or a per-condition report).
    pub fn evaluators(&self) -> &[Evaluator] {
        &self.evaluators
    }

    pub fn len(&self) -> usize {
        self.evaluators.len()
    }

    pub fn is_empty(&self) -> bool {
        self.evaluators.is_empty()
    }

    /// Steady-state indexes in every condition and over the mission.
    pub fn evaluate(&self, alloc: &Allocation) -> Result<DutyIndexes, InputError> {
        // The static loads are the allocation-only part, shared by every condition (a
        // lift-off is rated infeasible, as the single-condition evaluator rates it).
        let Some(first) = self.evaluators.first() else {
            return Err(InputError::new(
                "duty.conditions",
                "the duty cycle has no conditions",
            ));
        };
        let loads = first.steady_loads(alloc)?;
        let per_condition: Vec<Indexes> = self
            .evaluators
            .iter()
            .map(|ev| ev.evaluate_with_loads(alloc, &loads))
            .collect();
        let overall = aggregate(&per_condition, &self.shares.share, &self.duty.aggregate);
        Ok(DutyIndexes {
            per_condition,
            overall,
        })
    }
}

/// The mission's indexes from the per-condition ones (see [`DutyIndexes::overall`]). With one
/// condition of share 1 this is that condition's indexes, bit for bit (`0 + 1·x = x`,
/// `max(x) = x`).
pub fn aggregate(per: &[Indexes], share: &[f64], rule: &[Aggregate; 5]) -> Indexes {
    let mean = |f: &dyn Fn(&Indexes) -> f64| -> f64 {
        per.iter()
            .zip(share)
            .fold(0.0, |acc, (ix, &s)| acc + s * f(ix))
    };
    let worst = |f: &dyn Fn(&Indexes) -> f64| -> f64 {
        per.iter().map(f).fold(f64::NEG_INFINITY, f64::max)
    };
    let pi = std::array::from_fn(|j| match rule[j] {
        Aggregate::Mean => mean(&|ix| ix.pi[j]),
        Aggregate::Worst => worst(&|ix| ix.pi[j]),
    });
    let wheels = per.first().map_or(0, |ix| ix.max_disp.len());
    Indexes {
        pi,
        max_disp: (0..wheels).map(|i| worst(&|ix| ix.max_disp[i])).collect(),
        violation: per.iter().fold(0.0, |acc, ix| acc + ix.violation),
        limit_hits: (0..wheels)
            .map(|i| per.iter().map(|ix| ix.limit_hits[i]).sum())
            .collect(),
        cg_acc_rms: mean(&|ix| ix.cg_acc_rms),
        // A duty cycle rates the paper's five; the ride metrics are per condition.
        ride: None,
    }
}

/// Reads the CLI's `--duty FILE.json`: a list of conditions
/// `[{"road": "gobi", "speed_kmh": 50, "share": 0.4}, …]` (road: a name or a spectrum
/// object), or a whole duty-cycle object `{"conditions": […], "aggregate": [...]}`. Strict as
/// a shared link (exact floats, no unknown keys); fields are named `duty.conditions[2].share`.
pub fn parse_duty_json(text: &str) -> Result<DutyCycle, InputError> {
    let duty = if text.trim_start().starts_with('[') {
        // A bare list is the `conditions` field: name its problems so.
        let conditions = crate::share::decode_json_strict(text, "duty").map_err(|e| {
            let field = match e.field.strip_prefix("duty") {
                Some(rest) => format!("duty.conditions{rest}"),
                None => e.field,
            };
            InputError::new(field, e.message)
        })?;
        DutyCycle {
            conditions,
            aggregate: DEFAULT_AGGREGATE,
        }
    } else {
        crate::share::decode_json_strict(text, "duty")?
    };
    duty.shares()?;
    Ok(duty)
}
