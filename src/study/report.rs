//! What a study reports: the optima, the baseline, Table 3, the self-check's repairs, the
//! sweep, the histories and the modes.

use super::job::Responses;
use crate::indexes::{ExtraIndex, RideIndexes};
use crate::model::Mode;
use crate::objective::WeightVector;
use crate::pso::{SearchMethod, StopReason};
use crate::road::GjbRoad;
use crate::setup::Setup;
use serde::{Deserialize, Serialize};

/// The seven searches of a study, as a report names them (`PI1`..`PI5`, `equal`, `expert`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RunName {
    PI1,
    PI2,
    PI3,
    PI4,
    PI5,
    #[serde(rename = "equal")]
    Equal,
    #[serde(rename = "expert")]
    Expert,
    /// The extra indexes' single-index searches (setup version 2).
    #[serde(rename = "a_w")]
    Aw,
    #[serde(rename = "power")]
    Power,
}

impl RunName {
    /// In report order, as [`RUN_NAMES`](super::RUN_NAMES).
    pub const ALL: [RunName; 7] = [
        RunName::PI1,
        RunName::PI2,
        RunName::PI3,
        RunName::PI4,
        RunName::PI5,
        RunName::Equal,
        RunName::Expert,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            RunName::Aw => "a_w",
            RunName::Power => "power",
            _ => super::RUN_NAMES[self as usize],
        }
    }

    /// The single-index search of an extra index.
    pub fn extra(index: ExtraIndex) -> RunName {
        match index {
            ExtraIndex::Aw => RunName::Aw,
            ExtraIndex::Power => RunName::Power,
        }
    }
}

impl std::fmt::Display for RunName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One optimum, as the report and the CLI's JSON carry it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    pub name: RunName,
    /// PI1..PI5 at the optimum (steady state).
    pub pi: [f64; 5],
    /// Per-wheel stiffness (N/m) and damping (N s/m).
    pub ks: Vec<f64>,
    pub cs: Vec<f64>,
    /// The fused objective at the optimum (fused runs only).
    pub u: Option<f64>,
    /// The value the swarm minimised.
    pub value: f64,
    pub violation: f64,
    pub max_disp: Vec<f64>,
    /// Best-so-far objective after each iteration (Figure 13).
    pub history: Vec<f64>,
    pub iterations: usize,
    pub stop_reason: Option<StopReason>,
    /// Particle evaluations this search used, repairs included.
    pub evaluations: usize,
    /// How far the independent restarts agree (absent in reports written before it existed).
    #[serde(default)]
    pub certificate: Option<Certificate>,
    /// Best-so-far value of each restart after each swarm generation, then after each polish
    /// step (the convergence chart draws one line per restart).
    #[serde(default)]
    pub restart_histories: Vec<Vec<f64>>,
    /// a_w and absorbed power at the optimum, when the study uses ride metrics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ride: Option<RideIndexes>,
}

/// Restarts more than this far apart (in %) earn a warning: the search may have missed.
pub const SPREAD_WARNING_PERCENT: f64 = 0.5;

/// The evidence behind one optimum: what each independent restart ended at, and what the
/// search and the polish cost. Counts cover the final round (a repaired search counts its
/// re-run only; `Optimum::evaluations` counts everything).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Certificate {
    pub method: SearchMethod,
    pub restarts: usize,
    /// Each restart's final value (after its polish), in restart order.
    pub restart_values: Vec<f64>,
    pub restart_feasible: Vec<bool>,
    /// Best and worst restart value, and `(worst − best)/|best|` in %.
    pub best: f64,
    pub worst: f64,
    pub spread_percent: f64,
    /// Evaluations in the swarms, and in the pattern-search polish.
    pub search_evaluations: usize,
    pub polish_evaluations: usize,
    /// The winning restart's value when its swarm stopped, before its polish.
    pub swarm_best: f64,
    /// Whether the polish still improved the winning restart, and by how much (%).
    pub polish_improved: bool,
    pub polish_gain_percent: f64,
    /// Every restart feasible and the spread at most [`SPREAD_WARNING_PERCENT`].
    pub agrees: bool,
    /// A fused optimum polished further with the budget the study left: its value when
    /// that continuation began (the continuation's evaluations are in `polish_evaluations`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continued_from: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    pub pi: [f64; 5],
    pub ks: Vec<f64>,
    pub cs: Vec<f64>,
    pub violation: f64,
    pub max_disp: Vec<f64>,
    /// U of the baseline under the equal and the expert weights, once e0 is known.
    pub u_equal: Option<f64>,
    pub u_expert: Option<f64>,
    /// a_w and absorbed power of the baseline, when the study uses ride metrics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ride: Option<RideIndexes>,
}

/// Table 3 of the paper: each index for the baseline and both fused optima.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table3 {
    pub initial: [f64; 5],
    pub equal: [f64; 5],
    /// `initial − equal`.
    pub equal_difference: [f64; 5],
    /// `(initial − equal)/initial`.
    pub equal_reduction: [f64; 5],
    pub expert: [f64; 5],
    pub expert_difference: [f64; 5],
    pub expert_reduction: [f64; 5],
    /// One row per extra index, after the five; absent without extra indexes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra: Vec<Table3Extra>,
}

/// Table 3's row of one extra index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table3Extra {
    pub index: ExtraIndex,
    pub initial: f64,
    pub equal: f64,
    pub equal_difference: f64,
    pub equal_reduction: f64,
    pub expert: f64,
    pub expert_difference: f64,
    pub expert_reduction: f64,
}

impl Table3Extra {
    pub fn new(index: ExtraIndex, initial: f64, equal: f64, expert: f64) -> Table3Extra {
        Table3Extra {
            index,
            initial,
            equal,
            equal_difference: initial - equal,
            equal_reduction: (initial - equal) / initial,
            expert,
            expert_difference: initial - expert,
            expert_reduction: (initial - expert) / initial,
        }
    }
}

impl Table3 {
    pub fn new(initial: [f64; 5], equal: [f64; 5], expert: [f64; 5]) -> Table3 {
        let diff = |o: [f64; 5]| std::array::from_fn(|j| initial[j] - o[j]);
        let red = |o: [f64; 5]| std::array::from_fn(|j| (initial[j] - o[j]) / initial[j]);
        Table3 {
            initial,
            equal,
            equal_difference: diff(equal),
            equal_reduction: red(equal),
            expert,
            expert_difference: diff(expert),
            expert_reduction: red(expert),
            extra: Vec::new(),
        }
    }
}

/// A single-index search re-run because a fused optimum beat its e0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Repair {
    /// Index number, 1..5, then 6.. for the extra indexes in the setup's order.
    pub index: usize,
    pub e0_before: f64,
    /// The fused value that beat it, and which fused run found it.
    pub beaten_by: f64,
    pub found_by: RunName,
    pub e0_after: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    pub road: GjbRoad,
    pub speed_kmh: f64,
    /// PI1..PI5 for the baseline, the equal and the expert optimum.
    pub baseline: [f64; 5],
    pub equal: [f64; 5],
    pub expert: [f64; 5],
    pub violation: [f64; 3],
    /// On a duty cycle: PI1..PI5 and violation of the single-condition optimum of the
    /// duty cycle's largest-share condition, beside the robust (equal) design.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub single: Option<([f64; 5], f64)>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResponseSet {
    pub baseline: Option<Responses>,
    pub equal: Option<Responses>,
    pub expert: Option<Responses>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModalSet {
    pub baseline: Vec<Mode>,
    pub equal: Option<Vec<Mode>>,
    pub expert: Option<Vec<Mode>>,
}

/// Everything a study produced; partial when cancelled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyReport {
    pub setup: Setup,
    pub complete: bool,
    pub cancelled: bool,
    pub baseline: Baseline,
    pub e0: Option<[f64; 5]>,
    pub singles: Vec<Option<Optimum>>,
    pub equal: Option<Optimum>,
    pub expert: Option<Optimum>,
    pub weights_equal: WeightVector,
    pub weights_expert: WeightVector,
    pub table3: Option<Table3>,
    pub repairs: Vec<Repair>,
    /// Every fused PI_j ≥ e0_j (after repairs); `None` until the fused runs finish.
    pub check_passed: Option<bool>,
    pub responses: ResponseSet,
    pub modes: ModalSet,
    pub sweep: Option<Vec<SweepPoint>>,
    /// The study on a duty cycle: each condition's indexes and Table 3, and the robust
    /// design against each condition's own optimum. Absent without a duty cycle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duty: Option<DutyReport>,
    /// The extra indexes, their e0 and their single-index optima (setup version 2); absent
    /// without extra indexes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra_indexes: Vec<ExtraIndex>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub e0_extra: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra_singles: Vec<Option<Optimum>>,
}

impl StudyReport {
    /// Every optimum in run order: PI1..PI5's single-index ones, the extra indexes' (the
    /// ride metrics a setup adds, in `extra_singles`), then equal and expert weights. The
    /// CLI's certificate table and evaluation totals count them all.
    pub fn optima(&self) -> impl Iterator<Item = &Optimum> {
        self.singles
            .iter()
            .flatten()
            .chain(self.extra_singles.iter().flatten())
            .chain(self.equal.iter())
            .chain(self.expert.iter())
    }

    /// The set-up of "Search again, longer" for this report: `setup` at search length
    /// `length`, and, when this report is a study of that same set-up (its search length,
    /// starts and sized settling time aside), starting from this report's optima, so that
    /// every optimum of the longer study matches or betters this one's. The second value
    /// says whether it continues, and why not: a set-up edited since the study gets the
    /// longer search with the starts it already holds, and a swarm with fewer particles than
    /// the report has optima (each start takes a particle) the longer search without starts.
    pub fn continued_setup(&self, setup: &Setup, length: usize) -> (Setup, Continuation) {
        // The report records its set-up with the sized settling time (`run_conditions`).
        let plain = |s: &Setup| {
            let mut s = s.clone();
            s.conditions = s.run_conditions().ok()?;
            s.search.length = 1;
            s.search.starts.clear();
            Some(s)
        };
        let mine = plain(setup);
        let mut next = setup.clone();
        next.search.length = length;
        if mine.is_none() || mine != plain(&self.setup) {
            return (next, Continuation::Edited);
        }
        let starts = self.optimum_allocations();
        let room = setup.most_starts();
        if starts.len() > room {
            next.search.starts.clear();
            let optima = starts.len();
            return (next, Continuation::NoRoom { optima, room });
        }
        next.search.starts = starts;
        (next, Continuation::Continues)
    }

    /// Every optimum's allocation, in [`StudyReport::optima`]'s order and each once: what a
    /// study that continues this one takes as `search.starts` (`study --starts`, the page's
    /// "Search again, longer").
    pub fn optimum_allocations(&self) -> Vec<crate::vehicle::Allocation> {
        let mut out: Vec<crate::vehicle::Allocation> = Vec::new();
        for o in self.optima() {
            let a = crate::vehicle::Allocation {
                ks_n_per_m: o.ks.clone(),
                cs_ns_per_m: o.cs.clone(),
            };
            if !out.contains(&a) {
                out.push(a);
            }
        }
        out
    }
}

/// Whether [`StudyReport::continued_setup`] continues the report, and why not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Continuation {
    /// The longer study also starts from the report's optima.
    Continues,
    /// The set-up is no longer the report's: its own longer search, its starts as they were.
    Edited,
    /// The report has `optima` distinct optima and the swarm takes at most `room` starts
    /// ([`Setup::most_starts`]): the longer search without starts.
    NoRoom { optima: usize, room: usize },
}

impl Continuation {
    pub fn continues(self) -> bool {
        self == Continuation::Continues
    }

    /// What the page says when a report's study could have been continued but is not.
    pub fn note(self) -> Option<String> {
        match self {
            Continuation::NoRoom { optima, room } => Some(format!(
                "This longer search starts afresh, so an optimum may come back worse than in the study it follows: that study has {optima} optima and the swarm takes at most {room} starts (one per particle, at most {}).",
                crate::pso::MAX_STARTS
            )),
            Continuation::Continues | Continuation::Edited => None,
        }
    }
}

/// The duty-cycle part of a study report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DutyReport {
    /// The normalised shares, and whether normalising changed the input.
    pub shares: crate::duty::Shares,
    /// Per index, how the conditions' values became the mission's (mean or worst).
    pub aggregate: [crate::duty::Aggregate; 5],
    /// In the duty cycle's order; empty until the study's finish stage has run.
    pub conditions: Vec<ConditionReport>,
    /// Which condition's single-condition optimum the sweep shows (largest share, first on a
    /// tie), 0-based.
    pub sweep_condition: usize,
}

/// One condition of the duty cycle: the baseline and the robust (mission) optima rated on
/// it, and the best design for this condition alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConditionReport {
    pub road: crate::duty::DutyRoad,
    pub speed_kmh: f64,
    /// Normalised share of the mission's time.
    pub share: f64,
    /// Table 3 of this condition: the baseline against the robust equal and expert optima.
    pub table3: Table3,
    /// Constraint violation in this condition: baseline, robust equal, robust expert.
    pub violation: [f64; 3],
    /// The single-condition optimum (see docs/MODEL.md §8c).
    pub single: SingleConditionOptimum,
    /// U (equal weights) of the robust equal optimum under this condition's own `e0`: what
    /// the robust design gives up here (`single.u` is the best found).
    pub robust_u: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SingleConditionOptimum {
    pub pi: [f64; 5],
    pub ks: Vec<f64>,
    pub cs: Vec<f64>,
    pub violation: f64,
    /// This condition's own single-index optima, over the same allocations.
    pub e0: [f64; 5],
    /// U with equal weights under `e0`.
    pub u: f64,
}
